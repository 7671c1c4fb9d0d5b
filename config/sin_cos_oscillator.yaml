# System 3 of the paper: x1' = x2 + sin x1, x2' = -x1 + cos x2, y = x1.
# The package's default plant. Used by the nodes (--ros-args --params-file) and the tools.
/**:
  ros__parameters:
    plant:
      name: sin_cos_oscillator
      output: x1
    simulation:
      dt: 0.01
      integrator: euler
      horizon: 20.0
    observer:
      mode: nn_smc
      k0: 5.0
      alpha: 0.01
      integrator: euler
      model: sin_cos_oscillator_x1.pt
    gain_network:
      features: ["t", "y"]
      hidden_width: 64
      hidden_layers: 2
    training:
      trajectories: 16
      validation_trajectories: 8
      horizon: 10.0
      adam_steps: 150
      adam_lr: 0.003
      lbfgs_steps: 10
      weight_penalty: 0.001
      seed: 0
    evaluation:
      trajectories: 50
      horizon: 20.0
      transient: 5.0
      threshold: 0.05
