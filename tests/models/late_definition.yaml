# Issue 7, defect 3: an input inside a definition hides a cancellation: y' = a*acc + u = -p.
name: late_definition
states: {p: {}, v: {}, w: {}}
inputs: {u: {}}
outputs: {y: a*v + w}
parameters: {a: 2.0}
definitions:
  acc: (-p - u)/a
dynamics: {p: v, v: acc, w: u}
controller: {poles: {y: [-1, -2, -3]}}
