# MIMO 2x2 with coupling in the decoupling matrix; the disturbance reaches y1 at
# order 2 (= r) and y2 only at order 3 (> r).
name: mimo
# a nondimensional test model: every quantity and its time are pure numbers
time_unit: "1"
states:
  x1: {description: position 1, unit: "-"}
  x2: {description: position 2, unit: "-"}
  x3: {description: velocity 1, unit: "-"}
  x4: {description: velocity 2, unit: "-"}
inputs:
  u1: {min: -50.0, max: 50.0, unit: "-"}
  u2: {min: -50.0, max: 50.0, unit: "-"}
disturbances:
  d: {description: force on axis 1, unit: "-"}
outputs:
  y1: x1
  y2: x2
parameters:
  k: {value: 0.5, unit: "-"}
  c: {value: 0.3, unit: "-"}
  damping: {value: 0.2, unit: "-"}
definitions:
  s: sin(x2)
dynamics:
  x1: x3
  x2: x4
  x3: u1 + k*s*u2 + d
  x4: c*cos(x1)*u1 + u2 - damping*x4 + x3
controller:
  poles: {y1: [-4, -5], y2: [-3, -3]}
