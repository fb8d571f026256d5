# Issue 7, defect 3: an input inside a definition hides a cancellation: y' = a*acc + u = -p.
name: late_definition
# a nondimensional test model: every quantity and its time are pure numbers
time_unit: "1"
states: {p: {unit: "-"}, v: {unit: "-"}, w: {unit: "-"}}
inputs: {u: {unit: "-"}}
outputs: {y: a*v + w}
parameters: {a: {value: 2.0, unit: "-"}}
definitions:
  acc: (-p - u)/a
dynamics: {p: v, v: acc, w: u}
controller: {poles: {y: [-1, -2, -3]}}
