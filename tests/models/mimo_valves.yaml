# A coupled 2x2 block whose two inputs both switch the model: 4 branches, solved as a
# linear system on each. No disturbance (an empty dist array), and names that
# collide with C and with synth's own locals (sum, a0, gamma, exp2, int).
name: mimo_valves
# a nondimensional test model: every quantity and its time are pure numbers
time_unit: "1"
states:
  p1: {description: pressure 1, min: 0.0, max: 10.0, unit: "-"}
  p2: {description: pressure 2, min: 0.0, max: 10.0, unit: "-"}
inputs:
  v1: {min: -1.0, max: 1.0, unit: "-"}
  v2: {min: -1.0, max: 1.0, unit: "-"}
outputs:
  y1: p1
  y2: p2
parameters:
  a0: {value: 1.5, unit: "-"}
  gamma: {value: 0.4, unit: "-"}
  sum: {value: 10.0, unit: "-"}
  int: {value: 1.0, unit: "-"}
  exp2: {value: 0.5, unit: "-"}
definitions:
  g1: Piecewise((sqrt(Abs(sum - p1)), v1 >= 0), (sqrt(Abs(p1)), True))
  g2: Piecewise((sqrt(Abs(sum - p2)), v2 >= 0), (sqrt(Abs(p2)), True))
dynamics:
  p1: a0*g1*v1 + gamma*g2*v2 - exp2*p1*int
  p2: gamma*g1*v1 + a0*g2*v2 - exp2*p2
controller:
  poles: {y1: [-5], y2: [-6]}
scenarios:
  steps:
    duration: 3.0
    sample_time: 0.002
    reference: {y1: "5 + 0.5*tanh(3*(t - 1))", y2: "4 - 0.5*sin(2*t)"}
    initial_state: {p1: 4.6, p2: 4.0}
