# System 6, experiment 1: three tanks (AMIRA DTS200 parameters), no inflow (u = 0), y = x2. Levels in m, time in s.
/**:
  ros__parameters:
    plant:
      name: three_tank
      output: "x2"
    simulation:
      dt: 0.1
      horizon: 300.0
    input:
      kind: zero
    observer:
      xhat0: [0.3, 0.3, 0.3]
      model: three_tank_x2.pt
    gain_network:
      features: ["t", "u", "y"]
    training:
      horizon: 150.0
    evaluation:
      horizon: 300.0
      transient: 60.0
      threshold: 0.01
