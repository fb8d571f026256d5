# A cart on what is measured: position and the disturbance force only; the velocity comes from a
# derivative filter (estimator type 'filters'), the setpoint through a reference prefilter, and the
# drive has an overlap that <name>_step compensates; <name>_step runs its own gains (step_poles).
name: measured_cart
states:
  x: {description: position, unit: m, min: -1, max: 1}
  v: {description: velocity, unit: m/s, min: -2, max: 2}
inputs:
  u: {description: drive command, unit: N, min: -10, max: 10, overlap: 0.5, overlap_band: 0.1}
disturbances:
  d: {description: load force, unit: N}
outputs:
  y: x
parameters:
  m: {value: 2.0, unit: kg}
  c: {value: 0.5, unit: N s/m}
dynamics:
  x: v
  v: (u - c*v + d)/m
controller:
  poles: {y: [-8, -10]}
  step_poles: {y: [-9, -12]}     # what <name>_step runs on the filtered measurements
  sample_time: 0.002
measurements:
  pos: {expr: x, unit: m, noise: 1.0e-5}
  force: {expr: d, unit: N, noise: 0.01}
estimator:
  type: filters
  filter_corner: 200
reference_filter: {y: 20}
scenarios:
  step:
    duration: 2.0
    sample_time: 0.002
    reference: {y: "0.2"}
    disturbance: {d: "0.5*sin(3*t)"}
    initial_state: {x: 0.0, v: 0.0}
    sensors:
      pos: {resolution: 1.0e-5}
