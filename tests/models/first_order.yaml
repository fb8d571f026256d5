# Relative degree 1: a tank level with a pump (u) and an outflow disturbance (d).
name: first_order
states:
  h: {description: level, unit: m, min: 0.0, max: 2.0}
inputs:
  u: {description: pump command, unit: "-", min: 0.0, max: 1.0}
disturbances:
  d: {description: extra outflow, unit: m^3/s}
outputs:
  y: h
parameters:
  A: {value: 0.5, unit: m^2, description: tank cross-section}
  k: {value: 0.02, unit: m^2.5/s, description: outflow coefficient}
  q: {value: 0.1, unit: m^3/s, description: pump flow at full command}
dynamics:
  h: (q*u - k*sqrt(Abs(h)) - d)/A
controller:
  poles: {y: [-2]}
  sample_time: 0.01
