# System 3 of the paper: x1' = x2 + sin x1, x2' = -x1 + cos x2, y = x1.
# The shipped model, models/sin_cos_oscillator_x1.pt, is the learned Riccati gain (issue 17, docs/findings.md):
# observer.mode riccati, trained by nn_smo_train with the settings below (training.design riccati) on
# measurements with output noise, --set simulation.measurement_noise_std=0.075 (1 % of the output's spread,
# issue 16's noise_1pct): trained without noise, the gain trusts the output fully (R ~ 1e-9) and
# loses to the gain network at 1 % noise on four of these six plants, by 4-65x (docs/findings.md).
# The gain network (issue 6, docs/results.md), models/gain_network/sin_cos_oscillator_x1.pt, run with
# observer.mode nn: rung 'rk4_high_gain' of python -m experiments.ablate, trained on
# measurements of the finely integrated plant (python -m experiments.ablate --output docs/ablation --systems sin_cos_oscillator --rungs rk4_high_gain).
# The paper's own set-up: the 'paper' preset of python -m experiments.reproduce, model models/paper/sin_cos_oscillator_x1.pt.
# The package's default plant. Used by the nodes (--ros-args --params-file) and the tools.
/**:
  ros__parameters:
    plant:
      name: sin_cos_oscillator
      output: x1
    simulation:
      dt: 0.01
      integrator: "rk4"
      substeps: 2
    observer:
      mode: riccati
      k0: 5.0
      alpha: 0.01
      integrator: "rk4"
      model: sin_cos_oscillator_x1.pt
      # Saturation of the estimate against high-gain peaking (docs/faults.md); a box that
      # holds every state the plant reaches (the plant's orbits stay within |x| < 4.5).
      estimate_lower: [-6.0, -6.0]
      estimate_upper: [6.0, 6.0]
    gain_network:
      features: ["u", "y", "s", "xhat"]
      hidden_width: 64
      hidden_layers: 2
      output_init: "zero"
      structure: "high_gain"
      output_activation: "tanh"
      output_scale: 2.0
      theta_init: 5.0
    training:
      design: riccati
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
