# Quadruple-tank process, operating point P-.
# Source: K. H. Johansson, "The quadruple-tank process: a multivariable laboratory process
# with an adjustable zero", IEEE Trans. Control Systems Technology 8(3):456-465, 2000,
# eq. (1) and Tables I-II: A1 = A3 = 28 cm^2, A2 = A4 = 32 cm^2, a1 = a3 = 0.071 cm^2,
# a2 = a4 = 0.057 cm^2, kc = 0.50 V/cm, g = 981 cm/s^2; at P-: h0 = (12.4, 12.7, 1.8, 1.4) cm,
# v0 = (3.00, 3.00) V, (k1, k2) = (3.33, 3.35) cm^3/(V s), (gamma1, gamma2) = (0.70, 0.60).
# Published: outputs y = kc*(h1, h2), vector relative degree (1, 1) with a diagonal
# decoupling matrix; gamma1 + gamma2 = 1.3 > 1: minimum phase (the zero dynamics h3, h4 are stable).
# published_relative_degree: [1, 1]
name: quadruple_tank_min_phase
states:
  h1: {description: level of tank 1, unit: cm, min: 1.0, max: 20.0}
  h2: {description: level of tank 2, unit: cm, min: 1.0, max: 20.0}
  h3: {description: level of tank 3, unit: cm, min: 0.5, max: 20.0}
  h4: {description: level of tank 4, unit: cm, min: 0.5, max: 20.0}
inputs:
  v1: {description: pump 1 voltage, unit: V, min: 0.0, max: 10.0}
  v2: {description: pump 2 voltage, unit: V, min: 0.0, max: 10.0}
outputs:
  y1: kc*h1
  y2: kc*h2
parameters:
  A1: {value: 28.0, unit: cm^2}
  A2: {value: 32.0, unit: cm^2}
  A3: {value: 28.0, unit: cm^2}
  A4: {value: 32.0, unit: cm^2}
  a1: {value: 0.071, unit: cm^2}
  a2: {value: 0.057, unit: cm^2}
  a3: {value: 0.071, unit: cm^2}
  a4: {value: 0.057, unit: cm^2}
  kc: {value: 0.5, unit: V/cm}
  g: {value: 981.0, unit: cm/s^2}
  k1: {value: 3.33, unit: cm^3/(V s), description: pump 1 gain}
  k2: {value: 3.35, unit: cm^3/(V s), description: pump 2 gain}
  gamma1: {value: 0.70, unit: "-", description: valve 1 split}
  gamma2: {value: 0.60, unit: "-", description: valve 2 split}
dynamics:
  h1: -a1/A1*sqrt(2*g*h1) + a3/A1*sqrt(2*g*h3) + gamma1*k1/A1*v1
  h2: -a2/A2*sqrt(2*g*h2) + a4/A2*sqrt(2*g*h4) + gamma2*k2/A2*v2
  h3: -a3/A3*sqrt(2*g*h3) + (1 - gamma2)*k2/A3*v2
  h4: -a4/A4*sqrt(2*g*h4) + (1 - gamma1)*k1/A4*v1
controller:
  poles: {y1: [-0.1], y2: [-0.1]}
  sample_time: 1.0
scenarios:
  hold:
    duration: 300.0
    sample_time: 1.0
    reference: {y1: "6.2 + 0.5*(1 - exp(-t/30))", y2: "6.35"}
    initial_state: {h1: 12.4, h2: 12.7, h3: 1.8, h4: 1.4}
