# System 3 with the summed output y = x1 + x2.
/**:
  ros__parameters:
    plant:
      name: sin_cos_oscillator
      output: "x1+x2"
    simulation:
      dt: 0.01
    observer:
      model: sin_cos_oscillator_x1_plus_x2.pt
    gain_network:
      features: ["t", "y"]
