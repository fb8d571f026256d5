name: bad
states:
  x1: position
inputs:
  u: {}
outputs:
  y: x1
parameters:
  a: .nan
dynamics:
  x1: a*u
