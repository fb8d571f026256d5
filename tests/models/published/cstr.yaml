# Continuous stirred-tank reactor, first-order exothermic reaction A -> B, cooling jacket.
# Source: D. E. Seborg, T. F. Edgar, D. A. Mellichamp, Process Dynamics and Control, Wiley,
# and M. A. Henson, D. E. Seborg (eds.), Nonlinear Process Control, Prentice Hall 1997,
# ch. 4: q = 100 L/min, V = 100 L, CAf = 1 mol/L, Tf = 350 K, k0 = 7.2e10 1/min,
# E/R = 8750 K, dH = -5e4 J/mol, rho = 1000 g/L, Cp = 0.239 J/(g K), UA = 5e4 J/(min K);
# nominal operating point CA = 0.5 mol/L, T = 350 K, Tc = 300 K.
# Published: with the coolant temperature as input and the concentration as output the
# relative degree is 2 (Tc acts on T, T on CA through the Arrhenius factor).
# published_relative_degree: [2]
name: cstr
time_unit: min     # the rates of the source are per minute
states:
  CA: {description: concentration of A, unit: mol/L, min: 0.01, max: 1.0}
  T: {description: reactor temperature, unit: K, min: 250.0, max: 500.0}
inputs:
  Tc: {description: coolant temperature, unit: K, min: 250.0, max: 400.0}
disturbances:
  Tf_d: {description: deviation of the feed temperature, unit: K}
outputs: {y: CA}
parameters:
  q: {value: 100.0, unit: L/min, description: feed flow}
  V: {value: 100.0, unit: L, description: reactor volume}
  CAf: {value: 1.0, unit: mol/L, description: feed concentration}
  Tf: {value: 350.0, unit: K, description: feed temperature}
  k0: {value: 7.2e10, unit: 1/min, description: pre-exponential factor}
  EoverR: {value: 8750.0, unit: K, description: activation temperature E/R}
  dH: {value: -5.0e4, unit: J/mol, description: heat of reaction}
  rho: {value: 1000.0, unit: g/L, description: density}
  Cp: {value: 0.239, unit: J/(g K), description: heat capacity}
  UA: {value: 5.0e4, unit: J/(min K), description: heat transfer coefficient times area}
definitions:
  rate: k0*exp(-EoverR/T)*CA
dynamics:
  CA: q/V*(CAf - CA) - rate
  T: q/V*(Tf + Tf_d - T) - dH/(rho*Cp)*rate + UA/(V*rho*Cp)*(Tc - T)
controller:
  poles: {y: [-0.5, -1.0]}
  sample_time: 0.05
scenarios:
  setpoint:
    duration: 10.0
    sample_time: 0.05
    reference: {y: "0.5 - 0.1*(1 - exp(-t))"}
    disturbance: {Tf_d: "5*sin(0.5*t)"}
    initial_state: {CA: 0.5, T: 350.0}
