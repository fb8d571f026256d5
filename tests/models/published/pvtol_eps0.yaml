# Planar vertical take-off and landing aircraft (PVTOL) without the rolling-moment
# coupling (eps = 0), normalized (g = 1).
# Source: J. Hauser, S. Sastry, G. Meyer, "Nonlinear control design for slightly
# non-minimum phase systems: application to V/STOL aircraft", Automatica 28(4):665-679,
# 1992, eq. (2.1) with eps = 0: x'' = -sin(theta) u1, y'' = cos(theta) u1 - 1, theta'' = u2.
# Published: u2 reaches neither x'' nor y'': the decoupling matrix is singular
# identically, there is no vector relative degree (a dynamic extension is needed).
# published_relative_degree: none
name: pvtol_eps0
# the normalized PVTOL of the source: lengths in units of g T^2 and time in units of T, so every
# quantity is a pure number (g = 1)
time_unit: "1"
states:
  x: {description: horizontal position, unit: "-", min: -5.0, max: 5.0}
  z: {description: vertical position, unit: "-", min: -5.0, max: 5.0}
  theta: {description: roll angle, unit: rad, min: -1.0, max: 1.0}
  xd: {unit: "-", min: -2.0, max: 2.0}
  zd: {unit: "-", min: -2.0, max: 2.0}
  thetad: {unit: rad, min: -2.0, max: 2.0}
inputs:
  u1: {description: thrust (normalized), unit: "-", min: 0.0, max: 3.0}
  u2: {description: rolling moment (normalized), unit: rad, min: -3.0, max: 3.0}
outputs:
  y1: x
  y2: z
dynamics:
  x: xd
  z: zd
  theta: thetad
  xd: -sin(theta)*u1
  zd: cos(theta)*u1 - 1
  thetad: u2
