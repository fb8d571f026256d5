# Disturbance decouplable: d enters after the input (r = 2, r_d = 3).
name: decouplable
states:
  x1: position
  x2: velocity
  x3: filtered disturbance
inputs:
  u: {min: -10.0, max: 10.0}
disturbances:
  d: {}
outputs:
  y: x1
dynamics:
  x1: x2
  x2: u + x3
  x3: -x3 + d
controller:
  poles: {y: [-2, -3]}
