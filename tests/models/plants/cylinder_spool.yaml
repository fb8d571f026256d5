# The cylinder with a first-order valve spool (time constant T_v): a plant model for
# `synth simulate --plant`, with one more state than the controller's model; the flows
# follow the spool s instead of the command U.
name: cylinder_spool_plant
description: >-
  Plant model: the differential cylinder whose valve spool follows the command U
  with a first-order lag (T_v = 2 ms).

states:
  x1: {description: piston position, unit: m, min: 0.0, max: 0.5}
  x2: {description: piston velocity, unit: m/s}
  x3: {description: pressure in chamber A (p_A), unit: Pa, min: 0.0}
  x4: {description: pressure in chamber B (p_B), unit: Pa, min: 0.0}
  s: {description: valve spool position (normalized), unit: "-", nominal: 0.0}

inputs:
  U: {description: normalized valve voltage (u/u_max; +-10 V reserve), min: -1.0, max: 1.0}

disturbances:
  F_d: {description: disturbance force on the load carriage, unit: N}

outputs:
  y: x1

parameters:
  m_ta:    {value: 100.0,     unit: kg,   description: total accelerated mass}
  A_A:     {value: 3.1172e-3, unit: m^2,  description: piston area (bore 63 mm)}
  phi:     {value: 1.6754,    unit: "-",  description: area ratio A_A/A_B (rod 40 mm)}
  E_oil:   {value: 1.2e9,     unit: Pa,   description: bulk modulus of the oil}
  V_pipeA: {value: 2.0e-4,    unit: m^3,  description: pipe and port volume on side A}
  V_pipeB: {value: 2.0e-4,    unit: m^3,  description: pipe and port volume on side B}
  H:       {value: 0.5,       unit: m,    description: cylinder stroke}
  B_v:     {value: 2.5e-7,    unit: m^3/(s sqrt(Pa)), description: valve flow coefficient}
  K_v:     {value: 1.0,       unit: "-",  description: valve amplification}
  f_vi:    {value: 2000.0,    unit: N s/m, description: viscous friction}
  F_c:     {value: 300.0,     unit: N,    description: Coulomb friction}
  F_s:     {value: 200.0,     unit: N,    description: static (Stribeck) friction excess}
  c_s:     {value: 0.01,      unit: m/s,  description: Stribeck velocity}
  p0:      {value: 80.0e5,    unit: Pa,   description: supply pressure}
  pt:      {value: 1.0e5,     unit: Pa,   description: tank pressure}
  T_v:     {value: 0.002,     unit: s,    description: spool time constant}

definitions:
  V_A: V_pipeA + x1*A_A
  V_B: V_pipeB + (H - x1)*A_A/phi
  F_f: "Piecewise((f_vi*x2 + F_c + F_s*exp(-x2/c_s), x2 >= 0),
                  (f_vi*x2 - F_c - F_s*exp(x2/c_s), x2 < 0))"
  a1: "Piecewise((sign(p0 - x3)*sqrt(Abs(p0 - x3)), s >= 0),
                 (sign(x3 - pt)*sqrt(Abs(x3 - pt)), s < 0))"
  a2: "Piecewise((sign(x4 - pt)*sqrt(Abs(x4 - pt)), s >= 0),
                 (sign(p0 - x4)*sqrt(Abs(p0 - x4)), s < 0))"

dynamics:
  x1: x2
  x2: ((x3 - x4/phi)*A_A - F_f - F_d)/m_ta
  x3: E_oil/V_A*(-A_A*x2 + B_v*K_v*a1*s)
  x4: E_oil/V_B*(A_A/phi*x2 - B_v*K_v*a2*s)
  s: (U - s)/T_v
