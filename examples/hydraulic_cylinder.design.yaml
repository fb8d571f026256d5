# The design of hydraulic_cylinder.yaml: the poles `synth hydraulic_cylinder.yaml` ships, chosen by
# `synth design hydraulic_cylinder.yaml` (synth 0.1.0).  Commit this file beside the model.
# A build ships these poles while model_digest is the model's (comments and layout do not
# count); after a change to the model, run `synth design` again.  Every build verifies the
# poles on every declared plant itself; `plants` is what the design verified.
design_of: "hydraulic_cylinder.yaml"
model_digest: "sha256:4dd71f292e6f7ba91efabc0cf0790dd90a0a77d493a8e06a244b3f75ed2e81b6"
synth: "0.1.0"
given_poles:
  y: [-300, "-50+50j", "-50-50j"]
poles:
  y: [-69, "-96.3+96.3j", "-96.3-96.3j"]
changed: true
reason: "the sampled loop of the given poles was unstable on 5 of 25 declared plants, worst E_oil = max with rho 1.182 in scenario bell; with these, the worst is rho 0.963 (corner m_ta = max, E_oil = min, F_c = max, U.lag = max), and the simulated worst case over the declared plants (max|e| relative to the span of each scenario's reference, penalties added; the mean over the scenarios) went from 2.39 to 0.0512"
sample_time: 0.004
scenarios: ["bell", "damped", "damped_physical", "bell_estimated", "bell_measured", "damped_measured", "bell_no_force_sensor"]
plants:
  - plant: "nominal"
    parameters: {}
    rho: {bell: 0.8895, damped: 0.8909, damped_physical: 0.8916, bell_estimated: 0.8897, bell_measured: 0.891, damped_measured: 0.8928, bell_no_force_sensor: 0.8911}
    verdict: stable
  - plant: "m_ta = min"
    parameters: {m_ta: 80}
    rho: {bell: 0.8797, damped: 0.8793, damped_physical: 0.882, bell_estimated: 0.8798, bell_measured: 0.9085, damped_measured: 0.9068, bell_no_force_sensor: 0.8933}
    verdict: stable
  - plant: "m_ta = max"
    parameters: {m_ta: 120}
    rho: {bell: 0.9002, damped: 0.9014, damped_physical: 0.9015, bell_estimated: 0.9002, bell_measured: 0.8793, damped_measured: 0.879, bell_no_force_sensor: 0.8899}
    verdict: stable
  - plant: "E_oil = min"
    parameters: {E_oil: 800000000}
    rho: {bell: 0.9058, damped: 0.9039, damped_physical: 0.9055, bell_estimated: 0.9058, bell_measured: 0.8957, damped_measured: 0.8905, bell_no_force_sensor: 0.8972}
    verdict: stable
  - plant: "E_oil = max"
    parameters: {E_oil: 1600000000}
    rho: {bell: 0.8833, damped: 0.8844, damped_physical: 0.8853, bell_estimated: 0.8833, bell_measured: 0.9106, damped_measured: 0.9083, bell_no_force_sensor: 0.9111}
    verdict: stable
  - plant: "F_c = min"
    parameters: {F_c: 200}
    rho: {bell: 0.8893, damped: 0.8919, damped_physical: 0.8925, bell_estimated: 0.8895, bell_measured: 0.8915, damped_measured: 0.8925, bell_no_force_sensor: 0.8922}
    verdict: stable
  - plant: "F_c = max"
    parameters: {F_c: 450}
    rho: {bell: 0.8896, damped: 0.8909, damped_physical: 0.891, bell_estimated: 0.8898, bell_measured: 0.8879, damped_measured: 0.8881, bell_no_force_sensor: 0.8912}
    verdict: stable
  - plant: "U.lag = min"
    parameters: {U.lag: 0}
    rho: {bell: 0.8895, damped: 0.8909, damped_physical: 0.8916, bell_estimated: 0.8897, bell_measured: 0.891, damped_measured: 0.8928, bell_no_force_sensor: 0.8911}
    verdict: stable
  - plant: "U.lag = max"
    parameters: {U.lag: 0.005}
    rho: {bell: 0.9563, damped: 0.9571, damped_physical: 0.9573, bell_estimated: 0.9562, bell_measured: 0.9343, damped_measured: 0.9324, bell_no_force_sensor: 0.9191}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = min, F_c = min, U.lag = min"
    parameters: {m_ta: 80, E_oil: 800000000, F_c: 200, U.lag: 0}
    rho: {bell: 0.9004, damped: 0.8997, damped_physical: 0.9015, bell_estimated: 0.9003, bell_measured: 0.9014, damped_measured: 0.8974, bell_no_force_sensor: 0.8974}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = min, F_c = min, U.lag = max"
    parameters: {m_ta: 80, E_oil: 800000000, F_c: 200, U.lag: 0.005}
    rho: {bell: 0.9542, damped: 0.9572, damped_physical: 0.9591, bell_estimated: 0.9542, bell_measured: 0.9255, damped_measured: 0.9239, bell_no_force_sensor: 0.9005}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = min, F_c = max, U.lag = min"
    parameters: {m_ta: 80, E_oil: 800000000, F_c: 450, U.lag: 0}
    rho: {bell: 0.9009, damped: 0.8966, damped_physical: 0.8986, bell_estimated: 0.9007, bell_measured: 0.892, damped_measured: 0.8911, bell_no_force_sensor: 0.8969}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = min, F_c = max, U.lag = max"
    parameters: {m_ta: 80, E_oil: 800000000, F_c: 450, U.lag: 0.005}
    rho: {bell: 0.9532, damped: 0.9579, damped_physical: 0.9574, bell_estimated: 0.9535, bell_measured: 0.9265, damped_measured: 0.9198, bell_no_force_sensor: 0.8977}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = max, F_c = min, U.lag = min"
    parameters: {m_ta: 80, E_oil: 1600000000, F_c: 200, U.lag: 0}
    rho: {bell: 0.9285, damped: 0.9183, damped_physical: 0.9175, bell_estimated: 0.9284, bell_measured: 0.9232, damped_measured: 0.9236, bell_no_force_sensor: 0.9219}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = max, F_c = min, U.lag = max"
    parameters: {m_ta: 80, E_oil: 1600000000, F_c: 200, U.lag: 0.005}
    rho: {bell: 0.9497, damped: 0.9532, damped_physical: 0.9539, bell_estimated: 0.9487, bell_measured: 0.9478, damped_measured: 0.9488, bell_no_force_sensor: 0.9584}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = max, F_c = max, U.lag = min"
    parameters: {m_ta: 80, E_oil: 1600000000, F_c: 450, U.lag: 0}
    rho: {bell: 0.9263, damped: 0.9167, damped_physical: 0.9171, bell_estimated: 0.9263, bell_measured: 0.9146, damped_measured: 0.9148, bell_no_force_sensor: 0.9199}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = max, F_c = max, U.lag = max"
    parameters: {m_ta: 80, E_oil: 1600000000, F_c: 450, U.lag: 0.005}
    rho: {bell: 0.9494, damped: 0.9524, damped_physical: 0.953, bell_estimated: 0.9502, bell_measured: 0.9453, damped_measured: 0.9448, bell_no_force_sensor: 0.9602}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = min, F_c = min, U.lag = min"
    parameters: {m_ta: 120, E_oil: 800000000, F_c: 200, U.lag: 0}
    rho: {bell: 0.9103, damped: 0.9088, damped_physical: 0.9101, bell_estimated: 0.9102, bell_measured: 0.8993, damped_measured: 0.8944, bell_no_force_sensor: 0.8973}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = min, F_c = min, U.lag = max"
    parameters: {m_ta: 120, E_oil: 800000000, F_c: 200, U.lag: 0.005}
    rho: {bell: 0.9603, damped: 0.9624, damped_physical: 0.9599, bell_estimated: 0.9604, bell_measured: 0.9133, damped_measured: 0.9101, bell_no_force_sensor: 0.9081}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = min, F_c = max, U.lag = min"
    parameters: {m_ta: 120, E_oil: 800000000, F_c: 450, U.lag: 0}
    rho: {bell: 0.9097, damped: 0.9088, damped_physical: 0.9083, bell_estimated: 0.9098, bell_measured: 0.8891, damped_measured: 0.8835, bell_no_force_sensor: 0.897}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = min, F_c = max, U.lag = max"
    parameters: {m_ta: 120, E_oil: 800000000, F_c: 450, U.lag: 0.005}
    rho: {bell: 0.9596, damped: 0.9588, damped_physical: 0.963, bell_estimated: 0.9597, bell_measured: 0.9116, damped_measured: 0.9098, bell_no_force_sensor: 0.9055}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = max, F_c = min, U.lag = min"
    parameters: {m_ta: 120, E_oil: 1600000000, F_c: 200, U.lag: 0}
    rho: {bell: 0.893, damped: 0.8943, damped_physical: 0.8963, bell_estimated: 0.893, bell_measured: 0.8995, damped_measured: 0.9008, bell_no_force_sensor: 0.9116}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = max, F_c = min, U.lag = max"
    parameters: {m_ta: 120, E_oil: 1600000000, F_c: 200, U.lag: 0.005}
    rho: {bell: 0.9573, damped: 0.9595, damped_physical: 0.9617, bell_estimated: 0.9574, bell_measured: 0.9339, damped_measured: 0.9359, bell_no_force_sensor: 0.9493}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = max, F_c = max, U.lag = min"
    parameters: {m_ta: 120, E_oil: 1600000000, F_c: 450, U.lag: 0}
    rho: {bell: 0.893, damped: 0.8931, damped_physical: 0.8928, bell_estimated: 0.893, bell_measured: 0.895, damped_measured: 0.8942, bell_no_force_sensor: 0.9117}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = max, F_c = max, U.lag = max"
    parameters: {m_ta: 120, E_oil: 1600000000, F_c: 450, U.lag: 0.005}
    rho: {bell: 0.9572, damped: 0.9583, damped_physical: 0.9581, bell_estimated: 0.9575, bell_measured: 0.9324, damped_measured: 0.9324, bell_no_force_sensor: 0.9504}
    verdict: stable
search: {evaluations: 37, simulated_cost_before: 2.387, simulated_cost_after: 0.0512}
