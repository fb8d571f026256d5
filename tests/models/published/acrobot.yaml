# Acrobot (two links, the elbow actuated, the shoulder free) balancing upright.
# Source: M. W. Spong, "The swing up control problem for the Acrobot", IEEE Control Systems Magazine
# 15(1):49-55, 1995, eqs. (1)-(5) and its parameters: m1 = m2 = 1 kg, l1 = 1 m, l2 = 2 m, lc1 = 0.5 m,
# lc2 = 1 m, I1 = 0.083 kg m^2, I2 = 0.33 kg m^2, g = 9.8 m/s^2; angles from the horizontal (q1) and
# relative to link 1 (q2), upright at q1 = pi/2, q2 = 0.
# Published: with the actuated joint q2 as the output the relative degree is 2 and the zero
# dynamics (q1, w1) are the two links locked together, an inverted pendulum: unstable (Spong's
# partial feedback linearization of q2 leaves them to the swing-up, non-minimum phase at the top).
# published_relative_degree: [2]
name: acrobot
states:
  q1: {description: shoulder angle from the horizontal, unit: rad, min: -1.0, max: 4.0}
  q2: {description: elbow angle relative to link 1, unit: rad, min: -3.0, max: 3.0}
  w1: {description: shoulder rate, unit: rad/s, min: -10.0, max: 10.0}
  w2: {description: elbow rate, unit: rad/s, min: -10.0, max: 10.0}
inputs:
  tau: {description: elbow torque, unit: N m, min: -40.0, max: 40.0}
outputs:
  y: q2
parameters:
  m1:  {value: 1.0, unit: kg}
  m2:  {value: 1.0, unit: kg}
  l1:  {value: 1.0, unit: m}
  lc1: {value: 0.5, unit: m}
  lc2: {value: 1.0, unit: m}
  I1:  {value: 0.083, unit: kg m^2}
  I2:  {value: 0.33, unit: kg m^2}
  g:   {value: 9.8, unit: m/s^2}
definitions:
  d11: m1*lc1**2 + m2*(l1**2 + lc2**2 + 2*l1*lc2*cos(q2)) + I1 + I2
  d12: m2*(lc2**2 + l1*lc2*cos(q2)) + I2
  d22: m2*lc2**2 + I2
  h1: -m2*l1*lc2*sin(q2)*w2**2 - 2*m2*l1*lc2*sin(q2)*w2*w1
  h2: m2*l1*lc2*sin(q2)*w1**2
  phi1: (m1*lc1 + m2*l1)*g*cos(q1) + m2*lc2*g*cos(q1 + q2)
  phi2: m2*lc2*g*cos(q1 + q2)
  det: d11*d22 - d12**2
dynamics:
  q1: w1
  q2: w2
  w1: (d22*(-h1 - phi1) - d12*(tau - h2 - phi2))/det
  w2: (-d12*(-h1 - phi1) + d11*(tau - h2 - phi2))/det
controller:
  poles: {y: [-8, -10]}
  sample_time: 0.005
scenarios:
  upright_hold:
    duration: 3.0
    sample_time: 0.005
    reference: {y: "0"}
    initial_state: {q1: 1.5708, q2: 0.0, w1: 0.0, w2: 0.0}
