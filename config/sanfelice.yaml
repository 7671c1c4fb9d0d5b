# System 4: Sanfelice-Praly academic system with y = x1 + x2 (weakly observable; x1 grows).
# Beyond the paper (issue 6, docs/results.md): rung 'rk4_high_gain' of python -m experiments.ablate, trained on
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
      mode: "nn"
      integrator: "rk4"
    gain_network:
      features: ["u", "y", "s", "xhat"]
      output_init: "zero"
      structure: "high_gain"
      output_activation: "tanh"
      output_scale: 2.0
      theta_init: 5.0
    training:
      ahead_horizon: 0.5
