# System 7 with measurement noise w ~ N(0, 0.01) (std 0.1 read from variance 0.01).
# The shipped model, models/reverse_duffing_x1_noisy.pt, is the learned Riccati gain (issue 17, docs/findings.md):
# observer.mode riccati, trained by nn_smo_train with the settings below (training.design riccati).
# The gain network (issue 6, docs/results.md), models/gain_network/reverse_duffing_x1_noisy.pt, run with
# observer.mode nn: rung 'rk4_late_x100' of python -m experiments.ablate, trained on
# measurements of the finely integrated plant (python -m experiments.ablate --output docs/ablation --systems reverse_duffing_noisy --rungs rk4_late_x100).
# The paper's own set-up: the 'paper' preset of python -m experiments.reproduce, model models/paper/reverse_duffing_x1_noisy.pt.
/**:
  ros__parameters:
    plant:
      name: reverse_duffing
      output: "x1"
    simulation:
      dt: 0.01
      measurement_noise_std: 0.1
      integrator: "rk4"
      substeps: 2
    observer:
      # Scored without a box (docs/results.md); true holds the estimate in the plant's
      # declared state range, as the nodes do by default.
      estimate_saturation: false
      model: reverse_duffing_x1_noisy.pt
      mode: riccati
    gain_network:
      features: ["u", "y", "s", "xhat"]
    training:
      design: riccati
      trajectories: 32
      late_output_weight: 1000.0
      late_start: 5.0
