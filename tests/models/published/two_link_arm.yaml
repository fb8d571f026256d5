# Planar elbow manipulator (two revolute links), in the manipulator form M(q) q'' = F.
# Source: M. W. Spong, S. Hutchinson, M. Vidyasagar, Robot Modeling and Control, Wiley
# 2006, sec. 7.4.1 (the planar elbow manipulator): d11, d12, d22, h = -m2*l1*lc2*sin(q2),
# phi1, phi2 as there. Values: two uniform links of 1 kg and 1 m (lc = l/2, I = m l^2/12).
# Published: fully actuated, M(q) invertible: vector relative degree (2, 2) for the joint
# angles, no zero dynamics (computed torque control).
# published_relative_degree: [2, 2]
name: two_link_arm
inputs:
  tau1: {description: shoulder torque, unit: N m, min: -50.0, max: 50.0}
  tau2: {description: elbow torque, unit: N m, min: -50.0, max: 50.0}
outputs:
  y1: q1
  y2: q2
parameters:
  m1: {value: 1.0, unit: kg}
  m2: {value: 1.0, unit: kg}
  l1: {value: 1.0, unit: m}
  lc1: {value: 0.5, unit: m}
  lc2: {value: 0.5, unit: m}
  I1: {value: 0.08333333333333333, unit: kg m^2}
  I2: {value: 0.08333333333333333, unit: kg m^2}
  g: {value: 9.81, unit: m/s^2}
definitions:
  d11: m1*lc1**2 + m2*(l1**2 + lc2**2 + 2*l1*lc2*cos(q2)) + I1 + I2
  d12: m2*(lc2**2 + l1*lc2*cos(q2)) + I2
  d22: m2*lc2**2 + I2
  h: -m2*l1*lc2*sin(q2)
  phi1: (m1*lc1 + m2*l1)*g*cos(q1) + m2*lc2*g*cos(q1 + q2)
  phi2: m2*lc2*g*cos(q1 + q2)
mechanics:
  coordinates:
    q1: {description: shoulder angle, unit: rad, min: -3.0, max: 3.0}
    q2: {description: elbow angle, unit: rad, min: -3.0, max: 3.0}
  velocities:
    q1: {name: w1, unit: rad/s, min: -5.0, max: 5.0}
    q2: {name: w2, unit: rad/s, min: -5.0, max: 5.0}
  mass_matrix: [[d11, d12], [d12, d22]]
  forces:
    q1: tau1 - 2*h*w1*w2 - h*w2**2 - phi1
    q2: tau2 + h*w1**2 - phi2
controller:
  poles: {y1: [-5, -6], y2: [-5, -6]}
