# System 7: reverse Duffing oscillator, y = x1, training ICs (x0, xhat0) in [-1,1]^2 x [-2,2]^2.
# The shipped model, models/reverse_duffing_x1.pt, is the learned Riccati gain (issue 17, docs/findings.md):
# observer.mode riccati, trained by nn_smo_train with the settings below (training.design riccati) on
# measurements with output noise, --set simulation.measurement_noise_std=0.02 (1 % of the output's spread,
# issue 16's noise_1pct): trained without noise, the gain trusts the output fully (R ~ 1e-9) and
# loses to the gain network at 1 % noise on four of these six plants, by 4-65x (docs/findings.md).
# The gain network (issue 6, docs/results.md), models/gain_network/reverse_duffing_x1.pt, run with
# observer.mode nn: rung 'rk4_high_gain' of python -m experiments.ablate, trained on
# measurements of the finely integrated plant (python -m experiments.ablate --output docs/ablation --systems reverse_duffing --rungs rk4_high_gain).
# The paper's own set-up: the 'paper' preset of python -m experiments.reproduce, model models/paper/reverse_duffing_x1.pt.
/**:
  ros__parameters:
    plant:
      name: reverse_duffing
      output: "x1"
    simulation:
      dt: 0.01
      integrator: "rk4"
      substeps: 2
    observer:
      model: reverse_duffing_x1.pt
      mode: riccati
      # Saturation of the estimate against high-gain peaking (docs/faults.md); a box that
      # holds every state the plant reaches (its test trajectories stay within |x1| < 3.4, |x2| < 2.2).
      estimate_lower: [-5.0, -4.0]
      estimate_upper: [5.0, 4.0]
    gain_network:
      features: ["u", "y", "s", "xhat"]
      output_init: "zero"
      structure: "high_gain"
      output_activation: "tanh"
      output_scale: 2.0
      theta_init: 5.0
    training:
      design: riccati
      trajectories: 32
