# System 4: Sanfelice-Praly academic system with y = x1 + x2 (weakly observable; x1 grows).
# The shipped model, models/sanfelice_x1_plus_x2.pt, is the learned Riccati gain (issue 17, docs/findings.md):
# observer.mode riccati, trained by nn_smo_train with the settings below (training.design riccati) on
# measurements with output noise, --set simulation.measurement_noise_std=0.45 (1 % of the output's spread,
# issue 16's noise_1pct): trained without noise, the gain trusts the output fully (R ~ 1e-9) and
# loses to the gain network at 1 % noise on four of these six plants, by 4-65x (docs/findings.md).
# The gain network (issue 6, docs/results.md), models/gain_network/sanfelice_x1_plus_x2.pt, run with
# observer.mode nn: rung 'rk4_high_gain' of python -m experiments.ablate, trained on
# measurements of the finely integrated plant (python -m experiments.ablate --output docs/ablation --systems sanfelice --rungs rk4_high_gain).
# The paper's own set-up: the 'paper' preset of python -m experiments.reproduce, model models/paper/sanfelice_x1_plus_x2.pt.
/**:
  ros__parameters:
    plant:
      name: sanfelice
      output: "x1+x2"
    simulation:
      dt: 0.01
      integrator: "rk4"
      substeps: 2
    observer:
      model: sanfelice_x1_plus_x2.pt
      mode: riccati
      integrator: "rk4"
    gain_network:
      features: ["u", "y", "s", "xhat"]
      output_init: "zero"
      structure: "high_gain"
      output_activation: "tanh"
      output_scale: 2.0
      theta_init: 5.0
    training:
      design: riccati
      ahead_horizon: 0.5
