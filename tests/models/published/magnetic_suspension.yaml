# Magnetic suspension of a steel ball.
# Source: H. K. Khalil, Nonlinear Systems, 3rd ed., Prentice Hall 2002, Exercise 1.18
# (model) with the numbers used in its later exercises: m = 0.1 kg, k = 0.001 N/(m/s),
# g = 9.81 m/s^2, a = 0.05 m, L0 = 0.01 H, L1 = 0.02 H, R = 1 Ohm; x1 = ball position
# (measured downwards from the magnet), x2 its velocity, x3 the coil current, u the voltage.
# Published: with y = x1 the relative degree is 3 (the voltage acts through the current,
# with a coefficient proportional to x3: not defined at zero current).
# published_relative_degree: [3]
name: magnetic_suspension
states:
  x1: {description: ball position below the magnet, unit: m, min: 0.01, max: 0.2}
  x2: {description: ball velocity, unit: m/s, min: -1.0, max: 1.0}
  x3: {description: coil current, unit: A, min: 0.1, max: 5.0}
inputs:
  u: {description: coil voltage, unit: V, min: -30.0, max: 30.0}
outputs:
  y: x1
parameters:
  m: {value: 0.1, unit: kg}
  k: {value: 0.001, unit: N s/m, description: viscous friction}
  g: {value: 9.81, unit: m/s^2}
  a: {value: 0.05, unit: m}
  L0: {value: 0.01, unit: H}
  L1: {value: 0.02, unit: H}
  R: {value: 1.0, unit: ohm}
definitions:
  L: L1 + L0/(1 + x1/a)
dynamics:
  x1: x2
  x2: g - k/m*x2 - L0*a*x3**2/(2*m*(a + x1)**2)
  x3: (-R*x3 + L0*a*x2*x3/(a + x1)**2 + u)/L
controller:
  poles: {y: [-20, -25, -30]}
  sample_time: 0.001
