# System 1 of the paper: Rössler attractor, y = x2, noise N(0,1)*0.01 (read here as measurement noise; process_noise_std gives the other reading). Paper: train x0=[1,1,1], xhat0=[0,1,2], T=10 s; test x0=[-4,5,4], T=20 s.
# The shipped model, models/rossler_x2.pt, is the learned Riccati gain (issue 17, docs/findings.md):
# observer.mode riccati, trained by nn_smo_train with the settings below (training.design riccati).
# The gain network (issue 6, docs/results.md), models/gain_network/rossler_x2.pt, run with
# observer.mode nn: rung 'rk4_high_gain_slow' of python -m experiments.ablate, trained on
# measurements of the finely integrated plant (python -m experiments.ablate --output docs/ablation --systems rossler --rungs rk4_high_gain_slow).
# The paper's own set-up: the 'paper' preset of python -m experiments.reproduce, model models/paper/rossler_x2.pt.
/**:
  ros__parameters:
    plant:
      name: rossler
      output: "x2"
    simulation:
      dt: 0.01
      measurement_noise_std: 0.01
      x0: [1.0, 1.0, 1.0]
      integrator: "rk4"
      substeps: 2
    observer:
      xhat0: [0.0, 1.0, 2.0]
      model: rossler_x2.pt
      mode: riccati
      integrator: "rk4"
    gain_network:
      features: ["u", "y", "s", "xhat"]
      output_init: "zero"
      structure: "high_gain"
      output_activation: "tanh"
      output_scale: 2.0
      theta_init: 1.0
    training:
      design: riccati
      horizon: 10.0
      ahead_horizon: 1.0
    evaluation:
      horizon: 20.0
      transient: 10.0
      threshold: 0.1
      named_x0: [-4.0, 5.0, 4.0]  # the paper's test condition (T = 20 s)
