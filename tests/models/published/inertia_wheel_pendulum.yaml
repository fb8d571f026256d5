# Inertia (reaction) wheel pendulum, written as a Lagrangian, with Spong's linearizing output.
# Source (model and parameters): ackrep model collection, "inertia wheel pendulum" (key AVCTR,
# github.com/ackrep-org/ackrep_data, system_models/inertia_wheel_pendulum_system):
# m1 = 0.5 kg, m2 = 1 kg, l1 = 0.5 m, s1 = 0.25 m, J1 = 0.02 kg m^2, J2 = 0.002 kg m^2,
# g = 10 m/s^2; q1 pendulum angle (0 upright), q2 wheel angle relative to the pendulum,
# the motor torque acts on q2.
# Output: M. W. Spong, P. Corke, R. Lozano, "Nonlinear control of the reaction wheel
# pendulum", Automatica 37(11):1845-1851, 2001: y = d11*q1 + d12*q2, whose derivative is
# the generalized momentum of q1 (no input acts on q1), is a linearizing output:
# y'' = -dV/dq1, and the torque first appears in y'''' (relative degree 4 = n, no zero
# dynamics). y' and y'' contain the torque only in a combination that cancels exactly.
# published_relative_degree: [4]
name: inertia_wheel_pendulum
inputs:
  tau: {description: motor torque on the wheel, unit: N m, min: -5.0, max: 5.0}
outputs:
  y: (m1*s1**2 + m2*l1**2 + J1 + J2)*q1 + J2*q2
parameters:
  m1: {value: 0.5, unit: kg, description: mass of the pendulum}
  m2: {value: 1.0, unit: kg, description: mass of the wheel}
  l1: {value: 0.5, unit: m, description: length of the pendulum}
  s1: {value: 0.25, unit: m, description: distance to the pendulum's centre of mass}
  J1: {value: 0.02, unit: kg m^2, description: inertia of the pendulum}
  J2: {value: 0.002, unit: kg m^2, description: inertia of the wheel}
  g: {value: 10.0, unit: m/s^2}
mechanics:
  coordinates:
    q1: {description: pendulum angle (0 upright), unit: rad, min: -1.2, max: 1.2}
    q2: {description: wheel angle relative to the pendulum, unit: rad, min: -10.0, max: 10.0}
  velocities:
    q1: {name: w1, unit: rad/s, min: -5.0, max: 5.0}
    q2: {name: w2, unit: rad/s, min: -50.0, max: 50.0}
  kinetic: (m1*s1**2 + m2*l1**2)*w1**2/2 + J1*w1**2/2 + J2*(w1 + w2)**2/2
  potential: (m1*s1 + m2*l1)*g*(cos(q1) - 1)
  forces: {q2: tau}
controller:
  poles: {y: [-4, -5, -6, -7]}
