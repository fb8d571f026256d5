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
  y: [-302, "-42.4+99.5j", "-42.4-99.5j"]
changed: true
reason: "for every scenario: the sampled loop of the given poles was unstable on 12 of 15 declared plants, worst U.lag = max with rho 1.009 in scenario load_measured; with these (q_w = 1, q_th = 0.01, q_p_A = 1e+06, q_p_B = 1e+06, w_s = 0.507), the worst is rho 1.002 (corner J = min, T_c = max, U.lag = min), and the simulated worst case over the declared plants (max|e| relative to the given design's nominal run, penalties added; the mean over the scenarios) went from 56.5 to 2.81; full state (_control): the poles for every scenario, not refined apart (they were found from the pole families: `synth tune` refines one configuration); on the measurements (_step): the poles for every scenario, not refined apart (they were found from the pole families: `synth tune` refines one configuration)"
sample_time: 0.002
scenarios: ["sine", "sine_measured", "load_measured", "move_measured"]
plants:
  - plant: "nominal"
    parameters: {}
    rho: {sine: 0.9389, sine_measured: 0.988, load_measured: 0.9964, move_measured: 0.996}
    verdict: stable
  - plant: "J = min"
    parameters: {J: 0.006}
    rho: {sine: 0.888, sine_measured: 0.9872, load_measured: 0.9966, move_measured: 0.9977}
    verdict: stable
  - plant: "J = max"
    parameters: {J: 0.016}
    rho: {sine: 0.9626, sine_measured: 0.9881, load_measured: 0.9958, move_measured: 0.997}
    verdict: stable
  - plant: "T_c = min"
    parameters: {T_c: 0.5}
    rho: {sine: 0.9399, sine_measured: 0.987, load_measured: 0.9901, move_measured: 0.9936}
    verdict: stable
  - plant: "T_c = max"
    parameters: {T_c: 2}
    rho: {sine: 0.9402, sine_measured: 0.9872, load_measured: 1.0014, move_measured: 0.9994}
    verdict: stable
  - plant: "U.lag = min"
    parameters: {U.lag: 0}
    rho: {sine: 0.9389, sine_measured: 0.988, load_measured: 0.9964, move_measured: 0.996}
    verdict: stable
  - plant: "U.lag = max"
    parameters: {U.lag: 0.003}
    rho: {sine: 0.933, sine_measured: 0.9898, load_measured: 0.9953, move_measured: 0.9981}
    verdict: stable
  - plant: "corner J = min, T_c = min, U.lag = min"
    parameters: {J: 0.006, T_c: 0.5, U.lag: 0}
    rho: {sine: 0.8925, sine_measured: 0.9855, load_measured: 0.9894, move_measured: 0.9937}
    verdict: stable
  - plant: "corner J = min, T_c = min, U.lag = max"
    parameters: {J: 0.006, T_c: 0.5, U.lag: 0.003}
    rho: {sine: 0.9538, sine_measured: 0.9896, load_measured: 0.9908, move_measured: 0.9957}
    verdict: stable
  - plant: "corner J = min, T_c = max, U.lag = min"
    parameters: {J: 0.006, T_c: 2, U.lag: 0}
    rho: {sine: 0.8887, sine_measured: 0.9855, load_measured: 1.002, move_measured: 0.9997}
    verdict: stable
  - plant: "corner J = min, T_c = max, U.lag = max"
    parameters: {J: 0.006, T_c: 2, U.lag: 0.003}
    rho: {sine: 0.946, sine_measured: 0.9898, load_measured: 1.0012, move_measured: 1}
    verdict: stable
  - plant: "corner J = max, T_c = min, U.lag = min"
    parameters: {J: 0.016, T_c: 0.5, U.lag: 0}
    rho: {sine: 0.9634, sine_measured: 0.987, load_measured: 0.9899, move_measured: 0.9937}
    verdict: stable
  - plant: "corner J = max, T_c = min, U.lag = max"
    parameters: {J: 0.016, T_c: 0.5, U.lag: 0.003}
    rho: {sine: 0.9616, sine_measured: 0.9886, load_measured: 0.9911, move_measured: 0.9941}
    verdict: stable
  - plant: "corner J = max, T_c = max, U.lag = min"
    parameters: {J: 0.016, T_c: 2, U.lag: 0}
    rho: {sine: 0.9636, sine_measured: 0.9865, load_measured: 1.0009, move_measured: 0.9986}
    verdict: stable
  - plant: "corner J = max, T_c = max, U.lag = max"
    parameters: {J: 0.016, T_c: 2, U.lag: 0.003}
    rho: {sine: 0.9612, sine_measured: 0.9906, load_measured: 1.001, move_measured: 0.9991}
    verdict: stable
controller_model: {w_s: 0.507}
process_noise: {th: 0.01, w: 1, p_A: 1000000, p_B: 1000000}
search: {evaluations: 68, simulated_cost_before: 56.4556, simulated_cost_after: 2.8116}
