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
reason: "for every scenario: the sampled loop of the given poles was unstable on 5 of 25 declared plants, worst E_oil = max with rho 1.184 in scenario bell; with these, the worst is rho 0.940 (corner m_ta = min, E_oil = max, F_c = max, U.lag = max), and the simulated worst case over the declared plants (max|e| relative to the given design's nominal run, penalties added; the mean over the scenarios) went from 8.84 to 0.863; full state (_control): refined from the poles for every scenario, no scenario's worst case larger; with these, the worst is rho 0.897 (corner m_ta = max, E_oil = min, F_c = min, U.lag = max), and the simulated worst case over the declared plants (max|e| relative to the given design's nominal run, penalties added; the mean over the scenarios) went from 0.782 to 0.699; on the measurements (_step): the poles for every scenario, kept: the search found none with a smaller simulated worst case (0.971) that is no worse in any scenario"
sample_time: 0.004
scenarios: ["bell", "damped", "damped_physical", "bell_estimated", "bell_measured", "damped_measured", "bell_no_force_sensor"]
plants:
  - plant: "nominal"
    parameters: {}
    rho: {bell: 0.7891, damped: 0.789, damped_physical: 0.7888, bell_estimated: 0.7891, bell_measured: 0.7188, damped_measured: 0.7189, bell_no_force_sensor: 0.7189}
    verdict: stable
  - plant: "m_ta = min"
    parameters: {m_ta: 80}
    rho: {bell: 0.7987, damped: 0.7986, damped_physical: 0.7985, bell_estimated: 0.7987, bell_measured: 0.7749, damped_measured: 0.7751, bell_no_force_sensor: 0.6898}
    verdict: stable
  - plant: "m_ta = max"
    parameters: {m_ta: 120}
    rho: {bell: 0.7766, damped: 0.7765, damped_physical: 0.7764, bell_estimated: 0.7766, bell_measured: 0.7043, damped_measured: 0.7042, bell_no_force_sensor: 0.7331}
    verdict: stable
  - plant: "E_oil = min"
    parameters: {E_oil: 800000000}
    rho: {bell: 0.7911, damped: 0.7911, damped_physical: 0.791, bell_estimated: 0.7911, bell_measured: 0.7641, damped_measured: 0.7649, bell_no_force_sensor: 0.7595}
    verdict: stable
  - plant: "E_oil = max"
    parameters: {E_oil: 1600000000}
    rho: {bell: 0.7782, damped: 0.7799, damped_physical: 0.7792, bell_estimated: 0.7782, bell_measured: 0.7882, damped_measured: 0.7884, bell_no_force_sensor: 0.789}
    verdict: stable
  - plant: "F_c = min"
    parameters: {F_c: 200}
    rho: {bell: 0.7886, damped: 0.7882, damped_physical: 0.7881, bell_estimated: 0.7886, bell_measured: 0.7213, damped_measured: 0.7213, bell_no_force_sensor: 0.718}
    verdict: stable
  - plant: "F_c = max"
    parameters: {F_c: 450}
    rho: {bell: 0.7896, damped: 0.7897, damped_physical: 0.7895, bell_estimated: 0.7896, bell_measured: 0.7135, damped_measured: 0.7138, bell_no_force_sensor: 0.7202}
    verdict: stable
  - plant: "U.lag = min"
    parameters: {U.lag: 0}
    rho: {bell: 0.7891, damped: 0.789, damped_physical: 0.7888, bell_estimated: 0.7891, bell_measured: 0.7188, damped_measured: 0.7189, bell_no_force_sensor: 0.7189}
    verdict: stable
  - plant: "U.lag = max"
    parameters: {U.lag: 0.005}
    rho: {bell: 0.8832, damped: 0.8876, damped_physical: 0.8868, bell_estimated: 0.8832, bell_measured: 0.917, damped_measured: 0.9073, bell_no_force_sensor: 0.8934}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = min, F_c = min, U.lag = min"
    parameters: {m_ta: 80, E_oil: 800000000, F_c: 200, U.lag: 0}
    rho: {bell: 0.7981, damped: 0.7979, damped_physical: 0.7978, bell_estimated: 0.7981, bell_measured: 0.6956, damped_measured: 0.6936, bell_no_force_sensor: 0.7679}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = min, F_c = min, U.lag = max"
    parameters: {m_ta: 80, E_oil: 800000000, F_c: 200, U.lag: 0.005}
    rho: {bell: 0.8834, damped: 0.884, damped_physical: 0.8851, bell_estimated: 0.8834, bell_measured: 0.9134, damped_measured: 0.9044, bell_no_force_sensor: 0.8864}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = min, F_c = max, U.lag = min"
    parameters: {m_ta: 80, E_oil: 800000000, F_c: 450, U.lag: 0}
    rho: {bell: 0.7983, damped: 0.7984, damped_physical: 0.7983, bell_estimated: 0.7983, bell_measured: 0.723, damped_measured: 0.7256, bell_no_force_sensor: 0.7627}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = min, F_c = max, U.lag = max"
    parameters: {m_ta: 80, E_oil: 800000000, F_c: 450, U.lag: 0.005}
    rho: {bell: 0.8792, damped: 0.8798, damped_physical: 0.8796, bell_estimated: 0.8795, bell_measured: 0.9143, damped_measured: 0.9061, bell_no_force_sensor: 0.8891}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = max, F_c = min, U.lag = min"
    parameters: {m_ta: 80, E_oil: 1600000000, F_c: 200, U.lag: 0}
    rho: {bell: 0.7924, damped: 0.7927, damped_physical: 0.7918, bell_estimated: 0.7924, bell_measured: 0.8247, damped_measured: 0.8253, bell_no_force_sensor: 0.7889}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = max, F_c = min, U.lag = max"
    parameters: {m_ta: 80, E_oil: 1600000000, F_c: 200, U.lag: 0.005}
    rho: {bell: 0.8855, damped: 0.8842, damped_physical: 0.8848, bell_estimated: 0.8855, bell_measured: 0.9344, damped_measured: 0.9237, bell_no_force_sensor: 0.9397}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = max, F_c = max, U.lag = min"
    parameters: {m_ta: 80, E_oil: 1600000000, F_c: 450, U.lag: 0}
    rho: {bell: 0.7918, damped: 0.7925, damped_physical: 0.7933, bell_estimated: 0.7918, bell_measured: 0.8174, damped_measured: 0.8186, bell_no_force_sensor: 0.789}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = max, F_c = max, U.lag = max"
    parameters: {m_ta: 80, E_oil: 1600000000, F_c: 450, U.lag: 0.005}
    rho: {bell: 0.8839, damped: 0.8839, damped_physical: 0.8847, bell_estimated: 0.8839, bell_measured: 0.934, damped_measured: 0.9232, bell_no_force_sensor: 0.9405}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = min, F_c = min, U.lag = min"
    parameters: {m_ta: 120, E_oil: 800000000, F_c: 200, U.lag: 0}
    rho: {bell: 0.7824, damped: 0.7823, damped_physical: 0.7823, bell_estimated: 0.7824, bell_measured: 0.7795, damped_measured: 0.7779, bell_no_force_sensor: 0.8602}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = min, F_c = min, U.lag = max"
    parameters: {m_ta: 120, E_oil: 800000000, F_c: 200, U.lag: 0.005}
    rho: {bell: 0.8948, damped: 0.8958, damped_physical: 0.8966, bell_estimated: 0.8948, bell_measured: 0.9154, damped_measured: 0.9067, bell_no_force_sensor: 0.8395}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = min, F_c = max, U.lag = min"
    parameters: {m_ta: 120, E_oil: 800000000, F_c: 450, U.lag: 0}
    rho: {bell: 0.7829, damped: 0.7831, damped_physical: 0.783, bell_estimated: 0.7829, bell_measured: 0.7843, damped_measured: 0.7837, bell_no_force_sensor: 0.8621}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = min, F_c = max, U.lag = max"
    parameters: {m_ta: 120, E_oil: 800000000, F_c: 450, U.lag: 0.005}
    rho: {bell: 0.8919, damped: 0.8953, damped_physical: 0.8939, bell_estimated: 0.8919, bell_measured: 0.9163, damped_measured: 0.9067, bell_no_force_sensor: 0.8402}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = max, F_c = min, U.lag = min"
    parameters: {m_ta: 120, E_oil: 1600000000, F_c: 200, U.lag: 0}
    rho: {bell: 0.7691, damped: 0.7694, damped_physical: 0.7691, bell_estimated: 0.7691, bell_measured: 0.7513, damped_measured: 0.7502, bell_no_force_sensor: 0.7897}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = max, F_c = min, U.lag = max"
    parameters: {m_ta: 120, E_oil: 1600000000, F_c: 200, U.lag: 0.005}
    rho: {bell: 0.8886, damped: 0.8889, damped_physical: 0.8897, bell_estimated: 0.8886, bell_measured: 0.9108, damped_measured: 0.9044, bell_no_force_sensor: 0.9209}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = max, F_c = max, U.lag = min"
    parameters: {m_ta: 120, E_oil: 1600000000, F_c: 450, U.lag: 0}
    rho: {bell: 0.7698, damped: 0.7709, damped_physical: 0.7705, bell_estimated: 0.7698, bell_measured: 0.7424, damped_measured: 0.7427, bell_no_force_sensor: 0.7902}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = max, F_c = max, U.lag = max"
    parameters: {m_ta: 120, E_oil: 1600000000, F_c: 450, U.lag: 0.005}
    rho: {bell: 0.8862, damped: 0.887, damped_physical: 0.8871, bell_estimated: 0.8862, bell_measured: 0.913, damped_measured: 0.9029, bell_no_force_sensor: 0.9211}
    verdict: stable
step_poles:
  y: [-49.3, "-75.6+228j", "-75.6-228j"]
search: {evaluations: 146, simulated_cost_before: 8.8365, simulated_cost_after: 0.8629, full_state_simulated_cost_before: 0.7821, full_state_simulated_cost_after: 0.6986, step_simulated_cost_before: 0.9707, step_simulated_cost_after: 0.9707}
