# Pneumatic differential cylinder (bore 25 mm, rod 10 mm, stroke 200 mm) on a proportional 5/3 valve,
# written as a new user of the field would: orifice flow through each land with its choked and
# subsonic branches (Saint-Venant, ISO 6358 in its classical form), adiabatic chambers, Coulomb
# friction smoothed at 10 mm/s in the plant.  The valve's spool is a 0-2 ms lag the equations do not
# write; mass and friction are uncertain.  The controller's model smooths the friction more: how much
# `synth design` chooses (controller.model).
# Sources: E. Richer, Y. Hurmuzlu, "A high performance pneumatic force actuator system", ASME J. Dyn.
# Syst. Meas. Control 122 (2000) 416-425 (chamber and orifice model); Festo DSBC-25 and MPYE-5-1/8
# data sheets (areas, dead volumes, flow at full opening).
name: pneumatic_cylinder
states:
  x:   {description: piston position, unit: m, min: 0.0, max: 0.2}
  v:   {description: piston velocity, unit: m/s, min: -1.0, max: 1.0}
  p_A: {description: pressure in chamber A (absolute), unit: Pa, min: "0.5 bar", max: "7 bar"}
  p_B: {description: pressure in chamber B (absolute), unit: Pa, min: "0.5 bar", max: "7 bar"}
inputs:
  U: {description: normalized spool position, min: -1.0, max: 1.0, lag: {max: "2 ms"}}
disturbances:
  F_L: {description: load force, unit: N, min: -100, max: 100}
outputs:
  y: x
parameters:
  M:     {value: 2.0, min: 1.0, max: 3.0, unit: kg, description: "moving mass (piston, rod, load)"}
  A_A:   {value: "4.9 cm^2", unit: m^2, description: piston area}
  A_B:   {value: "4.12 cm^2", unit: m^2, description: annulus area}
  L:     {value: "200 mm", unit: m, description: stroke}
  V_A0:  {value: "10 cm^3", unit: m^3, description: "dead volume A (port and hose)"}
  V_B0:  {value: "10 cm^3", unit: m^3, description: "dead volume B (port and hose)"}
  p_s:   {value: "7 bar", unit: Pa, description: supply pressure (absolute)}
  p_atm: {value: "1 bar", unit: Pa, description: exhaust pressure}
  kappa: {value: 1.4, unit: "-", description: ratio of specific heats of air}
  R_air: {value: 287.0, unit: J/(kg K), description: gas constant of air}
  T_air: {value: 293.0, unit: K, description: supply temperature}
  C_v:   {value: "8 mm^2", unit: m^2, description: effective orifice area of a land at full opening}
  F_c:   {value: 15.0, min: 5.0, max: 30.0, unit: N, description: Coulomb friction}
  f_v:   {value: 20.0, unit: N s/m, description: viscous friction}
  v_s:   {value: "10 mm/s", unit: m/s, description: velocity over which the friction changes sign}
definitions:
  V_A: V_A0 + A_A*x
  V_B: V_B0 + A_B*(L - x)
  r_c: (2/(kappa + 1))**(kappa/(kappa - 1))
  c_ch: sqrt(kappa*(2/(kappa + 1))**((kappa + 1)/(kappa - 1)))
  c_q: C_v/sqrt(R_air*T_air)
  r_Ain: Min(p_A/p_s, 1)
  r_Bout: Min(p_atm/p_B, 1)
  r_Aout: Min(p_atm/p_A, 1)
  r_Bin: Min(p_B/p_s, 1)
  psi_Ain: "Piecewise((c_ch, r_Ain <= r_c), (sqrt(2*kappa/(kappa - 1)*(r_Ain**(2/kappa) - r_Ain**((kappa + 1)/kappa))), True))"
  psi_Bout: "Piecewise((c_ch, r_Bout <= r_c), (sqrt(2*kappa/(kappa - 1)*(r_Bout**(2/kappa) - r_Bout**((kappa + 1)/kappa))), True))"
  psi_Aout: "Piecewise((c_ch, r_Aout <= r_c), (sqrt(2*kappa/(kappa - 1)*(r_Aout**(2/kappa) - r_Aout**((kappa + 1)/kappa))), True))"
  psi_Bin: "Piecewise((c_ch, r_Bin <= r_c), (sqrt(2*kappa/(kappa - 1)*(r_Bin**(2/kappa) - r_Bin**((kappa + 1)/kappa))), True))"
  m_A: "Piecewise((c_q*U*p_s*psi_Ain, U >= 0), (c_q*U*p_A*psi_Aout, True))"
  m_B: "Piecewise((-c_q*U*p_B*psi_Bout, U >= 0), (-c_q*U*p_s*psi_Bin, True))"
  F_f: f_v*v + F_c*tanh(v/v_s)
dynamics:
  x: v
  v: (p_A*A_A - p_B*A_B - p_atm*(A_A - A_B) - F_f - F_L)/M
  p_A: kappa/V_A*(R_air*T_air*m_A - p_A*A_A*v)
  p_B: kappa/V_B*(R_air*T_air*m_B + p_B*A_B*v)
controller:
  poles: {y: [-50, "-40+40j", "-40-40j"]}
  sample_time: 0.001
  model:
    parameters:
      v_s: {min: "10 mm/s", max: "300 mm/s"}   # the controller's friction smoothing: synth design chooses
measurements:
  s:  {expr: x, unit: m, description: position encoder, noise: 1.0e-5}
  pa: {expr: p_A, unit: Pa, description: pressure sensor A, noise: "5 mbar"}
  pb: {expr: p_B, unit: Pa, description: pressure sensor B, noise: "5 mbar"}
estimator:
  type: ekf
  initial_std: {x: 0.1, v: 0.5, p_A: 2.0e+5, p_B: 2.0e+5, F_L: 50.0}
  process_noise: {x: 1.0e-4, v: 0.1, p_A: 1.0e+4, p_B: 1.0e+4, F_L: 500.0}
scenarios:
  sine:
    duration: 2.5
    sample_time: 0.001
    reference: {y: "0.1 + 0.05*sin(3*t)"}
    disturbance: {F_L: "0"}
    initial_state: {x: 0.1, v: 0.15, p_A: 3.522e5, p_B: 4.0e5}
    disturbance_derivatives: exact
  sine_measured:
    duration: 2.5
    sample_time: 0.001
    reference: {y: "0.1 + 0.05*sin(3*t)"}
    disturbance: {F_L: "0"}
    initial_state: {x: 0.1, v: 0.15, p_A: 3.522e5, p_B: 4.0e5}
    sensors:
      s: {resolution: 1.0e-5}
      pa: {noise: 500}
      pb: {noise: 500}
  load_measured:
    # holding the position while a load of 50 N comes and goes
    duration: 2.0
    sample_time: 0.001
    reference: {y: "0.1"}
    disturbance: {F_L: "50*exp(-(t - 1)**2/0.05)"}
    initial_state: {x: 0.1, v: 0.0, p_A: 3.522e5, p_B: 4.0e5}
    sensors:
      s: {resolution: 1.0e-5}
      pa: {noise: 500}
      pb: {noise: 500}
  move_measured:
    # a smooth move of 100 mm from rest
    duration: 2.0
    sample_time: 0.001
    reference: {y: "0.1 + 0.05*tanh(5*(t - 0.8))"}
    disturbance: {F_L: "0"}
    initial_state: {x: 0.05, v: 0.0, p_A: 3.4e5, p_B: 4.0e5}
    sensors:
      s: {resolution: 1.0e-5}
      pa: {noise: 500}
      pb: {noise: 500}
