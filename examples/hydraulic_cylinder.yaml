# Hydraulic differential cylinder with proportional valve (Broecker, eq. 7-9).
# Parameter values: the reference set of the project (the paper gives none).  The values are the
# design point; min/max declare what the real machine may have (E_oil moves by tens of percent with
# entrained air and temperature): the build chooses poles that keep the sampled loop stable on all of
# it, and the EKF estimates E_oil, m_ta and F_c online within those ranges.
name: hydraulic_cylinder
description: >-
  Differential cylinder driven by a proportional valve; nonlinear disturbance
  attenuation by tracking control of the piston position (r = 3, r_d = 2).

states:
  x1: {description: piston position, unit: m, min: 0.0, max: 0.5}
  x2: {description: piston velocity, unit: m/s, min: -1.0, max: 1.0}
  x3: {description: pressure in chamber A (p_A), unit: Pa, min: 0.0, max: 25.0e6}
  x4: {description: pressure in chamber B (p_B), unit: Pa, min: 0.0, max: 25.0e6}

inputs:
  U: {description: normalized valve voltage (u/u_max; +-10 V reserve), min: -1.0, max: 1.0,
      lag: {max: 0.005}}   # the spool: 0-5 ms, a first-order lag the equations do not write

disturbances:
  F_d: {description: disturbance force on the load carriage, unit: N, min: -30.0e3, max: 30.0e3}

outputs:
  y: x1

parameters:
  m_ta:    {value: 100.0, min: 80.0, max: 120.0, unit: kg, description: total accelerated mass}
  A_A:     {value: 3.1172e-3, unit: m^2,  description: piston area (bore 63 mm)}
  phi:     {value: 1.6754,    unit: "-",  description: area ratio A_A/A_B (rod 40 mm)}
  E_oil:   {value: 1.2e9, min: 0.8e9, max: 1.6e9, unit: Pa, description: "bulk modulus of the oil (air, temperature)"}
  V_pipeA: {value: 2.0e-4,    unit: m^3,  description: pipe and port volume on side A}
  V_pipeB: {value: 2.0e-4,    unit: m^3,  description: pipe and port volume on side B}
  H:       {value: 0.5,       unit: m,    description: cylinder stroke}
  B_v:     {value: 2.5e-7,    unit: m^3/(s sqrt(Pa)), description: valve flow coefficient}
  K_v:     {value: 1.0,       unit: "-",  description: valve amplification}
  f_vi:    {value: 2000.0,    unit: N s/m, description: viscous friction}
  F_c:     {value: 300.0, min: 200.0, max: 450.0, unit: N, description: Coulomb friction}
  F_s:     {value: 200.0,     unit: N,    description: static (Stribeck) friction excess}
  c_s:     {value: 0.01,      unit: m/s,  description: Stribeck velocity}
  p0:      {value: 80.0e5,    unit: Pa,   description: supply pressure}
  pt:      {value: 1.0e5,     unit: Pa,   description: tank pressure}

definitions:
  V_A: V_pipeA + x1*A_A
  V_B: V_pipeB + (H - x1)*A_A/phi
  F_f: "Piecewise((f_vi*x2 + F_c + F_s*exp(-x2/c_s), x2 >= 0),
                  (f_vi*x2 - F_c - F_s*exp(x2/c_s), x2 < 0))"
  a1: "Piecewise((sign(p0 - x3)*sqrt(Abs(p0 - x3)), U >= 0),
                 (sign(x3 - pt)*sqrt(Abs(x3 - pt)), U < 0))"
  a2: "Piecewise((sign(x4 - pt)*sqrt(Abs(x4 - pt)), U >= 0),
                 (sign(p0 - x4)*sqrt(Abs(p0 - x4)), U < 0))"

dynamics:
  x1: x2
  x2: ((x3 - x4/phi)*A_A - F_f - F_d)/m_ta
  x3: E_oil/V_A*(-A_A*x2 + B_v*K_v*a1*U)
  x4: E_oil/V_B*(A_A/phi*x2 - B_v*K_v*a2*U)

controller:
  poles: {y: [-300, "-50+50j", "-50-50j"]}
  sample_time: 0.004
  # Near a reversal (|x2| < 5 mm/s) the law takes the friction's side from the reference's velocity
  # instead of the measured or estimated one: at the reversal the law then overcomes the breakaway
  # friction in the direction the piston is to move, instead of holding it stuck (README "Friction").
  jump_side: {x2: 0.005}

# What the testbed measures (position by an incremental encoder, both chamber pressures, the
# load force); <name>_step reconstructs the velocity and dF_d/dt (and F_d where it is not measured).
measurements:
  s:   {expr: x1, unit: m, description: incremental encoder, noise: 3.0e-7}
  p_A: {expr: x3, unit: Pa, description: pressure transducer A, noise: 5.0e+3}
  p_B: {expr: x4, unit: Pa, description: pressure transducer B, noise: 5.0e+3}
  F:   {expr: F_d, unit: N, description: force sensor, noise: 20.0}

# The EKF's tuning (fields of the params struct; README "Estimation"): typical magnitudes (the
# starting uncertainty, and the scale of the covariance) and process noise per sqrt(s).
estimator:
  type: ekf
  initial_std: {x1: 0.5, x2: 0.1, x3: 5.0e+6, x4: 5.0e+6, F_d: 2.0e+4}
  # F_d's noise drives dF_d/dt: at 1e6 N/s/sqrt(s) the disturbance observer without the force sensor
  # made the sampled loop unstable at E_oil = 1.6 GPa whatever the poles (synth analyze: rho 1.34)
  process_noise: {x1: 1.0e-4, x2: 1.0e-2, x3: 5.0e+4, x4: 5.0e+4, F_d: 1.0e+5}
  parameters: [E_oil, m_ta, F_c]   # estimated online as slowly varying states, kept inside their ranges

scenarios:
  bell:
    duration: 10.0
    sample_time: 0.004
    reference: {y: "0.05*sin(1.5*t) + 0.25"}
    disturbance: {F_d: "20e3*exp(-(t - 3)**2/1.0)"}
    initial_state: {x1: 0.25, x2: 0.075, x3: 25.3284e5, x4: 40.0e5}
    disturbance_derivatives: exact
  damped:
    duration: 10.0
    sample_time: 0.004
    reference: {y: "0.05*sin(1.5*t) + 0.25"}
    disturbance:
      F_d: "sqrt(20e3**2 + (0.1*3.25*20e3)**2/3.2337**2)*exp(-0.1*3.25*t)*cos(3.2337*t - 0.1002)"
    initial_state: {x1: 0.25, x2: 0.075, x3: 71.5688e5, x4: 10.0e5}
    disturbance_derivatives: exact
  damped_physical:
    # damped on a physical plant: absolute pressures cannot fall below zero (cavitation) and
    # the piston stops at the end of its stroke, as on the testbed; the controller is unchanged.
    duration: 10.0
    sample_time: 0.004
    reference: {y: "0.05*sin(1.5*t) + 0.25"}
    disturbance:
      F_d: "sqrt(20e3**2 + (0.1*3.25*20e3)**2/3.2337**2)*exp(-0.1*3.25*t)*cos(3.2337*t - 0.1002)"
    initial_state: {x1: 0.25, x2: 0.075, x3: 71.5688e5, x4: 10.0e5}
    disturbance_derivatives: exact
    plant:
      limits:
        x1: {min: 0.0, max: 0.5, stop: x2}
        x3: {min: 0.0}
        x4: {min: 0.0}
  bell_estimated:
    duration: 10.0
    sample_time: 0.004
    reference: {y: "0.05*sin(1.5*t) + 0.25"}
    disturbance: {F_d: "20e3*exp(-(t - 3)**2/1.0)"}
    initial_state: {x1: 0.25, x2: 0.075, x3: 25.3284e5, x4: 40.0e5}
    disturbance_derivatives: estimated
  bell_measured:
    # bell on what the testbed measures: <name>_step estimates the velocity and dF_d/dt (EKF)
    duration: 10.0
    sample_time: 0.004
    reference: {y: "0.05*sin(1.5*t) + 0.25"}
    disturbance: {F_d: "20e3*exp(-(t - 3)**2/1.0)"}
    initial_state: {x1: 0.25, x2: 0.075, x3: 25.3284e5, x4: 40.0e5}
    sensors:
      s:   {resolution: 1.0e-6}
      p_A: {noise: 5.0e+3}
      p_B: {noise: 5.0e+3}
      F:   {noise: 20.0}
  damped_measured:
    duration: 10.0
    sample_time: 0.004
    reference: {y: "0.05*sin(1.5*t) + 0.25"}
    disturbance:
      F_d: "sqrt(20e3**2 + (0.1*3.25*20e3)**2/3.2337**2)*exp(-0.1*3.25*t)*cos(3.2337*t - 0.1002)"
    initial_state: {x1: 0.25, x2: 0.075, x3: 71.5688e5, x4: 10.0e5}
    sensors:
      s:   {resolution: 1.0e-6}
      p_A: {noise: 5.0e+3}
      p_B: {noise: 5.0e+3}
      F:   {noise: 20.0}
  bell_no_force_sensor:
    # bell without the force sensor: the EKF estimates F_d and dF_d/dt (a disturbance observer)
    duration: 10.0
    sample_time: 0.004
    reference: {y: "0.05*sin(1.5*t) + 0.25"}
    disturbance: {F_d: "20e3*exp(-(t - 3)**2/1.0)"}
    initial_state: {x1: 0.25, x2: 0.075, x3: 25.3284e5, x4: 40.0e5}
    sensors:
      s:   {resolution: 1.0e-6}
      p_A: {noise: 5.0e+3}
      p_B: {noise: 5.0e+3}
      F:   {present: false}

