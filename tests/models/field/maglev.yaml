# Magnetic levitation of a steel ball under an electromagnet, written as a new user would: the gap
# measured downward from the magnet, the magnet's force k (i / z)^2, the coil's inductance and
# resistance with the motion's back-EMF, a disturbance force on the ball.  The magnet's constant k is
# uncertain (8e-05 to 1.2e-04 N m^2/A^2: the air gap's geometry and the ball's material).
# Source: W. Barie, J. Chiasson, "Linear and nonlinear state-space controllers for magnetic
# levitation", Int. J. Systems Science 27 (1996) 1153-1163 (model form); values of a teaching rig.
name: maglev
states:
  z: {description: gap between magnet and ball, unit: m, min: "4 mm", max: "20 mm"}
  v: {description: ball velocity (downward), unit: m/s, min: -1.0, max: 1.0}
  i: {description: coil current, unit: A, min: 0.05, max: 3.0}
inputs:
  u: {description: coil voltage, unit: V, min: -30.0, max: 30.0}
disturbances:
  F_d: {description: disturbance force on the ball (downward), unit: N, min: -0.3, max: 0.3}
outputs:
  y: z
parameters:
  m:  {value: 0.05, unit: kg, description: ball mass}
  g:  {value: 9.81, unit: m/s^2}
  k:  {value: 1.0e-4, min: 8.0e-05, max: 1.2e-04, unit: N m^2/A^2, description: magnet force constant}
  R:  {value: 10.0, unit: ohm, description: coil resistance}
  L:  {value: 0.4, unit: H, description: coil inductance}
dynamics:
  z: v
  v: g - k/m*(i/z)**2 + F_d/m
  i: (u - R*i + 2*k*i*v/z**2)/L
controller:
  poles: {y: [-120, "-90+90j", "-90-90j"]}
  sample_time: 0.001
measurements:
  gap:     {expr: z, unit: m, description: inductive gap sensor, noise: 1.0e-5}
  current: {expr: i, unit: A, description: shunt current sensor, noise: 1.0e-3}
estimator:
  type: ekf
  initial_std: {z: 0.005, v: 0.1, i: 0.5, F_d: 0.1}
  process_noise: {z: 1.0e-5, v: 0.01, i: 0.01, F_d: 1.0}
scenarios:
  hold:
    duration: 1.0
    sample_time: 0.001
    reference: {y: "0.01"}
    disturbance: {F_d: "0.1*exp(-(t - 0.5)**2/0.005)"}
    initial_state: {z: 0.01, v: 0.0, i: 0.7}
    disturbance_derivatives: exact
  hold_measured:
    duration: 1.0
    sample_time: 0.001
    reference: {y: "0.01"}
    disturbance: {F_d: "0.1*exp(-(t - 0.5)**2/0.005)"}
    initial_state: {z: 0.01, v: 0.0, i: 0.7}
    sensors:
      gap: {noise: 1.0e-5}
      current: {noise: 1.0e-3}
  move_measured:
    # from a 10 mm to a 12 mm gap
    duration: 1.0
    sample_time: 0.001
    reference: {y: "0.011 + 0.001*tanh(8*(t - 0.4))"}
    disturbance: {F_d: "0"}
    initial_state: {z: 0.01, v: 0.0, i: 0.7}
    sensors:
      gap: {noise: 1.0e-5}
      current: {noise: 1.0e-3}
