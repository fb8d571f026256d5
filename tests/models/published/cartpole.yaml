# Cart-pole (inverted pendulum on a cart), written as a Lagrangian.
# Source: ackrep model collection, "cartpole system" (key BID9I,
# github.com/ackrep-org/ackrep_data, system_models/cartpole_system), parameters
# m = 0.25 kg (pole), M = 1 kg (cart), l = 1 m, g = 9.81 m/s^2; the same model is
# R. Tedrake, Underactuated Robotics, ch. 3 (angle from the hanging position).
# Published: with the cart position as output the relative degree is 2 and the
# pendulum is the two-dimensional zero dynamics.
# published_relative_degree: [2]
name: cartpole
inputs:
  F: {description: force on the cart, unit: N, min: -20.0, max: 20.0}
outputs:
  y: s
parameters:
  m: {value: 0.25, unit: kg, description: pole mass}
  M: {value: 1.0, unit: kg, description: cart mass}
  l: {value: 1.0, unit: m, description: pole length}
  g: {value: 9.81, unit: m/s^2}
mechanics:
  coordinates:
    s: {description: cart position, unit: m, min: -2.0, max: 2.0}
    theta: {description: pole angle from hanging down, unit: rad, min: -3.0, max: 3.0}
  velocities:
    s: {name: v, unit: m/s, min: -2.0, max: 2.0}
    theta: {name: omega, unit: rad/s, min: -5.0, max: 5.0}
  kinetic: (M + m)*v**2/2 + m*l*v*omega*cos(theta) + m*l**2*omega**2/2
  potential: -m*g*l*cos(theta)
  forces: {s: F}
controller:
  poles: {y: [-2, -3]}
  sample_time: 0.01
scenarios:
  hanging:
    duration: 5.0
    sample_time: 0.01
    reference: {y: "0.5*sin(t)"}
    initial_state: {s: 0.0, theta: 0.0, v: 0.0, omega: 0.0}
