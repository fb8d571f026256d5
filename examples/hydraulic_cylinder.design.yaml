# The design of hydraulic_cylinder.yaml: the poles `synth hydraulic_cylinder.yaml` ships, chosen by
# `synth design hydraulic_cylinder.yaml` (synth 0.1.0).  Commit this file beside the model.
# A build ships these poles while model_digest is the model's (comments and layout do not
# count); after a change to the model, run `synth design` again.  Every build verifies the
# poles on every declared plant itself; `plants` is what the design verified.
design_of: "hydraulic_cylinder.yaml"
model_digest: "sha256:29cc63fbd1154ee0157567bca8b7b665bed364c50d41159dc14d3330edf7d32f"
synth: "0.1.0"
given_poles:
  y: [-300, "-50+50j", "-50-50j"]
poles:
  y: [-89.5, "-89+89j", "-89-89j"]
changed: true
reason: "the sampled loop of the given poles was unstable on 5 of 15 declared plants, worst E_oil = max with rho 1.197 in scenario bell; with these, the worst is rho 0.936 (corner m_ta = min, E_oil = max, F_c = min), and the simulated worst case over the declared plants (max|e| relative to the given design's nominal run, penalties added; the mean over the scenarios) went from 9.88 to 1.94"
sample_time: 0.004
scenarios: ["bell", "damped", "damped_physical", "bell_estimated", "bell_measured", "damped_measured", "bell_no_force_sensor"]
plants:
  - plant: "nominal"
    parameters: {}
    rho: {bell: 0.8927, damped: 0.8926, damped_physical: 0.8937, bell_estimated: 0.8908, bell_measured: 0.894, damped_measured: 0.8938, bell_no_force_sensor: 0.8923}
    verdict: stable
  - plant: "m_ta = min"
    parameters: {m_ta: 80}
    rho: {bell: 0.8776, damped: 0.8799, damped_physical: 0.881, bell_estimated: 0.8801, bell_measured: 0.9085, damped_measured: 0.9102, bell_no_force_sensor: 0.8969}
    verdict: stable
  - plant: "m_ta = max"
    parameters: {m_ta: 120}
    rho: {bell: 0.9012, damped: 0.9024, damped_physical: 0.9041, bell_estimated: 0.9014, bell_measured: 0.8791, damped_measured: 0.8806, bell_no_force_sensor: 0.8903}
    verdict: stable
  - plant: "E_oil = min"
    parameters: {E_oil: 800000000}
    rho: {bell: 0.9064, damped: 0.9064, damped_physical: 0.9079, bell_estimated: 0.9083, bell_measured: 0.8952, damped_measured: 0.8906, bell_no_force_sensor: 0.8974}
    verdict: stable
  - plant: "E_oil = max"
    parameters: {E_oil: 1600000000}
    rho: {bell: 0.8902, damped: 0.8912, damped_physical: 0.8925, bell_estimated: 0.891, bell_measured: 0.913, damped_measured: 0.9137, bell_no_force_sensor: 0.9122}
    verdict: stable
  - plant: "F_c = min"
    parameters: {F_c: 200}
    rho: {bell: 0.893, damped: 0.8927, damped_physical: 0.8944, bell_estimated: 0.8917, bell_measured: 0.8937, damped_measured: 0.8968, bell_no_force_sensor: 0.8911}
    verdict: stable
  - plant: "F_c = max"
    parameters: {F_c: 450}
    rho: {bell: 0.8924, damped: 0.8921, damped_physical: 0.8933, bell_estimated: 0.8906, bell_measured: 0.889, damped_measured: 0.8911, bell_no_force_sensor: 0.8925}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = min, F_c = min"
    parameters: {m_ta: 80, E_oil: 800000000, F_c: 200}
    rho: {bell: 0.9044, damped: 0.9012, damped_physical: 0.9024, bell_estimated: 0.9039, bell_measured: 0.9021, damped_measured: 0.9003, bell_no_force_sensor: 0.8976}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = min, F_c = max"
    parameters: {m_ta: 80, E_oil: 800000000, F_c: 450}
    rho: {bell: 0.9034, damped: 0.9006, damped_physical: 0.9015, bell_estimated: 0.9034, bell_measured: 0.8943, damped_measured: 0.8926, bell_no_force_sensor: 0.8975}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = max, F_c = min"
    parameters: {m_ta: 80, E_oil: 1600000000, F_c: 200}
    rho: {bell: 0.9359, damped: 0.9241, damped_physical: 0.926, bell_estimated: 0.9352, bell_measured: 0.9247, damped_measured: 0.9241, bell_no_force_sensor: 0.9277}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = max, F_c = max"
    parameters: {m_ta: 80, E_oil: 1600000000, F_c: 450}
    rho: {bell: 0.9335, damped: 0.9219, damped_physical: 0.923, bell_estimated: 0.9328, bell_measured: 0.9158, damped_measured: 0.9149, bell_no_force_sensor: 0.9234}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = min, F_c = min"
    parameters: {m_ta: 120, E_oil: 800000000, F_c: 200}
    rho: {bell: 0.9106, damped: 0.9098, damped_physical: 0.9124, bell_estimated: 0.9121, bell_measured: 0.8994, damped_measured: 0.8941, bell_no_force_sensor: 0.8973}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = min, F_c = max"
    parameters: {m_ta: 120, E_oil: 800000000, F_c: 450}
    rho: {bell: 0.9116, damped: 0.9096, damped_physical: 0.9112, bell_estimated: 0.912, bell_measured: 0.8886, damped_measured: 0.8837, bell_no_force_sensor: 0.8971}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = max, F_c = min"
    parameters: {m_ta: 120, E_oil: 1600000000, F_c: 200}
    rho: {bell: 0.8986, damped: 0.9003, damped_physical: 0.9016, bell_estimated: 0.8982, bell_measured: 0.9006, damped_measured: 0.8984, bell_no_force_sensor: 0.9111}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = max, F_c = max"
    parameters: {m_ta: 120, E_oil: 1600000000, F_c: 450}
    rho: {bell: 0.8982, damped: 0.8996, damped_physical: 0.901, bell_estimated: 0.8976, bell_measured: 0.8974, damped_measured: 0.8982, bell_no_force_sensor: 0.9118}
    verdict: stable
search: {evaluations: 37, simulated_cost_before: 9.8779, simulated_cost_after: 1.9391}
