# Issue 7, defect 2: L_g h = 1/(a - b) + 1/(b - a) = 0, so r = 2, not 1 with a singular A.
name: hidden_zero
# a nondimensional test model: every quantity and its time are pure numbers
time_unit: "1"
states: {x1: {unit: "-"}, x2: {unit: "-"}}
inputs: {u: {unit: "-"}}
outputs: {y: x1 + x2}
parameters: {a: {value: 2.0, unit: "-"}, b: {value: 0.5, unit: "-"}}
dynamics:
  x1: x2 + u/(a - b)
  x2: -x1 + u/(b - a)
controller: {poles: {y: [-1, -2]}}
