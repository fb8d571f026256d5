name: bad
states:
  x1: position
inputs:
  u: {}
outputs:
  y: x1
parameters:
  a: two
dynamics:
  x1: a*u
