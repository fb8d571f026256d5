# The design of maglev.yaml: the poles `synth maglev.yaml` ships, chosen by
# `synth design maglev.yaml` (synth 0.1.0).  Commit this file beside the model.
# A build ships these poles while model_digest is the model's (comments and layout do not
# count); after a change to the model, run `synth design` again.  Every build verifies the
# poles on every declared plant itself; `plants` is what the design verified.
design_of: "maglev.yaml"
model_digest: "sha256:9030c87610ecc9d60854b4e19f1e5cc3dd7325400b23ad132d37dfd189b04277"
synth: "0.1.0"
given_poles:
  y: [-120, "-90+90j", "-90-90j"]
poles:
  y: [-412, "-345+901j", "-345-901j"]
changed: true
reason: "for every scenario: the sampled loop is stable on all 3 declared plants: worst rho 0.983 (k = min); full state (_control): refined from the poles for every scenario, no scenario's worst case larger; with these, the worst is rho 0.912 (k = max), and the simulated worst case over the declared plants (max|e| relative to the given design's nominal run, penalties added; the mean over the scenarios) went from 1.93e+03 to 43.9; on the measurements (_step): refined from the poles for every scenario, no scenario's worst case larger; with these, the worst is rho 0.973 (k = max), and the simulated worst case over the declared plants (max|e| relative to the given design's nominal run, penalties added; the mean over the scenarios) went from 2.42 to 0.883"
sample_time: 0.001
scenarios: ["hold", "hold_measured", "move_measured"]
plants:
  - plant: "nominal"
    parameters: {}
    rho: {hold: 0.8309, hold_measured: 0.9644, move_measured: 0.9654}
    verdict: stable
  - plant: "k = min"
    parameters: {k: 8.0e-05}
    rho: {hold: 0.7464, hold_measured: 0.9696, move_measured: 0.9695}
    verdict: stable
  - plant: "k = max"
    parameters: {k: 0.00012}
    rho: {hold: 0.9124, hold_measured: 0.973, move_measured: 0.973}
    verdict: stable
step_poles:
  y: [-75.5, "-329+329j", "-329-329j"]
search: {evaluations: 140, full_state_simulated_cost_before: 1926.1321, full_state_simulated_cost_after: 43.8849, step_simulated_cost_before: 2.4248, step_simulated_cost_after: 0.8832}
