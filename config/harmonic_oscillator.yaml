# System 2: harmonic oscillator with unknown frequency x3 (constant, unmeasured), y = x1. Paper: train x0=[2,-1,3], xhat0=[1,1,2], T=10 s.
/**:
  ros__parameters:
    plant:
      name: harmonic_oscillator
      output: "x1"
    simulation:
      dt: 0.01
    observer:
      model: harmonic_oscillator_x1.pt
    gain_network:
      features: ["t", "y"]
    evaluation:
      transient: 10.0
