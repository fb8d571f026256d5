# TORA: translational oscillator with a rotational actuator (the RTAC benchmark), as a Lagrangian.
# Source: R. T. Bupp, D. S. Bernstein, V. T. Coppola, "A benchmark problem for nonlinear
# control design", Int. J. Robust Nonlinear Control 8(4-5):307-310, 1998 (model); parameters of
# the experiment in M. Jankovic, D. Fontaine, P. V. Kokotovic, "TORA example: cascade- and
# passivity-based control designs", IEEE TCST 4(3):292-297, 1996: M_c = 1.3608 kg,
# m = 0.096 kg, e = 0.0592 m, I = 0.0002175 kg m^2, k = 186.3 N/m.
# T = (M_c + m) x'^2/2 + m e x' theta' cos(theta) + (I + m e^2) theta'^2/2, V = k x^2/2,
# the torque N acts on theta. Output: the position of the centre of mass of cart and rotor,
# z = x + m e sin(theta)/(M_c + m): its second derivative is -k x/(M_c + m) (no torque: the
# rotor's reaction moves cart and rotor together), so the torque first appears in z'''' with a
# coefficient proportional to cos(theta) over a positive mass term: relative degree 4 = n, no
# zero dynamics, singular where cos(theta) = 0 (the rotor's arm vertical).
# published_relative_degree: [4]
name: tora
inputs:
  N: {description: rotor torque, unit: N m, min: -0.1, max: 0.1}
outputs:
  z: x + m*e*sin(theta)/(M_c + m)
parameters:
  M_c: {value: 1.3608, unit: kg, description: cart mass}
  m: {value: 0.096, unit: kg, description: rotor (proof) mass}
  e: {value: 0.0592, unit: m, description: eccentricity of the proof mass}
  I: {value: 0.0002175, unit: kg m^2, description: rotor inertia}
  k: {value: 186.3, unit: N/m, description: spring stiffness}
mechanics:
  coordinates:
    x: {description: cart position, unit: m, min: -0.025, max: 0.025}
    theta: {description: rotor angle, unit: rad, min: -3.2, max: 3.2}
  velocities:
    x: {name: v, unit: m/s, min: -0.5, max: 0.5}
    theta: {name: w, unit: rad/s, min: -20.0, max: 20.0}
  kinetic: (M_c + m)*v**2/2 + m*e*v*w*cos(theta) + (I + m*e**2)*w**2/2
  potential: k*x**2/2
  forces: {theta: N}
controller:
  poles: {z: [-20, -25, -30, -35]}
