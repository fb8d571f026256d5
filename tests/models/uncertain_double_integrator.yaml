# A double integrator whose input gain k is uncertain, under a zero-order hold: the sampled loop's
# margin is known in closed form.  With T = 0.1 s and poles -2, -3 (c0 = 6, c1 = 5) the loop is
# z^2 + (g (c0 T^2/2 + c1 T) - 2) z + 1 - g (c1 T - c0 T^2/2) with g = k / k_model, stable (Jury)
# for 0 < g < 2 / (c1 T) = 4: the plant may have k in (0, 4) for the controller's k = 1.
name: uncertain_double_integrator
states:
  x: {description: position, unit: m}
  v: {description: velocity, unit: m/s}
inputs:
  u: {description: force per unit mass, unit: m/s^2}
outputs:
  y: x
parameters:
  k: {value: 1.0, min: 0.5, max: 1.5, unit: "-", description: input gain}
dynamics:
  x: v
  v: k*u
controller:
  poles: {y: [-2, -3]}
  sample_time: 0.1
scenarios:
  rest:
    duration: 10.0
    sample_time: 0.1
    reference: {y: "0"}
    initial_state: {x: 0.0, v: 0.0}
