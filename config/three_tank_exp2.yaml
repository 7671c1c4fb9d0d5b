# System 6, experiment 2: three tanks, square-wave pumps u = u_max if sin(5 pi f t) > 0 else u_min (f = 0.004 Hz: period 100 s), x >= 0 and xhat >= 0 enforced.
# The shipped model is the gain network, not the learned Riccati gain of the other configurations:
# trained on these noise-free logs (calibrated, or with the datasheet's coefficients), the Riccati gain
# peaks to tens of metres and settles in minutes on the held-out conditions (RMSE 52 m against the gain network's 0.022;
# issue 17, docs/findings.md). Try it with --set training.design=riccati and observer.mode riccati.
# Beyond the paper (issue 6, docs/results.md): no rung of python -m experiments.ablate scored better on
# validation than the paper's set-up here, so models/gain_network/three_tank_x2_square.pt is the paper's model
# (models/paper/three_tank_x2_square.pt, the 'paper' preset of python -m experiments.reproduce).
/**:
  ros__parameters:
    plant:
      name: three_tank
      output: "x2"
    simulation:
      dt: 0.1
      integrator: "rk4"
      substeps: 2
    input:
      kind: square
      u_max: [1.0e-4]
      u_min: [0.0]
      frequency: 0.004
    observer:
      xhat0: [0.3, 0.3, 0.3]
      model: gain_network/three_tank_x2_square.pt
      mode: nn_smc
      integrator: "euler"
    gain_network:
      features: ["t", "u", "y"]
    training:
      design: gain_network
      horizon: 150.0
      ahead_horizon: 0.0
    evaluation:
      horizon: 300.0
      transient: 60.0
      threshold: 0.01
