# The EMPS (electro-mechanical positioning system) of the nonlinear system identification benchmarks:
# a DC motor drives a prismatic axis through a screw; position by the motor's encoder, the force is
# the controller's voltage times the drive's gain.  The benchmark's records (estimation.csv,
# validation.csv beside this file, see README.md) were taken in closed loop under the rig's own
# cascaded P / P controller.  The values below are a new user's first guesses, 40-60 % off the
# published ones (M 95.1089 kg, F_v 203.5034 N s/m, F_c 20.3935 N, OF -3.1648 N: IDIM-LS, Janot,
# Gautier and Brunot 2019); `synth identify` finds them from the records.
name: emps
states:
  q: {description: axis position, unit: m, min: -0.01, max: 0.26}
  v: {description: axis velocity, unit: m/s, min: -1.5, max: 1.5}
inputs:
  U: {description: controller voltage to the drive, unit: V, min: -10.0, max: 10.0}
disturbances:
  F_d: {description: force on the axis (the validation record's pulses), unit: N, min: -20.0, max: 20.0}
outputs:
  y: q
parameters:
  M:    {value: 50.0, min: 20.0, max: 200.0, unit: kg, description: moving mass (reflected inertia)}
  F_v:  {value: 300.0, min: 50.0, max: 600.0, unit: N s/m, description: viscous friction}
  F_c:  {value: 10.0, min: 1.0, max: 60.0, unit: N, description: Coulomb friction}
  OF:   {value: 0.0, min: -20.0, max: 20.0, unit: N, description: force offset (the drive's and the friction's asymmetry)}
  gtau: {value: 35.15065188, unit: N/V, description: drive gain (the benchmark's)}
  v_s:  {value: 0.001, unit: m/s, description: speed over which the Coulomb friction changes sign}
dynamics:
  q: v
  v: (gtau*U - F_v*v - F_c*tanh(v/v_s) - OF + F_d)/M
controller:
  poles: {y: [-20, -25]}
  sample_time: 0.001
measurements:
  pos: {expr: q, unit: m, description: motor encoder through the screw, noise: 1.0e-6}
estimator: {type: ekf}
scenarios:
  track:
    duration: 4.0
    sample_time: 0.001
    reference: {y: "0.12 + 0.1*sin(2*t)"}
    disturbance: {F_d: "0"}
    initial_state: {q: 0.12, v: 0.2}
    sensors:
      pos: {noise: 1.0e-6}
