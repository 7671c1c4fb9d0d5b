# System 4: Sanfelice-Praly academic system with y = x1 + x2 (weakly observable; x1 grows).
# Beyond the paper (issue 6, docs/results.md): no rung of nn_smo_ablate scored better on
# validation than the paper's set-up here, so models/sanfelice_x1_plus_x2.pt is the paper's model
# (models/paper/sanfelice_x1_plus_x2.pt, the 'paper' preset of nn_smo_reproduce).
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
      mode: nn_smc
      integrator: "euler"
    gain_network:
      features: ["t", "u", "y"]
    training:
      ahead_horizon: 0.0
