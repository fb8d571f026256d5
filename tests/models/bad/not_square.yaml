name: bad
states:
  x1: position
  x2: velocity
inputs:
  u: {}
  v: {}
outputs:
  y: x1
dynamics:
  x1: x2 + v
  x2: u
