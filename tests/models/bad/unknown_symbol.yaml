name: bad
states:
  x1: position
  x2: velocity
inputs:
  u: {min: -1.0, max: 1.0}
outputs:
  y: x1
parameters:
  a: 2.0
dynamics:
  x1: x2
  x2: aa*u
