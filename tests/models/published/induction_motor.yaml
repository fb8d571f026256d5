# Induction motor in the fixed stator frame (alpha, beta), current-fed by stator voltages.
# Source: R. Marino, S. Peresada, P. Valigi, "Adaptive input-output linearizing control of
# induction motors", IEEE Trans. Automatic Control 38(2):208-221, 1993, eq. (2.1), and
# R. Marino, P. Tomei, Nonlinear Control Design, Prentice Hall 1995, ch. 8, with the
# motor data used there: Rs = 0.18 Ohm, Rr = 0.15 Ohm, Ls = Lr = 0.0699 H, M = 0.068 H,
# J = 0.0586 kg m^2, np = 1 pole pair; the load torque TL is the disturbance.
# Published: outputs speed omega and squared flux modulus psia^2 + psib^2 have vector
# relative degree (2, 2); det A is proportional to the flux modulus (singular at zero
# flux); the load torque reaches the speed at order 1 (rho = 1); one-dimensional internal
# dynamics (the flux angle).
# published_relative_degree: [2, 2]
name: induction_motor
states:
  omega: {description: rotor speed, unit: rad/s, min: -150.0, max: 150.0}
  psia: {description: rotor flux alpha, unit: Wb, min: -1.2, max: 1.2}
  psib: {description: rotor flux beta, unit: Wb, min: -1.2, max: 1.2}
  ia: {description: stator current alpha, unit: A, min: -50.0, max: 50.0}
  ib: {description: stator current beta, unit: A, min: -50.0, max: 50.0}
inputs:
  ua: {description: stator voltage alpha, unit: V, min: -400.0, max: 400.0}
  ub: {description: stator voltage beta, unit: V, min: -400.0, max: 400.0}
disturbances:
  TL: {description: load torque, unit: N m}
outputs:
  y_speed: omega
  y_flux: psia**2 + psib**2
parameters:
  Rs: {value: 0.18, unit: ohm, description: stator resistance}
  Rr: {value: 0.15, unit: ohm, description: rotor resistance}
  Ls: {value: 0.0699, unit: H, description: stator inductance}
  Lr: {value: 0.0699, unit: H, description: rotor inductance}
  M: {value: 0.068, unit: H, description: mutual inductance}
  J: {value: 0.0586, unit: kg m^2, description: inertia}
  np: {value: 1.0, unit: "-", description: pole pairs}
definitions:
  sigma: Ls*(1 - M**2/(Ls*Lr))
  alpha: Rr/Lr
  beta: M/(sigma*Lr)
  mu: np*M/(J*Lr)
  gam: M**2*Rr/(sigma*Lr**2) + Rs/sigma
dynamics:
  omega: mu*(psia*ib - psib*ia) - TL/J
  psia: -alpha*psia - np*omega*psib + alpha*M*ia
  psib: -alpha*psib + np*omega*psia + alpha*M*ib
  ia: alpha*beta*psia + np*beta*omega*psib - gam*ia + ua/sigma
  ib: alpha*beta*psib - np*beta*omega*psia - gam*ib + ub/sigma
controller:
  poles: {y_speed: [-50, -60], y_flux: [-50, -60]}
  sample_time: 0.0005
scenarios:
  start:
    duration: 1.0
    sample_time: 0.0005
    reference: {y_speed: "100*(1 - exp(-5*t))", y_flux: "1.0"}
    disturbance: {TL: "10*(1 - exp(-2*t))"}
    initial_state: {omega: 0.0, psia: 1.0, psib: 0.0, ia: 14.7, ib: 0.0}
