# Disturbance decouplable: d enters after the input (r = 2, r_d = 3).
name: decouplable
# a nondimensional test model: every quantity and its time are pure numbers
time_unit: "1"
states:
  x1: {description: position, unit: "-"}
  x2: {description: velocity, unit: "-"}
  x3: {description: filtered disturbance, unit: "-"}
inputs:
  u: {min: -10.0, max: 10.0, unit: "-"}
disturbances:
  d: {unit: "-"}
outputs:
  y: x1
dynamics:
  x1: x2
  x2: u + x3
  x3: -x3 + d
controller:
  poles: {y: [-2, -3]}
