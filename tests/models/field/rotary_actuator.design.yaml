# The design of rotary_actuator.yaml: the poles `synth rotary_actuator.yaml` ships, chosen by
# `synth design rotary_actuator.yaml` (synth 0.1.0).  Commit this file beside the model.
# A build ships these poles while model_digest is the model's (comments and layout do not
# count); after a change to the model, run `synth design` again.  Every build verifies the
# poles on every declared plant itself; `plants` is what the design verified.
design_of: "rotary_actuator.yaml"
model_digest: "sha256:9d00c5ce2226c50def837463b4ad7b9bf5ff0ac483f34cc25a96e757e0720d2a"
synth: "0.1.0"
given_poles:
  y: [-60, "-50+50j", "-50-50j"]
poles:
  y: [-171, "-83.6+0.0975j", "-83.6-0.0975j"]
changed: true
reason: "for every scenario: with the disturbance observer 10 x faster (q_T_L_1 = 10; its simulated worst case 2.3 against 2.51 with the model's): the sampled loop of the given poles was unstable on 15 of 15 declared plants, worst corner J = min, T_c = min, U.lag = max with rho 1.045 in scenario load_measured; with these (q_w = 10, q_th = 0.01, q_p_A = 1e+06, q_p_B = 1e+06, w_s = 0.297), the worst is rho 1.002 (corner J = min, T_c = min, U.lag = max), and the simulated worst case over the declared plants (max|e| relative to the given design's nominal run, penalties added; the mean over the scenarios) went from 114 to 2.3; full state (_control): the poles for every scenario, not refined apart (they were found from the pole families: `synth tune` refines one configuration); on the measurements (_step): the poles for every scenario, not refined apart (they were found from the pole families: `synth tune` refines one configuration)"
sample_time: 0.002
scenarios: ["sine", "sine_measured", "load_measured", "move_measured"]
plants:
  - plant: "nominal"
    parameters: {}
    rho: {sine: 0.8839, sine_measured: 0.9865, load_measured: 0.994, move_measured: 0.9954}
    verdict: stable
  - plant: "J = min"
    parameters: {J: 0.006}
    rho: {sine: 0.9145, sine_measured: 0.9863, load_measured: 0.9939, move_measured: 0.9955}
    verdict: stable
  - plant: "J = max"
    parameters: {J: 0.016}
    rho: {sine: 0.9352, sine_measured: 0.9865, load_measured: 0.9941, move_measured: 0.9954}
    verdict: stable
  - plant: "T_c = min"
    parameters: {T_c: 0.5}
    rho: {sine: 0.8822, sine_measured: 0.9872, load_measured: 0.9858, move_measured: 0.989}
    verdict: stable
  - plant: "T_c = max"
    parameters: {T_c: 2}
    rho: {sine: 0.8854, sine_measured: 0.9898, load_measured: 1.0004, move_measured: 1.0001}
    verdict: stable
  - plant: "U.lag = min"
    parameters: {U.lag: 0}
    rho: {sine: 0.8839, sine_measured: 0.9865, load_measured: 0.994, move_measured: 0.9954}
    verdict: stable
  - plant: "U.lag = max"
    parameters: {U.lag: 0.003}
    rho: {sine: 0.9075, sine_measured: 0.9871, load_measured: 0.9938, move_measured: 0.9935}
    verdict: stable
  - plant: "corner J = min, T_c = min, U.lag = min"
    parameters: {J: 0.006, T_c: 0.5, U.lag: 0}
    rho: {sine: 0.9136, sine_measured: 0.9863, load_measured: 0.9906, move_measured: 0.9919}
    verdict: stable
  - plant: "corner J = min, T_c = min, U.lag = max"
    parameters: {J: 0.006, T_c: 0.5, U.lag: 0.003}
    rho: {sine: 0.974, sine_measured: 1.0001, load_measured: 0.9956, move_measured: 1.002}
    verdict: stable
  - plant: "corner J = min, T_c = max, U.lag = min"
    parameters: {J: 0.006, T_c: 2, U.lag: 0}
    rho: {sine: 0.9192, sine_measured: 0.9914, load_measured: 1.0011, move_measured: 1.0009}
    verdict: stable
  - plant: "corner J = min, T_c = max, U.lag = max"
    parameters: {J: 0.006, T_c: 2, U.lag: 0.003}
    rho: {sine: 0.956, sine_measured: 0.9945, load_measured: 1.0011, move_measured: 1.0006}
    verdict: stable
  - plant: "corner J = max, T_c = min, U.lag = min"
    parameters: {J: 0.016, T_c: 0.5, U.lag: 0}
    rho: {sine: 0.9344, sine_measured: 0.9875, load_measured: 0.9845, move_measured: 0.9894}
    verdict: stable
  - plant: "corner J = max, T_c = min, U.lag = max"
    parameters: {J: 0.016, T_c: 0.5, U.lag: 0.003}
    rho: {sine: 0.9403, sine_measured: 0.9882, load_measured: 0.9861, move_measured: 0.9904}
    verdict: stable
  - plant: "corner J = max, T_c = max, U.lag = min"
    parameters: {J: 0.016, T_c: 2, U.lag: 0}
    rho: {sine: 0.9374, sine_measured: 0.9884, load_measured: 1.0005, move_measured: 0.9992}
    verdict: stable
  - plant: "corner J = max, T_c = max, U.lag = max"
    parameters: {J: 0.016, T_c: 2, U.lag: 0.003}
    rho: {sine: 0.9378, sine_measured: 0.9891, load_measured: 1.0005, move_measured: 0.9987}
    verdict: stable
controller_model: {w_s: 0.297}
process_noise: {th: 0.01, w: 10, p_A: 1000000, p_B: 1000000, T_L: 10}
search: {evaluations: 131, simulated_cost_before: 56.4556, simulated_cost_after: 2.3017}
