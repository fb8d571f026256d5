# CyberShip II, a 1:70 model of a supply vessel: surge, sway and yaw (3 DOF), fully actuated.
# Source: R. Skjetne, O. N. Smogeli, T. I. Fossen, "Modeling, identification, and adaptive
# maneuvering of CyberShip II: a complete design with experiments", Proc. IFAC CAMS 2004, and
# Modeling, Identification and Control 25(1), 2004: eta' = R(psi) nu, M nu' + C(nu) nu + D(nu) nu
# = tau with M = M_RB + M_A, C = C_RB + C_A, and the identified damping (Table of the paper):
# m = 23.8 kg, I_z = 1.76 kg m^2, x_g = 0.046 m, X_u' = -2, Y_v' = -10, Y_r' = N_v' = 0, N_r' = -1,
# X_u = -0.72253, X_|u|u = -1.32742, X_uuu = -5.86643, Y_v = -0.88965, Y_|v|v = -36.47287,
# Y_|r|v = -0.805, Y_r = -7.25, Y_|v|r = -0.845, Y_|r|r = -3.45, N_v = 0.0313, N_|v|v = 3.95645,
# N_|r|v = 0.13, N_r = -1.9, N_|v|r = 0.08, N_|r|r = -0.75.
# The forces' limits and the states' ranges (a basin of 20 m x 20 m, speeds the model was identified
# for) are assumed here, not from the paper.
# Published: with the positions and the heading as outputs each has relative degree 2, and the
# decoupling matrix R(psi) M^-1 is invertible everywhere (det = 1/det M): no zero dynamics; the
# three inputs are coupled (the rotation mixes surge and sway, M mixes sway and yaw).
# published_relative_degree: [2, 2, 2]
name: cybership2
states:
  xn: {description: north position, unit: m, min: -10.0, max: 10.0}
  ye: {description: east position, unit: m, min: -10.0, max: 10.0}
  psi: {description: heading, unit: rad, min: -3.2, max: 3.2}
  u: {description: surge velocity, unit: m/s, min: -0.5, max: 1.0}
  v: {description: sway velocity, unit: m/s, min: -0.5, max: 0.5}
  r: {description: yaw rate, unit: rad/s, min: -1.0, max: 1.0}
inputs:
  tau_X: {description: surge force, unit: N, min: -4.0, max: 4.0}
  tau_Y: {description: sway force, unit: N, min: -4.0, max: 4.0}
  tau_N: {description: yaw moment, unit: N m, min: -2.0, max: 2.0}
outputs:
  y_n: xn
  y_e: ye
  y_psi: psi
parameters:
  m: {value: 23.8, unit: kg}
  I_z: {value: 1.76, unit: kg m^2}
  x_g: {value: 0.046, unit: m}
  X_ud: {value: -2.0, unit: kg}
  Y_vd: {value: -10.0, unit: kg}
  Y_rd: {value: 0.0, unit: kg m}
  N_vd: {value: 0.0, unit: kg m}
  N_rd: {value: -1.0, unit: kg m^2}
  X_u: {value: -0.72253, unit: kg/s}
  X_uu: {value: -1.32742, unit: kg/m}
  X_uuu: {value: -5.86643, unit: kg s/m^2}
  Y_v: {value: -0.88965, unit: kg/s}
  Y_vv: {value: -36.47287, unit: kg/m}
  Y_rv: {value: -0.805, unit: kg}
  Y_r: {value: -7.25, unit: kg m/s}
  Y_vr: {value: -0.845, unit: kg}
  Y_rr: {value: -3.45, unit: kg m}
  N_v: {value: 0.0313, unit: kg m/s}
  N_vv: {value: 3.95645, unit: kg}
  N_rv: {value: 0.13, unit: kg m}
  N_r: {value: -1.9, unit: kg m^2/s}
  N_vr: {value: 0.08, unit: kg m}
  N_rr: {value: -0.75, unit: kg m^2}
definitions:
  m11: "m - X_ud"
  m22: "m - Y_vd"
  m23: "m*x_g - Y_rd"
  m32: "m*x_g - N_vd"
  m33: "I_z - N_rd"
  det: "m22*m33 - m23*m32"
  d11: "-X_u - X_uu*Abs(u) - X_uuu*u**2"
  d22: "-Y_v - Y_vv*Abs(v) - Y_rv*Abs(r)"
  d23: "-Y_r - Y_vr*Abs(v) - Y_rr*Abs(r)"
  d32: "-N_v - N_vv*Abs(v) - N_rv*Abs(r)"
  d33: "-N_r - N_vr*Abs(v) - N_rr*Abs(r)"
  # tau - C(nu) nu - D(nu) nu, C = C_RB + C_A as in the paper
  F_X: "tau_X + m*(x_g*r + v)*r - (Y_vd*v + (N_vd + Y_rd)*r/2)*r - d11*u"
  F_Y: "tau_Y - m*u*r + X_ud*u*r - d22*v - d23*r"
  F_N: "tau_N - m*(x_g*r + v)*u + m*u*v + (Y_vd*v + (N_vd + Y_rd)*r/2)*u - X_ud*u*v - d32*v - d33*r"
dynamics:
  xn: u*cos(psi) - v*sin(psi)
  ye: u*sin(psi) + v*cos(psi)
  psi: r
  u: F_X/m11
  v: (m33*F_Y - m23*F_N)/det
  r: (m22*F_N - m32*F_Y)/det
controller:
  poles: {y_n: [-1, -1.2], y_e: [-1, -1.2], y_psi: [-1.5, -2]}
