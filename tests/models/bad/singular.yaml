name: bad
states:
  x1: a
  x2: b
inputs:
  u1: {}
  u2: {}
outputs:
  y1: x1
  y2: x2
dynamics:
  x1: u1 + u2
  x2: 2*u1 + 2*u2
