# Two independent valve-driven axes: two blocks with their own sign branches.
name: valves2
states:
  p1: {description: pressure 1, min: 0.0}
  p2: {description: pressure 2, min: 0.0}
inputs:
  v1: {min: -1.0, max: 1.0}
  v2: {min: -1.0, max: 1.0}
disturbances:
  q: {description: leakage}
outputs:
  y1: p1
  y2: p2
parameters:
  ps: 10.0
  kv: 2.0
definitions:
  g1: Piecewise((sqrt(Abs(ps - p1)), v1 >= 0), (sqrt(Abs(p1)), True))
  g2: Piecewise((sqrt(Abs(ps - p2)), v2 >= 0), (sqrt(Abs(p2)), True))
dynamics:
  p1: kv*g1*v1 - q
  p2: kv*g2*v2 + 0.1*(p1 - p2)
controller:
  poles: {y1: [-5], y2: [-6]}
