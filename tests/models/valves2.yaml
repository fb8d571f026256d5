# Two independent valve-driven axes: two blocks with their own sign branches.
name: valves2
# a nondimensional test model: every quantity and its time are pure numbers
time_unit: "1"
states:
  p1: {description: pressure 1, min: 0.0, unit: "-"}
  p2: {description: pressure 2, min: 0.0, unit: "-"}
inputs:
  v1: {min: -1.0, max: 1.0, unit: "-"}
  v2: {min: -1.0, max: 1.0, unit: "-"}
disturbances:
  q: {description: leakage, unit: "-"}
outputs:
  y1: p1
  y2: p2
parameters:
  ps: {value: 10.0, unit: "-"}
  kv: {value: 2.0, unit: "-"}
definitions:
  g1: Piecewise((sqrt(Abs(ps - p1)), v1 >= 0), (sqrt(Abs(p1)), True))
  g2: Piecewise((sqrt(Abs(ps - p2)), v2 >= 0), (sqrt(Abs(p2)), True))
dynamics:
  p1: kv*g1*v1 - q
  p2: kv*g2*v2 + 0.1*(p1 - p2)
controller:
  poles: {y1: [-5], y2: [-6]}
