# Quadrotor position and heading (OS4 micro quadrotor), thrust and moments as inputs.
# Source: S. Bouabdallah, R. Siegwart, "Backstepping and sliding-mode techniques applied to
# an indoor micro quadrotor", IEEE ICRA 2005, eq. (8)-(9) and Table I (as in
# quadrotor_attitude.yaml; the gyroscopic term is left out here).
# Published: with outputs (x, y, z, psi) the thrust U1 is the only input in x'', y'', z'':
# the decoupling matrix has rank 2, there is no vector relative degree (a dynamic
# extension of U1 is needed, as in the cited work's hierarchical design).
# published_relative_degree: none
name: quadrotor_position
states:
  x: {unit: m, min: -5.0, max: 5.0}
  y: {unit: m, min: -5.0, max: 5.0}
  z: {unit: m, min: 0.0, max: 5.0}
  phi: {unit: rad, min: -0.8, max: 0.8}
  theta: {unit: rad, min: -0.8, max: 0.8}
  psi: {unit: rad, min: -3.0, max: 3.0}
  xd: {unit: m/s, min: -2.0, max: 2.0}
  yd: {unit: m/s, min: -2.0, max: 2.0}
  zd: {unit: m/s, min: -2.0, max: 2.0}
  phid: {unit: rad/s, min: -3.0, max: 3.0}
  thetad: {unit: rad/s, min: -3.0, max: 3.0}
  psid: {unit: rad/s, min: -3.0, max: 3.0}
inputs:
  U1: {description: total thrust, unit: N, min: 0.0, max: 15.0}
  U2: {description: roll thrust difference, unit: N, min: -3.0, max: 3.0}
  U3: {description: pitch thrust difference, unit: N, min: -3.0, max: 3.0}
  U4: {description: yaw moment, unit: N m, min: -0.5, max: 0.5}
outputs:
  y_x: x
  y_y: y
  y_z: z
  y_psi: psi
parameters:
  m: {value: 0.65, unit: kg}
  l: {value: 0.23, unit: m, description: arm length}
  Ix: {value: 7.5e-3, unit: kg m^2}
  Iy: {value: 7.5e-3, unit: kg m^2}
  Iz: {value: 1.3e-2, unit: kg m^2}
  g: {value: 9.81, unit: m/s^2}
dynamics:
  x: xd
  y: yd
  z: zd
  phi: phid
  theta: thetad
  psi: psid
  xd: (cos(phi)*sin(theta)*cos(psi) + sin(phi)*sin(psi))*U1/m
  yd: (cos(phi)*sin(theta)*sin(psi) - sin(phi)*cos(psi))*U1/m
  zd: -g + cos(phi)*cos(theta)*U1/m
  phid: thetad*psid*(Iy - Iz)/Ix + l/Ix*U2
  thetad: phid*psid*(Iz - Ix)/Iy + l/Iy*U3
  psid: phid*thetad*(Ix - Iy)/Iz + U4/Iz
