# System 2: harmonic oscillator with unknown frequency x3 (constant, unmeasured), y = x1. Paper: train x0=[2,-1,3], xhat0=[1,1,2], T=10 s.
# The shipped model, models/harmonic_oscillator_x1.pt, is the learned Riccati gain (issue 17, docs/findings.md):
# observer.mode riccati, trained by nn_smo_train with the settings below (training.design riccati) on
# measurements with output noise, --set simulation.measurement_noise_std=0.045 (1 % of the output's spread,
# issue 16's noise_1pct): trained without noise, the gain trusts the output fully (R ~ 1e-9) and
# loses to the gain network at 1 % noise on four of these six plants, by 4-65x (docs/findings.md).
# The gain network (issue 6, docs/results.md), models/gain_network/harmonic_oscillator_x1.pt, run with
# observer.mode nn_smc and observer.integrator euler: rung 'state_features' of python -m experiments.ablate, trained on
# measurements of the finely integrated plant (python -m experiments.ablate --output docs/ablation --systems harmonic_oscillator --rungs state_features).
# The paper's own set-up: the 'paper' preset of python -m experiments.reproduce, model models/paper/harmonic_oscillator_x1.pt.
/**:
  ros__parameters:
    plant:
      name: harmonic_oscillator
      output: "x1"
    simulation:
      dt: 0.01
      integrator: "rk4"
      substeps: 2
    observer:
      model: harmonic_oscillator_x1.pt
      mode: riccati
      integrator: "rk4"
      # The plant declares a box (state_range), which the Riccati trainer uses to refuse
      # implausible calibrations; the estimate is not clipped to it: the shipped gain and the
      # v2 bar were made without clipping.
      estimate_saturation: false
    gain_network:
      features: ["u", "y", "s", "xhat"]
    evaluation:
      transient: 10.0
    training:
      design: riccati
      ahead_horizon: 0.0
