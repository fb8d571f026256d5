# Electro-hydraulic rotary actuator: a servo valve (critically lapped, four lands) driving a hydraulic
# motor (displacement 10 cm^3/rev) that turns an inertia, written as a new user of the field would:
# orifice flow through each land, the motor's internal leakage, the oil's stiffness in each side's
# lines, viscous and Coulomb friction (smoothed at 0.05 rad/s), a load torque.  The valve's spool is
# a 0-3 ms lag the equations do not write; the inertia and the Coulomb friction are uncertain.
# Sources: H. E. Merritt, Hydraulic Control Systems, Wiley 1967, ch. 6 (valve-controlled motor);
# J. Watton, Fluid Power Systems, Prentice Hall 1989, ch. 5 (rotary actuator with inertia load).
name: rotary_actuator
states:
  th:  {description: motor shaft angle, unit: rad, min: -3.5, max: 3.5}
  w:   {description: motor shaft speed, unit: rad/s, min: -20.0, max: 20.0}
  p_A: {description: pressure in motor port A, unit: Pa, min: 0.0, max: "110 bar"}
  p_B: {description: pressure in motor port B, unit: Pa, min: 0.0, max: "110 bar"}
inputs:
  U: {description: normalized servo valve current, min: -1.0, max: 1.0, lag: {max: "3 ms"}}
disturbances:
  T_L: {description: load torque, unit: N m, min: -20.0, max: 20.0}
outputs:
  y: th
parameters:
  J:    {value: 0.01, min: 0.006, max: 0.016, unit: kg m^2, description: inertia of motor and load}
  D_m:  {value: "1.59 cm^3", unit: m^3, description: motor displacement per radian (10 cm^3/rev)}
  b:    {value: 0.02, unit: N m s, description: viscous friction}
  T_c:  {value: 1.0, min: 0.5, max: 2.0, unit: N m, description: Coulomb friction}
  w_s:  {value: 0.05, unit: rad/s, description: speed over which the friction changes sign}
  E:    {value: "1.4 GPa", unit: Pa, description: bulk modulus of the oil}
  V_0:  {value: "100 cm^3", unit: m^3, description: oil volume of each side (port and lines)}
  C_L:  {value: 1.0e-13, unit: m^3/(s Pa), description: internal leakage of the motor}
  k_v:  {value: 2.0e-7, unit: m^3/(s sqrt(Pa)), description: valve flow gain per land at full current}
  p_s:  {value: "100 bar", unit: Pa, description: supply pressure}
  p_t:  {value: "1 bar", unit: Pa, description: tank pressure}
definitions:
  Q_A: "Piecewise((k_v*U*sign(p_s - p_A)*sqrt(Abs(p_s - p_A)), U >= 0),
                  (k_v*U*sign(p_A - p_t)*sqrt(Abs(p_A - p_t)), True))"
  Q_B: "Piecewise((k_v*U*sign(p_B - p_t)*sqrt(Abs(p_B - p_t)), U >= 0),
                  (k_v*U*sign(p_s - p_B)*sqrt(Abs(p_s - p_B)), True))"
  Q_L: C_L*(p_A - p_B)
  T_f: b*w + T_c*tanh(w/w_s)
dynamics:
  th: w
  w: (D_m*(p_A - p_B) - T_f - T_L)/J
  p_A: E/V_0*(Q_A - D_m*w - Q_L)
  p_B: E/V_0*(-Q_B + D_m*w + Q_L)
controller:
  poles: {y: [-60, "-50+50j", "-50-50j"]}
  sample_time: 0.002
  model:
    parameters:
      w_s: {min: "0.05 rad/s", max: "2 rad/s"}   # the controller's friction smoothing: synth design chooses
measurements:
  angle: {expr: th, unit: rad, description: incremental encoder (4096 lines), noise: 1.0e-4}
  pa:    {expr: p_A, unit: Pa, description: pressure transducer A, noise: "0.05 bar"}
  pb:    {expr: p_B, unit: Pa, description: pressure transducer B, noise: "0.05 bar"}
estimator:
  type: ekf
  initial_std: {th: 0.01, w: 1.0, p_A: 1.0e+6, p_B: 1.0e+6, T_L: 5.0}
  process_noise: {th: 1.0e-4, w: 0.1, p_A: 1.0e+4, p_B: 1.0e+4, T_L: 1.0}
scenarios:
  sine:
    duration: 2.5
    sample_time: 0.002
    reference: {y: "0.5*sin(3*t)"}
    disturbance: {T_L: "0"}
    initial_state: {th: 0.0, w: 1.5, p_A: 50.5e5, p_B: 50.5e5}
    disturbance_derivatives: exact
  sine_measured:
    duration: 2.5
    sample_time: 0.002
    reference: {y: "0.5*sin(3*t)"}
    disturbance: {T_L: "0"}
    initial_state: {th: 0.0, w: 1.5, p_A: 50.5e5, p_B: 50.5e5}
    sensors:
      angle: {resolution: 1.5e-3}
      pa: {noise: 5000}
      pb: {noise: 5000}
  load_measured:
    # holding the angle while a load torque of 5 N m comes and goes
    duration: 2.0
    sample_time: 0.002
    reference: {y: "0"}
    disturbance: {T_L: "5*exp(-(t - 1)**2/0.05)"}
    initial_state: {th: 0.0, w: 0.0, p_A: 50.5e5, p_B: 50.5e5}
    sensors:
      angle: {resolution: 1.5e-3}
      pa: {noise: 5000}
      pb: {noise: 5000}
  move_measured:
    # a smooth turn of one radian from rest
    duration: 2.0
    sample_time: 0.002
    reference: {y: "0.5 + 0.5*tanh(5*(t - 0.8))"}
    disturbance: {T_L: "0"}
    initial_state: {th: 0.0, w: 0.0, p_A: 50.5e5, p_B: 50.5e5}
    sensors:
      angle: {resolution: 1.5e-3}
      pa: {noise: 5000}
      pb: {noise: 5000}
