# Issue 7, defect 2: L_g h = 1/(a - b) + 1/(b - a) = 0, so r = 2, not 1 with a singular A.
name: hidden_zero
states: {x1: {}, x2: {}}
inputs: {u: {}}
outputs: {y: x1 + x2}
parameters: {a: 2.0, b: 0.5}
dynamics:
  x1: x2 + u/(a - b)
  x2: -x1 + u/(b - a)
controller: {poles: {y: [-1, -2]}}
