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
  y: [-42.7, "-81+255j", "-81-255j"]
changed: true
reason: "for every scenario: the sampled loop of the given poles was unstable on 5 of 25 declared plants, worst E_oil = max with rho 1.182 in scenario bell; with these, the worst is rho 0.939 (corner m_ta = min, E_oil = max, F_c = max, U.lag = max), and the simulated worst case over the declared plants (max|e| relative to the given design's nominal run, penalties added; the mean over the scenarios) went from 8.84 to 0.863; full state (_control): refined from the poles for every scenario, no scenario's worst case larger; with these, the worst is rho 0.906 (corner m_ta = max, E_oil = min, F_c = min, U.lag = max), and the simulated worst case over the declared plants (max|e| relative to the given design's nominal run, penalties added; the mean over the scenarios) went from 0.782 to 0.699; on the measurements (_step): the poles for every scenario, kept: the search found none with a smaller simulated worst case (0.971) that is no worse in any scenario"
sample_time: 0.004
scenarios: ["bell", "damped", "damped_physical", "bell_estimated", "bell_measured", "damped_measured", "bell_no_force_sensor"]
plants:
  - plant: "nominal"
    parameters: {}
    rho: {bell: 0.8524, damped: 0.8482, damped_physical: 0.8488, bell_estimated: 0.8524, bell_measured: 0.8479, damped_measured: 0.8401, bell_no_force_sensor: 0.8452}
    verdict: stable
  - plant: "m_ta = min"
    parameters: {m_ta: 80}
    rho: {bell: 0.8543, damped: 0.8504, damped_physical: 0.8508, bell_estimated: 0.8543, bell_measured: 0.848, damped_measured: 0.8419, bell_no_force_sensor: 0.8451}
    verdict: stable
  - plant: "m_ta = max"
    parameters: {m_ta: 120}
    rho: {bell: 0.8518, damped: 0.8454, damped_physical: 0.8462, bell_estimated: 0.8518, bell_measured: 0.8471, damped_measured: 0.8385, bell_no_force_sensor: 0.8452}
    verdict: stable
  - plant: "E_oil = min"
    parameters: {E_oil: 800000000}
    rho: {bell: 0.8975, damped: 0.8906, damped_physical: 0.8905, bell_estimated: 0.8975, bell_measured: 0.8959, damped_measured: 0.8892, bell_no_force_sensor: 0.8959}
    verdict: stable
  - plant: "E_oil = max"
    parameters: {E_oil: 1600000000}
    rho: {bell: 0.8231, damped: 0.8215, damped_physical: 0.8215, bell_estimated: 0.8231, bell_measured: 0.8164, damped_measured: 0.8159, bell_no_force_sensor: 0.8131}
    verdict: stable
  - plant: "F_c = min"
    parameters: {F_c: 200}
    rho: {bell: 0.8523, damped: 0.848, damped_physical: 0.8486, bell_estimated: 0.8523, bell_measured: 0.851, damped_measured: 0.8433, bell_no_force_sensor: 0.8455}
    verdict: stable
  - plant: "F_c = max"
    parameters: {F_c: 450}
    rho: {bell: 0.8524, damped: 0.8488, damped_physical: 0.849, bell_estimated: 0.8524, bell_measured: 0.8432, damped_measured: 0.8346, bell_no_force_sensor: 0.8446}
    verdict: stable
  - plant: "U.lag = min"
    parameters: {U.lag: 0}
    rho: {bell: 0.8524, damped: 0.8482, damped_physical: 0.8488, bell_estimated: 0.8524, bell_measured: 0.8479, damped_measured: 0.8401, bell_no_force_sensor: 0.8452}
    verdict: stable
  - plant: "U.lag = max"
    parameters: {U.lag: 0.005}
    rho: {bell: 0.8849, damped: 0.8872, damped_physical: 0.887, bell_estimated: 0.8849, bell_measured: 0.9126, damped_measured: 0.9043, bell_no_force_sensor: 0.8936}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = min, F_c = min, U.lag = min"
    parameters: {m_ta: 80, E_oil: 800000000, F_c: 200, U.lag: 0}
    rho: {bell: 0.8977, damped: 0.8908, damped_physical: 0.8908, bell_estimated: 0.8977, bell_measured: 0.8989, damped_measured: 0.8907, bell_no_force_sensor: 0.8961}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = min, F_c = min, U.lag = max"
    parameters: {m_ta: 80, E_oil: 800000000, F_c: 200, U.lag: 0.005}
    rho: {bell: 0.9028, damped: 0.8993, damped_physical: 0.9017, bell_estimated: 0.9028, bell_measured: 0.9089, damped_measured: 0.9031, bell_no_force_sensor: 0.8881}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = min, F_c = max, U.lag = min"
    parameters: {m_ta: 80, E_oil: 800000000, F_c: 450, U.lag: 0}
    rho: {bell: 0.8972, damped: 0.8906, damped_physical: 0.8905, bell_estimated: 0.8972, bell_measured: 0.8914, damped_measured: 0.8829, bell_no_force_sensor: 0.8957}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = min, F_c = max, U.lag = max"
    parameters: {m_ta: 80, E_oil: 800000000, F_c: 450, U.lag: 0.005}
    rho: {bell: 0.8954, damped: 0.8947, damped_physical: 0.8943, bell_estimated: 0.8954, bell_measured: 0.9104, damped_measured: 0.904, bell_no_force_sensor: 0.8872}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = max, F_c = min, U.lag = min"
    parameters: {m_ta: 80, E_oil: 1600000000, F_c: 200, U.lag: 0}
    rho: {bell: 0.8198, damped: 0.8181, damped_physical: 0.8175, bell_estimated: 0.8198, bell_measured: 0.8313, damped_measured: 0.8323, bell_no_force_sensor: 0.8066}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = max, F_c = min, U.lag = max"
    parameters: {m_ta: 80, E_oil: 1600000000, F_c: 200, U.lag: 0.005}
    rho: {bell: 0.8828, damped: 0.8847, damped_physical: 0.8856, bell_estimated: 0.8828, bell_measured: 0.928, damped_measured: 0.9209, bell_no_force_sensor: 0.9387}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = max, F_c = max, U.lag = min"
    parameters: {m_ta: 80, E_oil: 1600000000, F_c: 450, U.lag: 0}
    rho: {bell: 0.8164, damped: 0.8151, damped_physical: 0.8153, bell_estimated: 0.8164, bell_measured: 0.8227, damped_measured: 0.8235, bell_no_force_sensor: 0.8092}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = max, F_c = max, U.lag = max"
    parameters: {m_ta: 80, E_oil: 1600000000, F_c: 450, U.lag: 0.005}
    rho: {bell: 0.8826, damped: 0.8835, damped_physical: 0.8846, bell_estimated: 0.8826, bell_measured: 0.9276, damped_measured: 0.9211, bell_no_force_sensor: 0.9392}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = min, F_c = min, U.lag = min"
    parameters: {m_ta: 120, E_oil: 800000000, F_c: 200, U.lag: 0}
    rho: {bell: 0.8976, damped: 0.8904, damped_physical: 0.8904, bell_estimated: 0.8976, bell_measured: 0.899, damped_measured: 0.8905, bell_no_force_sensor: 0.896}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = min, F_c = min, U.lag = max"
    parameters: {m_ta: 120, E_oil: 800000000, F_c: 200, U.lag: 0.005}
    rho: {bell: 0.9046, damped: 0.9053, damped_physical: 0.9064, bell_estimated: 0.9045, bell_measured: 0.9106, damped_measured: 0.905, bell_no_force_sensor: 0.8947}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = min, F_c = max, U.lag = min"
    parameters: {m_ta: 120, E_oil: 800000000, F_c: 450, U.lag: 0}
    rho: {bell: 0.8973, damped: 0.8903, damped_physical: 0.8903, bell_estimated: 0.8973, bell_measured: 0.8913, damped_measured: 0.8833, bell_no_force_sensor: 0.8951}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = min, F_c = max, U.lag = max"
    parameters: {m_ta: 120, E_oil: 800000000, F_c: 450, U.lag: 0.005}
    rho: {bell: 0.9047, damped: 0.9046, damped_physical: 0.9047, bell_estimated: 0.9047, bell_measured: 0.9107, damped_measured: 0.9049, bell_no_force_sensor: 0.8934}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = max, F_c = min, U.lag = min"
    parameters: {m_ta: 120, E_oil: 1600000000, F_c: 200, U.lag: 0}
    rho: {bell: 0.8196, damped: 0.8159, damped_physical: 0.8162, bell_estimated: 0.8196, bell_measured: 0.808, damped_measured: 0.8044, bell_no_force_sensor: 0.8139}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = max, F_c = min, U.lag = max"
    parameters: {m_ta: 120, E_oil: 1600000000, F_c: 200, U.lag: 0.005}
    rho: {bell: 0.8872, damped: 0.8887, damped_physical: 0.8884, bell_estimated: 0.8872, bell_measured: 0.9078, damped_measured: 0.9034, bell_no_force_sensor: 0.9193}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = max, F_c = max, U.lag = min"
    parameters: {m_ta: 120, E_oil: 1600000000, F_c: 450, U.lag: 0}
    rho: {bell: 0.8207, damped: 0.818, damped_physical: 0.818, bell_estimated: 0.8207, bell_measured: 0.8009, damped_measured: 0.7981, bell_no_force_sensor: 0.8134}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = max, F_c = max, U.lag = max"
    parameters: {m_ta: 120, E_oil: 1600000000, F_c: 450, U.lag: 0.005}
    rho: {bell: 0.8836, damped: 0.8867, damped_physical: 0.8858, bell_estimated: 0.8836, bell_measured: 0.9065, damped_measured: 0.901, bell_no_force_sensor: 0.9225}
    verdict: stable
step_poles:
  y: [-49.3, "-75.6+228j", "-75.6-228j"]
search: {evaluations: 146, simulated_cost_before: 8.8365, simulated_cost_after: 0.8629, full_state_simulated_cost_before: 0.7821, full_state_simulated_cost_after: 0.6986, step_simulated_cost_before: 0.9707, step_simulated_cost_after: 0.9707}
