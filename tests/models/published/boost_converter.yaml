# DC-DC boost converter (average model, continuous conduction), regulating its output voltage.
# Source: H. Sira-Ramirez, R. Silva-Ortigoza, "Control Design Techniques in Power Electronics
# Devices", Springer 2006, ch. 2 (the boost's average model L di/dt = -(1 - u) v + E,
# C dv/dt = (1 - u) i - v/R, u the duty ratio); values of a laboratory converter: E = 15 V,
# L = 20 mH, C = 20 uF, R = 30 Ohm.
# Published: with the output voltage as the output the relative degree is 1 and the zero dynamics
# (the inductor current) are unstable: the boost is non-minimum phase in its voltage; the current
# as the output is minimum phase (the indirect control of the book).
# published_relative_degree: [1]
name: boost_converter
states:
  i: {description: inductor current, unit: A, min: 0.0, max: 10.0}
  v: {description: output voltage, unit: V, min: 0.0, max: 60.0}
inputs:
  u: {description: duty ratio, min: 0.0, max: 0.9}
outputs:
  y: v
parameters:
  E: {value: 15.0, unit: V, description: input voltage}
  L: {value: "20 mH", unit: H, description: inductance}
  C: {value: "20 uF", unit: F, description: output capacitance}
  R: {value: 30.0, unit: Ohm, description: load resistance}
dynamics:
  i: (E - (1 - u)*v)/L
  v: ((1 - u)*i - v/R)/C
controller:
  poles: {y: [-500]}
  sample_time: 0.0001
scenarios:
  regulate:
    duration: 0.05
    sample_time: 0.0001
    reference: {y: "30"}
    initial_state: {i: 2.0, v: 30.0}
