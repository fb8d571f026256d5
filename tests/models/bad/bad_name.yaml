name: bad
states:
  x-1: position
inputs:
  u: {}
outputs:
  y: x1
dynamics:
  x1: u
