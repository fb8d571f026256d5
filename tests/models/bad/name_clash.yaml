name: bad
states:
  x1: position
inputs:
  u: {}
outputs:
  y: x1
parameters:
  x1: 1.0
dynamics:
  x1: u
