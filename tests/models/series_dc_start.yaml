# A series-wound DC motor started from standstill (i = 0, omega = 0), from the published
# series_dc_motor model (Krause, Wasynczuk, Sudhoff, "Analysis of Electric Machinery", ch. 2):
# L i' = -R i - L_af i omega + V, J omega' = L_af i^2 - f omega. The decoupling coefficient
# 2 L_af i/(J L) of the speed's second derivative vanishes at i = 0, so the law is singular at
# the natural start, and the fallback V = 0 keeps the motor there for ever (an equilibrium).
# `on_singular: 20.0` is the start-up voltage while the law has no value: the current rises in
# one sample and the law takes over.
name: series_dc_start
states:
  i: {description: current, unit: A, min: 0.0, max: 15.0}
  omega: {description: speed, unit: rad/s, min: 0.0, max: 400.0}
inputs:
  V: {description: terminal voltage, unit: V, min: 0.0, max: 250.0, on_singular: 20.0}
outputs:
  y: omega
parameters:
  L: {value: 0.0917, unit: H, description: armature and field inductance}
  R: {value: 7.2, unit: ohm, description: armature and field resistance}
  L_af: {value: 0.1236, unit: H, description: mutual inductance}
  J: {value: 0.0007046, unit: kg m^2, description: inertia}
  f: {value: 0.0004, unit: N m s, description: viscous friction}
dynamics:
  i: (-R*i - L_af*i*omega + V)/L
  omega: (L_af*i**2 - f*omega)/J
controller:
  poles: {y: [-60.0, -80.0]}
scenarios:
  start:
    duration: 1.0
    sample_time: 0.0005
    reference: {y: "100*(1 + tanh((t - 0.3)/0.05))/2"}
    initial_state: {i: 0.0, omega: 0.0}
