# Relative degree 1 with an input gain that differs by the sign of q (sign(q)*q); a disturbance times a state.
name: signed_input
# a nondimensional test model: every quantity and its time are pure numbers
time_unit: "1"
states:
  h: {unit: "-"}
inputs:
  q: {unit: "-"}
disturbances:
  w: {unit: "-"}
outputs:
  y: h
dynamics:
  h: (2 + sin(h))*q + 0.5*sign(q)*q + w*h
controller:
  coefficients: {y: [3]}
