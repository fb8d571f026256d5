# An input-switched definition used in the drift of every branch (issue 8):
# `g` is 2*x1 for U >= 0 and x1 below, so w differs per branch although its
# text does not; the C must compute g on each branch.
name: switched_definition
# a nondimensional test model: every quantity and its time are pure numbers
time_unit: "1"
states: {x1: {unit: "-"}}
inputs: {U: {min: -1, max: 1, unit: "-"}}
outputs: {y: x1}
definitions:
  g: Piecewise((2*x1, U >= 0), (x1, True))
dynamics:
  x1: g + U
controller: {poles: {y: [-2]}}
