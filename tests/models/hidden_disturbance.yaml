# The disturbance reaches y = x1 structurally at order 2 (x2' = d and x3' = d, both in y'),
# but its two paths cancel: y'' = d - d = 0, and y never depends on d (r_d undefined).
# The structural search must notice the cancellation and not report r_d = 2.
name: hidden_disturbance
# a nondimensional test model: every quantity and its time are pure numbers
time_unit: "1"
states: {x1: {unit: "-"}, x2: {unit: "-"}, x3: {unit: "-"}}
inputs: {u: {unit: "-"}}
disturbances: {d: {unit: "-"}}
outputs: {y: x1}
dynamics:
  x1: x2 - x3 + u
  x2: d - x2
  x3: d - x3
controller: {poles: {y: [-1]}}
