# System 7: reverse Duffing oscillator, y = x1, training ICs (x0, xhat0) in [-1,1]^2 x [-2,2]^2.
/**:
  ros__parameters:
    plant:
      name: reverse_duffing
      output: "x1"
    simulation:
      dt: 0.01
    observer:
      model: reverse_duffing_x1.pt
    gain_network:
      features: ["t", "y"]
    training:
      trajectories: 32
