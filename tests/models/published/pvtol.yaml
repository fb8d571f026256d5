# Planar vertical take-off and landing aircraft (PVTOL), normalized (g = 1).
# Source: J. Hauser, S. Sastry, G. Meyer, "Nonlinear control design for slightly
# non-minimum phase systems: application to V/STOL aircraft", Automatica 28(4):665-679,
# 1992, eq. (2.1): x'' = -sin(theta) u1 + eps cos(theta) u2, y'' = cos(theta) u1 +
# eps sin(theta) u2 - 1, theta'' = u2. The coupling eps > 0 is small (0.1 here).
# Published: with outputs (x, y) the vector relative degree is (2, 2), det A = -eps, and
# the zero dynamics eps*theta'' = sin(theta) + ... are unstable: non-minimum phase.
# published_relative_degree: [2, 2]
name: pvtol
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
parameters:
  eps: {value: 0.1, unit: "-", description: coupling of the rolling moment into the lateral force}
dynamics:
  x: xd
  z: zd
  theta: thetad
  xd: -sin(theta)*u1 + eps*cos(theta)*u2
  zd: cos(theta)*u1 + eps*sin(theta)*u2 - 1
  thetad: u2
controller:
  poles: {y1: [-1, -1.5], y2: [-1, -1.5]}
scenarios:
  hover:
    duration: 5.0
    sample_time: 0.01
    reference: {y1: "0.2*t", y2: "0"}
    initial_state: {x: 0.0, z: 0.0, theta: 0.0, xd: 0.0, zd: 0.0, thetad: 0.0}
