# The disturbance never reaches the output: r_d is null.
name: unreached
states:
  x1: position
  x2: velocity
  z: unobserved mode
inputs:
  u: {}
disturbances:
  d: {check_note: ignored by synth}
outputs:
  y: x1
dynamics:
  x1: x2
  x2: -x1 - x2 + u
  z: -z + d
controller:
  poles: {y: [-1, -2]}
