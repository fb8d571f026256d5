name: bad
states:
  x1: {description: position, units: m}
  x2: velocity
inputs:
  u: {}
outputs:
  y: x1
dynamics:
  x1: x2
  x2: u
