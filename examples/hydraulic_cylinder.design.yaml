# The design of hydraulic_cylinder.yaml: the poles `synth hydraulic_cylinder.yaml` ships, chosen by
# `synth design hydraulic_cylinder.yaml` (synth 0.1.0).  Commit this file beside the model.
# A build ships these poles while model_digest is the model's (comments and layout do not
# count); after a change to the model, run `synth design` again.  Every build verifies the
# poles on every declared plant itself; `plants` is what the design verified.
design_of: "hydraulic_cylinder.yaml"
model_digest: "sha256:00bdfb8b81797e6c0a5a8fc3ee1d59eb6df36c1c97129d104990595e0395e69e"
synth: "0.1.0"
given_poles:
  y: [-300, "-50+50j", "-50-50j"]
poles:
  y: [-105, "-81.2+81.2j", "-81.2-81.2j"]
changed: true
reason: "the sampled loop of the given poles was unstable on 5 of 15 declared plants, worst E_oil = max with rho 1.197 in scenario bell; with these, the worst is rho 0.935 (corner m_ta = min, E_oil = max, F_c = min), and the simulated worst case over the declared plants (max|e| relative to the given design's nominal run, penalties added; the mean over the scenarios) went from 9.11 to 1.89"
sample_time: 0.004
scenarios: ["bell", "damped", "damped_physical", "bell_estimated", "bell_measured", "damped_measured", "bell_no_force_sensor"]
plants:
  - plant: "nominal"
    parameters: {}
    rho: {bell: 0.8979, damped: 0.8982, damped_physical: 0.8981, bell_estimated: 0.8974, bell_measured: 0.8984, damped_measured: 0.9004, bell_no_force_sensor: 0.8998}
    verdict: stable
  - plant: "m_ta = min"
    parameters: {m_ta: 80}
    rho: {bell: 0.8853, damped: 0.8886, damped_physical: 0.889, bell_estimated: 0.8863, bell_measured: 0.9138, damped_measured: 0.9144, bell_no_force_sensor: 0.9016}
    verdict: stable
  - plant: "m_ta = max"
    parameters: {m_ta: 120}
    rho: {bell: 0.9066, damped: 0.9088, damped_physical: 0.9083, bell_estimated: 0.9073, bell_measured: 0.8858, damped_measured: 0.8859, bell_no_force_sensor: 0.8959}
    verdict: stable
  - plant: "E_oil = min"
    parameters: {E_oil: 800000000}
    rho: {bell: 0.9102, damped: 0.9092, damped_physical: 0.9107, bell_estimated: 0.9111, bell_measured: 0.8977, damped_measured: 0.8938, bell_no_force_sensor: 0.8985}
    verdict: stable
  - plant: "E_oil = max"
    parameters: {E_oil: 1600000000}
    rho: {bell: 0.896, damped: 0.8944, damped_physical: 0.8948, bell_estimated: 0.895, bell_measured: 0.9163, damped_measured: 0.9178, bell_no_force_sensor: 0.9173}
    verdict: stable
  - plant: "F_c = min"
    parameters: {F_c: 200}
    rho: {bell: 0.8983, damped: 0.8991, damped_physical: 0.8991, bell_estimated: 0.8972, bell_measured: 0.9006, damped_measured: 0.9022, bell_no_force_sensor: 0.8992}
    verdict: stable
  - plant: "F_c = max"
    parameters: {F_c: 450}
    rho: {bell: 0.8976, damped: 0.8987, damped_physical: 0.8985, bell_estimated: 0.8974, bell_measured: 0.8961, damped_measured: 0.8958, bell_no_force_sensor: 0.8991}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = min, F_c = min"
    parameters: {m_ta: 80, E_oil: 800000000, F_c: 200}
    rho: {bell: 0.906, damped: 0.9037, damped_physical: 0.9043, bell_estimated: 0.9072, bell_measured: 0.9054, damped_measured: 0.9032, bell_no_force_sensor: 0.8989}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = min, F_c = max"
    parameters: {m_ta: 80, E_oil: 800000000, F_c: 450}
    rho: {bell: 0.9065, damped: 0.9028, damped_physical: 0.9038, bell_estimated: 0.9069, bell_measured: 0.8976, damped_measured: 0.8957, bell_no_force_sensor: 0.8986}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = max, F_c = min"
    parameters: {m_ta: 80, E_oil: 1600000000, F_c: 200}
    rho: {bell: 0.9351, damped: 0.9243, damped_physical: 0.9249, bell_estimated: 0.9353, bell_measured: 0.9277, damped_measured: 0.9267, bell_no_force_sensor: 0.9291}
    verdict: stable
  - plant: "corner m_ta = min, E_oil = max, F_c = max"
    parameters: {m_ta: 80, E_oil: 1600000000, F_c: 450}
    rho: {bell: 0.9328, damped: 0.9217, damped_physical: 0.9226, bell_estimated: 0.933, bell_measured: 0.9195, damped_measured: 0.9223, bell_no_force_sensor: 0.9271}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = min, F_c = min"
    parameters: {m_ta: 120, E_oil: 800000000, F_c: 200}
    rho: {bell: 0.9148, damped: 0.9133, damped_physical: 0.9145, bell_estimated: 0.9137, bell_measured: 0.8999, damped_measured: 0.8939, bell_no_force_sensor: 0.8983}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = min, F_c = max"
    parameters: {m_ta: 120, E_oil: 800000000, F_c: 450}
    rho: {bell: 0.9138, damped: 0.9129, damped_physical: 0.9142, bell_estimated: 0.9139, bell_measured: 0.8902, damped_measured: 0.8848, bell_no_force_sensor: 0.8981}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = max, F_c = min"
    parameters: {m_ta: 120, E_oil: 1600000000, F_c: 200}
    rho: {bell: 0.9042, damped: 0.9061, damped_physical: 0.9065, bell_estimated: 0.9028, bell_measured: 0.9072, damped_measured: 0.905, bell_no_force_sensor: 0.9197}
    verdict: stable
  - plant: "corner m_ta = max, E_oil = max, F_c = max"
    parameters: {m_ta: 120, E_oil: 1600000000, F_c: 450}
    rho: {bell: 0.9039, damped: 0.9054, damped_physical: 0.9054, bell_estimated: 0.9024, bell_measured: 0.9031, damped_measured: 0.904, bell_no_force_sensor: 0.9197}
    verdict: stable
search: {evaluations: 37, simulated_cost_before: 9.1136, simulated_cost_after: 1.895}
