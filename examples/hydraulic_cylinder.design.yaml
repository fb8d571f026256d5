# The design of hydraulic_cylinder.yaml: the poles `synth hydraulic_cylinder.yaml` ships, chosen by
# `synth design hydraulic_cylinder.yaml` (synth 0.1.0).  Commit this file beside the model.
# A build ships these poles while model_digest is the model's (comments and layout do not
# count); after a change to the model, run `synth design` again.  Every build verifies the
# poles on every declared plant itself; `plants` is what the design verified.
design_of: "hydraulic_cylinder.yaml"
model_digest: "sha256:6d6873f4a773365e5db4cdcf78c93916fafae5f61927815d7c455e453ba9eb77"
synth: "0.1.0"
given_poles:
  y: [-300, "-50+50j", "-50-50j"]
poles:
  y: [-75.8, "-95.5+95.5j", "-95.5-95.5j"]
changed: true
reason: "the sampled loop of the given poles was unstable on 5 of 25 declared plants, worst E_oil = max with rho 1.198 in scenario bell; with these, the worst is rho 0.960 (corner m_ta = max, E_oil = min, F_c = max, U.lag = max), and the simulated worst case over the declared plants (max|e| relative to the given design's nominal run, penalties added; the mean over the scenarios) went from 9.48 to 2"
sample_time: 0.004
scenarios: ["bell", "damped", "damped_physical", "bell_estimated", "bell_measured", "damped_measured", "bell_no_force_sensor"]
plants:
  - plant: "nominal"
    parameters: {}
    rho: {bell: 0.8874, damped: 0.8878, damped_physical: 0.8895, bell_estimated: 0.8876, bell_measured: 0.8885, damped_measured: 0.8878, bell_no_force_sensor: 0.8869}
    verdict: stable
  - plant: "m_ta = min"
    parameters: {m_ta: 80}
    rho: {bell: 0.8749, damped: 0.8746, damped_physical: 0.8773, bell_estimated: 0.8755, bell_measured: 0.907, damped_measured: 0.9062, bell_no_force_sensor: 0.8905}
    verdict: stable
  - plant: "m_ta = max"
    parameters: {m_ta: 120}
    rho: {bell: 0.8938, damped: 0.8943, damped_physical: 0.8972, bell_estimated: 0.8937, bell_measured: 0.8755, damped_measured: 0.8773, bell_no_force_sensor: 0.8849}
    verdict: stable
  - plant: "E_oil = min"
    parameters: {E_oil: 800000000}
    rho: {bell: 0.9055, damped: 0.9034, damped_physical: 0.9039, bell_estimated: 0.9038, bell_measured: 0.8957, damped_measured: 0.8902, bell_no_force_sensor: 0.8972}
    verdict: stable
  - plant: "E_oil = max"
    parameters: {E_oil: 1600000000}
    rho: {bell: 0.8872, damped: 0.8886, damped_physical: 0.8907, bell_estimated: 0.8856, bell_measured: 0.9082, damped_measured: 0.909, bell_no_force_sensor: 0.9109}
    verdict: stable
  - plant: "F_c = min"
    parameters: {F_c: 200}
    rho: {bell: 0.8879, damped: 0.888, damped_physical: 0.8901, bell_estimated: 0.8881, bell_measured: 0.8897, damped_measured: 0.891, bell_no_force_sensor: 0.8877}
    verdict: stable
  - plant: "F_c = max"
    parameters: {F_c: 450}
    rho: {bell: 0.8868, damped: 0.8874, damped_physical: 0.8895, bell_estimated: 0.8871, bell_measured: 0.8859, damped_measured: 0.8879, bell_no_force_sensor: 0.8863}
    verdict: stable
  - plant: "U.lag = min"
    parameters: {U.lag: 0}
    rho: {bell: 0.8874, damped: 0.8878, damped_physical: 0.8895, bell_estimated: 0.8876, bell_measured: 0.8885, damped_measured: 0.8878, bell_no_force_sensor: 0.8869}
    verdict: stable
  - plant: "U.lag = max"
    parameters: {U.lag: 0.005}
    rho: {bell: 0.9542, damped: 0.9557, damped_physical: 0.955, bell_estimated: 0.9545, bell_measured: 0.9342, damped_measured: 0.9344, bell_no_force_sensor: 0.9194}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = min, F_c = min, U.lag = min"
    parameters: {m_ta: 80, E_oil: 800000000, F_c: 200, U.lag: 0}
    rho: {bell: 0.9017, damped: 0.8988, damped_physical: 0.901, bell_estimated: 0.9018, bell_measured: 0.9018, damped_measured: 0.898, bell_no_force_sensor: 0.8974}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = min, F_c = min, U.lag = max"
    parameters: {m_ta: 80, E_oil: 800000000, F_c: 200, U.lag: 0.005}
    rho: {bell: 0.9561, damped: 0.9557, damped_physical: 0.9558, bell_estimated: 0.9571, bell_measured: 0.9252, damped_measured: 0.9219, bell_no_force_sensor: 0.9023}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = min, F_c = max, U.lag = min"
    parameters: {m_ta: 80, E_oil: 800000000, F_c: 450, U.lag: 0}
    rho: {bell: 0.9015, damped: 0.8983, damped_physical: 0.9006, bell_estimated: 0.9015, bell_measured: 0.8923, damped_measured: 0.8893, bell_no_force_sensor: 0.897}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = min, F_c = max, U.lag = max"
    parameters: {m_ta: 80, E_oil: 800000000, F_c: 450, U.lag: 0.005}
    rho: {bell: 0.9599, damped: 0.9566, damped_physical: 0.9573, bell_estimated: 0.9586, bell_measured: 0.9265, damped_measured: 0.9224, bell_no_force_sensor: 0.8987}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = max, F_c = min, U.lag = min"
    parameters: {m_ta: 80, E_oil: 1600000000, F_c: 200, U.lag: 0}
    rho: {bell: 0.9353, damped: 0.9246, damped_physical: 0.926, bell_estimated: 0.9349, bell_measured: 0.9195, damped_measured: 0.9203, bell_no_force_sensor: 0.9261}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = max, F_c = min, U.lag = max"
    parameters: {m_ta: 80, E_oil: 1600000000, F_c: 200, U.lag: 0.005}
    rho: {bell: 0.9576, damped: 0.9557, damped_physical: 0.9566, bell_estimated: 0.9571, bell_measured: 0.9486, damped_measured: 0.9488, bell_no_force_sensor: 0.9589}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = max, F_c = max, U.lag = min"
    parameters: {m_ta: 80, E_oil: 1600000000, F_c: 450, U.lag: 0}
    rho: {bell: 0.9329, damped: 0.922, damped_physical: 0.9242, bell_estimated: 0.9325, bell_measured: 0.9118, damped_measured: 0.9149, bell_no_force_sensor: 0.9228}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = max, F_c = max, U.lag = max"
    parameters: {m_ta: 80, E_oil: 1600000000, F_c: 450, U.lag: 0.005}
    rho: {bell: 0.9551, damped: 0.9561, damped_physical: 0.9559, bell_estimated: 0.9551, bell_measured: 0.9455, damped_measured: 0.9474, bell_no_force_sensor: 0.9602}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = min, F_c = min, U.lag = min"
    parameters: {m_ta: 120, E_oil: 800000000, F_c: 200, U.lag: 0}
    rho: {bell: 0.9093, damped: 0.9081, damped_physical: 0.9105, bell_estimated: 0.9093, bell_measured: 0.8994, damped_measured: 0.8943, bell_no_force_sensor: 0.8973}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = min, F_c = min, U.lag = max"
    parameters: {m_ta: 120, E_oil: 800000000, F_c: 200, U.lag: 0.005}
    rho: {bell: 0.96, damped: 0.9587, damped_physical: 0.9575, bell_estimated: 0.9599, bell_measured: 0.915, damped_measured: 0.9104, bell_no_force_sensor: 0.9083}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = min, F_c = max, U.lag = min"
    parameters: {m_ta: 120, E_oil: 800000000, F_c: 450, U.lag: 0}
    rho: {bell: 0.9096, damped: 0.908, damped_physical: 0.91, bell_estimated: 0.9094, bell_measured: 0.889, damped_measured: 0.8839, bell_no_force_sensor: 0.897}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = min, F_c = max, U.lag = max"
    parameters: {m_ta: 120, E_oil: 800000000, F_c: 450, U.lag: 0.005}
    rho: {bell: 0.9596, damped: 0.9578, damped_physical: 0.9587, bell_estimated: 0.9602, bell_measured: 0.9149, damped_measured: 0.9104, bell_no_force_sensor: 0.9052}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = max, F_c = min, U.lag = min"
    parameters: {m_ta: 120, E_oil: 1600000000, F_c: 200, U.lag: 0}
    rho: {bell: 0.8922, damped: 0.8943, damped_physical: 0.8963, bell_estimated: 0.8925, bell_measured: 0.8984, damped_measured: 0.8983, bell_no_force_sensor: 0.9074}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = max, F_c = min, U.lag = max"
    parameters: {m_ta: 120, E_oil: 1600000000, F_c: 200, U.lag: 0.005}
    rho: {bell: 0.959, damped: 0.9591, damped_physical: 0.9587, bell_estimated: 0.9588, bell_measured: 0.9339, damped_measured: 0.9352, bell_no_force_sensor: 0.9491}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = max, F_c = max, U.lag = min"
    parameters: {m_ta: 120, E_oil: 1600000000, F_c: 450, U.lag: 0}
    rho: {bell: 0.8916, damped: 0.894, damped_physical: 0.8955, bell_estimated: 0.8925, bell_measured: 0.8913, damped_measured: 0.8929, bell_no_force_sensor: 0.9076}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = max, F_c = max, U.lag = max"
    parameters: {m_ta: 120, E_oil: 1600000000, F_c: 450, U.lag: 0.005}
    rho: {bell: 0.9579, damped: 0.9585, damped_physical: 0.9579, bell_estimated: 0.9583, bell_measured: 0.9307, damped_measured: 0.9324, bell_no_force_sensor: 0.9509}
    verdict: stable
search: {evaluations: 37, simulated_cost_before: 9.482, simulated_cost_after: 2.002}
