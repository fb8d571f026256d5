# Issue 7, defect 4: an Arrhenius CSTR without bounds on the temperature (Seborg et al.,
# Process Dynamics and Control; Henson & Seborg, Nonlinear Process Control, ch. 1):
# sampled in [-1, 1] K, exp(-8750/T) over- or underflows and the model looked singular.
name: cstr_unbounded
time_unit: min     # the rates of the source are per minute
states:
  CA: {description: concentration of A, unit: mol/L}
  T: {description: reactor temperature, unit: K}
inputs:
  Tc: {description: coolant temperature, unit: K}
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
  T: q/V*(Tf - T) - dH/(rho*Cp)*rate + UA/(V*rho*Cp)*(Tc - T)
controller: {poles: {y: [-2, -3]}}
