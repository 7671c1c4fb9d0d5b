# System 5: system 4 with the nonlinearity moved to x2, y = x1.
/**:
  ros__parameters:
    plant:
      name: sanfelice_modified
      output: "x1"
    simulation:
      dt: 0.01
    observer:
      model: sanfelice_modified_x1.pt
    gain_network:
      features: ["t", "y"]
