# The disturbance never reaches the output: r_d is null.
name: unreached
# a nondimensional test model: every quantity and its time are pure numbers
time_unit: "1"
states:
  x1: {description: position, unit: "-"}
  x2: {description: velocity, unit: "-"}
  z: {description: unobserved mode, unit: "-"}
inputs:
  u: {unit: "-"}
disturbances:
  d: {check_note: ignored by synth, unit: "-"}
outputs:
  y: x1
dynamics:
  x1: x2
  x2: -x1 - x2 + u
  z: -z + d
controller:
  poles: {y: [-1, -2]}
