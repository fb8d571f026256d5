# Relative degree 2: a pendulum with torque input and a force disturbance at the tip.
name: pendulum
states:
  th: {description: angle, unit: rad}
  om: {description: angular velocity, unit: rad/s}
inputs:
  tau: {description: motor torque, unit: N m, min: -20.0, max: 20.0}
disturbances:
  F: {description: tip force, unit: N}
outputs:
  y: th
parameters:
  m: 1.0
  l: 0.5
  g: 9.81
  b: 0.1
  E: 2.0          # a SymPy constant name, here a plain parameter
dynamics:
  th: om
  om: (-m*g*l*sin(th) - b*om + E/2*tau + l*F*cos(th))/(m*l**2)
controller:
  coefficients: {y: [100.0, 20.0]}
  sample_time: 0.001
