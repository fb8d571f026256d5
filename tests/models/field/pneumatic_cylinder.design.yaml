# The design of pneumatic_cylinder.yaml: the poles `synth pneumatic_cylinder.yaml` ships, chosen by
# `synth design pneumatic_cylinder.yaml` (synth 0.1.0).  Commit this file beside the model.
# A build ships these poles while model_digest is the model's (comments and layout do not
# count); after a change to the model, run `synth design` again.  Every build verifies the
# poles on every declared plant itself; `plants` is what the design verified.
design_of: "pneumatic_cylinder.yaml"
model_digest: "sha256:6d736163f9bc0b541dc22ccd46fdd29f06be581e3ff51f19aa0a61424bfd32d0"
synth: "0.1.0"
given_poles:
  y: [-50, "-40+40j", "-40-40j"]
poles:
  y: [-251, "-36.2+103j", "-36.2-103j"]
changed: true
reason: "for every scenario: the sampled loop of the given poles was unstable on 10 of 15 declared plants, worst corner M = max, F_c = max, U.lag = max with rho 1.006 in scenario load_measured; with these (q_v = 10, v_s = 0.0276), the worst is rho 0.998 (corner M = max, F_c = max, U.lag = max), and the simulated worst case over the declared plants (max|e| relative to the given design's nominal run, penalties added; the mean over the scenarios) went from 6.47 to 1.11; full state (_control): the poles for every scenario, not refined apart (they were found from the pole families: `synth tune` refines one configuration); on the measurements (_step): the poles for every scenario, not refined apart (they were found from the pole families: `synth tune` refines one configuration)"
sample_time: 0.001
scenarios: ["sine", "sine_measured", "load_measured", "move_measured"]
plants:
  - plant: "nominal"
    parameters: {}
    rho: {sine: 0.9652, sine_measured: 0.9972, load_measured: 0.9971, move_measured: 0.9976}
    verdict: stable
  - plant: "M = min"
    parameters: {M: 1}
    rho: {sine: 0.9304, sine_measured: 0.9972, load_measured: 0.9971, move_measured: 0.9976}
    verdict: stable
  - plant: "M = max"
    parameters: {M: 3}
    rho: {sine: 0.9775, sine_measured: 0.9971, load_measured: 0.9971, move_measured: 0.9976}
    verdict: stable
  - plant: "F_c = min"
    parameters: {F_c: 5}
    rho: {sine: 0.9687, sine_measured: 0.9972, load_measured: 0.9969, move_measured: 0.9971}
    verdict: stable
  - plant: "F_c = max"
    parameters: {F_c: 30}
    rho: {sine: 0.9658, sine_measured: 0.997, load_measured: 0.9973, move_measured: 0.998}
    verdict: stable
  - plant: "U.lag = min"
    parameters: {U.lag: 0}
    rho: {sine: 0.9652, sine_measured: 0.9972, load_measured: 0.9971, move_measured: 0.9976}
    verdict: stable
  - plant: "U.lag = max"
    parameters: {U.lag: 0.002}
    rho: {sine: 0.9634, sine_measured: 0.9977, load_measured: 0.9973, move_measured: 0.9978}
    verdict: stable
  - plant: "corner M = min, F_c = min, U.lag = min"
    parameters: {M: 1, F_c: 5, U.lag: 0}
    rho: {sine: 0.935, sine_measured: 0.9973, load_measured: 0.9969, move_measured: 0.9971}
    verdict: stable
  - plant: "corner M = min, F_c = min, U.lag = max"
    parameters: {M: 1, F_c: 5, U.lag: 0.002}
    rho: {sine: 0.9459, sine_measured: 0.9979, load_measured: 0.9971, move_measured: 0.9975}
    verdict: stable
  - plant: "corner M = min, F_c = max, U.lag = min"
    parameters: {M: 1, F_c: 30, U.lag: 0}
    rho: {sine: 0.9314, sine_measured: 0.9969, load_measured: 0.9973, move_measured: 0.998}
    verdict: stable
  - plant: "corner M = min, F_c = max, U.lag = max"
    parameters: {M: 1, F_c: 30, U.lag: 0.002}
    rho: {sine: 0.9365, sine_measured: 0.9974, load_measured: 0.9974, move_measured: 0.9981}
    verdict: stable
  - plant: "corner M = max, F_c = min, U.lag = min"
    parameters: {M: 3, F_c: 5, U.lag: 0}
    rho: {sine: 0.9802, sine_measured: 0.9972, load_measured: 0.9969, move_measured: 0.9971}
    verdict: stable
  - plant: "corner M = max, F_c = min, U.lag = max"
    parameters: {M: 3, F_c: 5, U.lag: 0.002}
    rho: {sine: 0.98, sine_measured: 0.9977, load_measured: 0.9972, move_measured: 0.998}
    verdict: stable
  - plant: "corner M = max, F_c = max, U.lag = min"
    parameters: {M: 3, F_c: 30, U.lag: 0}
    rho: {sine: 0.9773, sine_measured: 0.997, load_measured: 0.9973, move_measured: 0.998}
    verdict: stable
  - plant: "corner M = max, F_c = max, U.lag = max"
    parameters: {M: 3, F_c: 30, U.lag: 0.002}
    rho: {sine: 0.9752, sine_measured: 0.9975, load_measured: 0.9974, move_measured: 0.9982}
    verdict: stable
controller_model: {v_s: 0.0276}
process_noise: {v: 10}
search: {evaluations: 32, simulated_cost_before: 6.4733, simulated_cost_after: 1.1076}
