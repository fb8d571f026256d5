# A cart whose mass the EKF estimates online (1.5 .. 3 kg), with the gains of <name>_step scheduled
# on that estimate: faster poles for the light cart, slower for the heavy one, mixed linearly between
# them (controller.schedule; README "Design").
name: scheduled_cart
states:
  x: {description: position, unit: m, min: -1, max: 1}
  v: {description: velocity, unit: m/s, min: -2, max: 2}
inputs:
  u: {description: drive command, unit: N, min: -20, max: 20}
disturbances:
  d: {description: load force, unit: N, min: -5, max: 5}
outputs:
  y: x
parameters:
  m: {value: 2.0, min: 1.5, max: 3.0, unit: kg, description: moved mass}
  c: {value: 0.5, unit: N s/m}
dynamics:
  x: v
  v: (u - c*v + d)/m
controller:
  poles: {y: [-8, -10]}
  sample_time: 0.01
  schedule:
    over: [m]
    step_poles:
      - {at: {m: min}, y: [-12, -15]}
      - {at: {m: max}, y: [-6, -9]}
measurements:
  pos: {expr: x, unit: m, noise: 1.0e-5}
  force: {expr: d, unit: N, noise: 0.01}
estimator:
  type: ekf
  initial_std: {x: 0.1, v: 0.5, d: 1.0}
  parameters: [m]
scenarios:
  sine:
    duration: 4.0
    sample_time: 0.01
    reference: {y: "0.3*sin(3*t)"}
    disturbance: {d: "0.2*sin(2*t)"}
    initial_state: {x: 0.0, v: 0.0}
    sensors: {pos: {noise: 1.0e-5}, force: {noise: 0.01}}
