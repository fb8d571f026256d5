# Issue 7, defect 4: an Arrhenius CSTR without bounds on the temperature (Seborg et al.,
# Process Dynamics and Control; Henson & Seborg, Nonlinear Process Control, ch. 1):
# sampled in [-1, 1] K, exp(-8750/T) over- or underflows and the model looked singular.
name: cstr_unbounded
states:
  CA: {description: concentration of A, unit: mol/L}
  T: {description: reactor temperature, unit: K}
inputs:
  Tc: {description: coolant temperature, unit: K}
outputs: {y: CA}
parameters:
  q: 100.0
  V: 100.0
  CAf: 1.0
  Tf: 350.0
  k0: 7.2e10
  EoverR: 8750.0
  dH: -5.0e4
  rho: 1000.0
  Cp: 0.239
  UA: 5.0e4
definitions:
  rate: k0*exp(-EoverR/T)*CA
dynamics:
  CA: q/V*(CAf - CA) - rate
  T: q/V*(Tf - T) - dH/(rho*Cp)*rate + UA/(V*rho*Cp)*(Tc - T)
controller: {poles: {y: [-2, -3]}}
