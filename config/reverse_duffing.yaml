# System 7: reverse Duffing oscillator, y = x1, training ICs (x0, xhat0) in [-1,1]^2 x [-2,2]^2.
# Beyond the paper (issue 6, docs/results.md): rung 'rk4_high_gain' of python -m experiments.ablate, trained on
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
      trajectories: 32
