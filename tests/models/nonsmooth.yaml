# Min/Max, log, atan2, tanh, an asymmetric input gain through Abs(u) (a sign branch), E and I as parameters.
name: nonsmooth
# a nondimensional test model: every quantity and its time are pure numbers
time_unit: "1"
states:
  x: {min: -5, max: 5, unit: "-"}
  v: {unit: "-"}
inputs:
  u: {min: -2, max: 2, unit: "-"}
outputs:
  y: x
parameters:
  k: {value: 1.5, unit: "-"}
  E: {value: 2.0, unit: "-"}
  I: {value: 0.3, unit: "-"}
definitions:
  lim: Max(Min(v, 3), -3)
  drag: log(1 + v**2) + atan2(v, 1 + x**2)
dynamics:
  x: lim + 0.1*v
  v: -k*drag + (E + I*cos(x))*u + 0.2*Abs(u) + tanh(x)
controller:
  poles: {y: [-3, -4]}
