# System 7 with measurement noise w ~ N(0, 0.01) (std 0.1 read from variance 0.01).
/**:
  ros__parameters:
    plant:
      name: reverse_duffing
      output: "x1"
    simulation:
      dt: 0.01
      measurement_noise_std: 0.1
    observer:
      model: reverse_duffing_x1_noisy.pt
    gain_network:
      features: ["t", "y"]
    training:
      trajectories: 32
