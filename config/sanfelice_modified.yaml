# System 5: system 4 with the nonlinearity moved to x2, y = x1.
# Beyond the paper (issue 6, docs/results.md): rung 'rk4_high_gain' of python -m experiments.ablate, trained on
# measurements of the finely integrated plant (python -m experiments.ablate --output docs/ablation --systems sanfelice_modified --rungs rk4_high_gain).
# The paper's own set-up: the 'paper' preset of python -m experiments.reproduce, model models/paper/sanfelice_modified_x1.pt.
/**:
  ros__parameters:
    plant:
      name: sanfelice_modified
      output: "x1"
    simulation:
      dt: 0.01
      integrator: "rk4"
      substeps: 2
    observer:
      model: sanfelice_modified_x1.pt
      # Saturation of the estimate against high-gain peaking (docs/faults.md); a box that
      # holds every state the plant reaches (its test trajectories stay within |x1| < 4.3, |x2| < 2.7).
      estimate_lower: [-6.0, -4.0]
      estimate_upper: [6.0, 4.0]
      integrator: "rk4"
    gain_network:
      features: ["u", "y", "s", "xhat"]
      output_init: "zero"
      structure: "high_gain"
      output_activation: "tanh"
      output_scale: 2.0
      theta_init: 5.0
