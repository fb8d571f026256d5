# Relative degree 1: a tank level with a pump (u) and an outflow disturbance (d).
name: first_order
states:
  h: {description: level, unit: m, min: 0.0, max: 2.0}
inputs:
  u: {description: pump command, min: 0.0, max: 1.0}
disturbances:
  d: {description: extra outflow, unit: m^3/s}
outputs:
  y: h
parameters:
  A: 0.5
  k: 0.02
  q: 0.1
dynamics:
  h: (q*u - k*sqrt(Abs(h)) - d)/A
controller:
  poles: {y: [-2]}
  sample_time: 0.01
