# System 3 with the summed output y = x1 + x2.
# Beyond the paper (issue 6, docs/results.md): rung 'rk4_model' of python -m experiments.ablate, trained on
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
    gain_network:
      features: ["u", "y", "s", "xhat"]
