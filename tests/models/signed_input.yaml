# Relative degree 1 with an input gain that differs by the sign of q (sign(q)*q); a disturbance times a state.
name: signed_input
states:
  h: {}
inputs:
  q: {}
disturbances:
  w: {}
outputs:
  y: h
dynamics:
  h: (2 + sin(h))*q + 0.5*sign(q)*q + w*h
controller:
  coefficients: {y: [3]}
