# System 1 of the paper at its own step dt = 0.001 (config/rossler.yaml trains at 0.01, ten times faster): Rössler attractor, y = x2, noise N(0,1)*0.01 (read here as measurement noise; process_noise_std gives the other reading). Paper: train x0=[1,1,1], xhat0=[0,1,2], T=10 s; test x0=[-4,5,4], T=20 s.
/**:
  ros__parameters:
    plant:
      name: rossler
      output: "x2"
    simulation:
      dt: 0.001
      measurement_noise_std: 0.01
      x0: [1.0, 1.0, 1.0]
    observer:
      xhat0: [0.0, 1.0, 2.0]
      model: rossler_x2_dt0001.pt
      mode: nn_smc  # the paper's method: models/paper/rossler_x2_dt0001.pt
      integrator: "euler"
    gain_network:
      features: ["t", "y"]
    training:
      design: gain_network
      horizon: 10.0
    evaluation:
      horizon: 20.0
      transient: 10.0
      threshold: 0.1
      named_x0: [-4.0, 5.0, 4.0]  # the paper's test condition (T = 20 s)
