# System 3 with the summed output y = x1 + x2.
# The shipped model, models/sin_cos_oscillator_x1_plus_x2.pt, is the learned Riccati gain (issue 17, docs/findings.md):
# observer.mode riccati, trained by nn_smo_train with the settings below (training.design riccati) on
# measurements with output noise, --set simulation.measurement_noise_std=0.11 (1 % of the output's spread,
# issue 16's noise_1pct): trained without noise, the gain trusts the output fully (R ~ 1e-9) and
# loses to the gain network at 1 % noise on four of these six plants, by 4-65x (docs/findings.md).
# The gain network (issue 6, docs/results.md), models/gain_network/sin_cos_oscillator_x1_plus_x2.pt, run with
# observer.mode nn: rung 'rk4_model' of python -m experiments.ablate, trained on
# measurements of the finely integrated plant (python -m experiments.ablate --output docs/ablation --systems sin_cos_oscillator_sum --rungs rk4_model).
# The paper's own set-up: the 'paper' preset of python -m experiments.reproduce, model models/paper/sin_cos_oscillator_x1_plus_x2.pt.
/**:
  ros__parameters:
    plant:
      name: sin_cos_oscillator
      output: "x1+x2"
    simulation:
      dt: 0.01
      integrator: "rk4"
      substeps: 2
    observer:
      # Scored without a box (docs/results.md); true holds the estimate in the plant's
      # declared state range, as the nodes do by default.
      estimate_saturation: false
      model: sin_cos_oscillator_x1_plus_x2.pt
      mode: riccati
    gain_network:
      features: ["u", "y", "s", "xhat"]
    training:
      design: riccati
