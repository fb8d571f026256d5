# Quadrotor altitude and attitude (OS4 micro quadrotor).
# Source: S. Bouabdallah, R. Siegwart, "Backstepping and sliding-mode techniques applied to
# an indoor micro quadrotor", IEEE ICRA 2005, eq. (8)-(9) and Table I: m = 0.65 kg,
# l = 0.23 m, Ix = Iy = 7.5e-3 kg m^2, Iz = 1.3e-2 kg m^2, Jr = 6e-5 kg m^2, g = 9.81;
# U1 thrust, U2..U4 moments; the rotors' residual speed Omega_r (gyroscopic effect) is
# taken as a disturbance.
# Published: with outputs (z, phi, theta, psi) each output has relative degree 2 and the
# decoupling matrix diag(cos(phi)cos(theta)/m, l/Ix, l/Iy, 1/Iz) is invertible for
# |phi|, |theta| < pi/2; Omega_r enters phi'' and theta'' (r_d = r = 2).
# published_relative_degree: [2, 2, 2, 2]
name: quadrotor_attitude
states:
  z: {unit: m, min: 0.0, max: 5.0}
  phi: {unit: rad, min: -0.8, max: 0.8}
  theta: {unit: rad, min: -0.8, max: 0.8}
  psi: {unit: rad, min: -3.0, max: 3.0}
  zd: {unit: m/s, min: -2.0, max: 2.0}
  phid: {unit: rad/s, min: -3.0, max: 3.0}
  thetad: {unit: rad/s, min: -3.0, max: 3.0}
  psid: {unit: rad/s, min: -3.0, max: 3.0}
inputs:
  U1: {description: total thrust, unit: N, min: 0.0, max: 15.0}
  U2: {description: roll thrust difference, unit: N, min: -3.0, max: 3.0}
  U3: {description: pitch thrust difference, unit: N, min: -3.0, max: 3.0}
  U4: {description: yaw moment, unit: N m, min: -0.5, max: 0.5}
disturbances:
  Omega_r: {description: residual rotor speed, unit: rad/s}
outputs:
  y_z: z
  y_phi: phi
  y_theta: theta
  y_psi: psi
parameters:
  m: {value: 0.65, unit: kg}
  l: {value: 0.23, unit: m, description: arm length}
  Ix: {value: 7.5e-3, unit: kg m^2}
  Iy: {value: 7.5e-3, unit: kg m^2}
  Iz: {value: 1.3e-2, unit: kg m^2}
  Jr: {value: 6.0e-5, unit: kg m^2, description: rotor inertia}
  g: {value: 9.81, unit: m/s^2}
dynamics:
  z: zd
  phi: phid
  theta: thetad
  psi: psid
  zd: -g + cos(phi)*cos(theta)*U1/m
  phid: thetad*psid*(Iy - Iz)/Ix - Jr/Ix*thetad*Omega_r + l/Ix*U2
  thetad: phid*psid*(Iz - Ix)/Iy + Jr/Iy*phid*Omega_r + l/Iy*U3
  psid: phid*thetad*(Ix - Iy)/Iz + U4/Iz
controller:
  poles: {y_z: [-2, -3], y_phi: [-8, -10], y_theta: [-8, -10], y_psi: [-4, -5]}
