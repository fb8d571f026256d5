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
  m: {value: 1.0, unit: kg}
  l: {value: 0.5, unit: m}
  g: {value: 9.81, unit: m/s^2}
  b: {value: 0.1, unit: N m s}
  E: {value: 2.0, unit: "-"}          # a SymPy constant name, here a plain parameter (a gear ratio)
dynamics:
  th: om
  om: (-m*g*l*sin(th) - b*om + E/2*tau + l*F*cos(th))/(m*l**2)
controller:
  coefficients: {y: [100.0, 20.0]}
  sample_time: 0.001
