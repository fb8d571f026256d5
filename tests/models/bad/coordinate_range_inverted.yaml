# A coordinate whose min is above its max (the fuzzer, seed 28): the mechanics section sampled the
# range before the model's check saw it, and NumPy's "high - low < 0" was an internal error (exit 2).
name: bad
inputs:
  tau: {}
outputs:
  y: q2
mechanics:
  coordinates:
    q1: {min: 1.0, max: -1.0}
    q2: {min: -1.0, max: 1.0}
  mass_matrix: [[2 + cos(q2), 1 + cos(q2)], [1 + cos(q2), 1]]
  forces: {q1: 0, q2: tau}
controller:
  poles: {y: [-1, -2]}
