# Min/Max, log, atan2, tanh, an asymmetric input gain through Abs(u) (a sign branch), E and I as parameters.
name: nonsmooth
states:
  x: {min: -5, max: 5}
  v: {}
inputs:
  u: {min: -2, max: 2}
outputs:
  y: x
parameters:
  k: 1.5
  E: 2.0
  I: 0.3
definitions:
  lim: Max(Min(v, 3), -3)
  drag: log(1 + v**2) + atan2(v, 1 + x**2)
dynamics:
  x: lim + 0.1*v
  v: -k*drag + (E + I*cos(x))*u + 0.2*Abs(u) + tanh(x)
controller:
  poles: {y: [-3, -4]}
