# System 4: Sanfelice-Praly academic system with y = x1 + x2 (weakly observable; x1 grows).
/**:
  ros__parameters:
    plant:
      name: sanfelice
      output: "x1+x2"
    simulation:
      dt: 0.01
    observer:
      model: sanfelice_x1_plus_x2.pt
    gain_network:
      features: ["t", "y"]
