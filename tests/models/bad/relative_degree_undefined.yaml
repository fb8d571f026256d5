name: bad
states:
  x1: position
  x2: velocity
  z: drift
inputs:
  u: {}
outputs:
  y: z
dynamics:
  x1: x2
  x2: u
  z: -z
