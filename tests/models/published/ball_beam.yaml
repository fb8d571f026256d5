# Ball and beam.
# Source: J. Hauser, S. Sastry, P. Kokotovic, "Nonlinear control via approximate
# input-output linearization: the ball and beam example", IEEE Trans. Automatic
# Control 37(3):392-398, 1992, eq. (2.2)-(2.4): x = (r, r', theta, theta'),
# u = theta'' (after the torque feedback of eq. 2.3), B = M/(J_b/R^2 + M) = 0.7143.
# Published: the relative degree is not well defined at the origin; generically
# y''' contains u with coefficient 2*B*r*theta' (r = 3), which vanishes wherever
# r*theta' = 0 -- in particular at rest.
# published_relative_degree: [3]
name: ball_beam
states:
  r: {description: ball position on the beam, unit: m, min: -1.0, max: 1.0}
  rd: {description: ball velocity, unit: m/s, min: -2.0, max: 2.0}
  theta: {description: beam angle, unit: rad, min: -0.8, max: 0.8}
  thetad: {description: beam angular velocity, unit: rad/s, min: -3.0, max: 3.0}
inputs:
  u: {description: beam angular acceleration, unit: rad/s^2, min: -20.0, max: 20.0}
outputs:
  y: r
parameters:
  B: {value: 0.7143, unit: "-", description: "M/(J_b/R^2 + M)"}
  g: {value: 9.81, unit: m/s^2}
dynamics:
  r: rd
  rd: B*(r*thetad**2 - g*sin(theta))
  theta: thetad
  thetad: u
controller:
  poles: {y: [-2, -2.5, -3]}
  sample_time: 0.01
scenarios:
  from_rest:
    duration: 2.0
    sample_time: 0.01
    reference: {y: "0.2"}
    initial_state: {r: 0.0, rd: 0.0, theta: 0.0, thetad: 0.0}
