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
  y: [-120, "-90+90j", "-90-90j"]
changed: false
reason: "for every scenario: the sampled loop is stable on all 3 declared plants: worst rho 0.983 (k = min); full state (_control): the poles for every scenario, kept: the search found none with a smaller simulated worst case (1.93e+03) that is no worse in any scenario; on the measurements (_step): the poles for every scenario, kept: the search found none with a smaller simulated worst case (2.42) that is no worse in any scenario"
sample_time: 0.001
scenarios: ["hold", "hold_measured", "move_measured"]
plants:
  - plant: "nominal"
    parameters: {}
    rho: {hold: 0.9092, hold_measured: 0.9648, move_measured: 0.966}
    verdict: stable
  - plant: "k = min"
    parameters: {k: 8.0e-05}
    rho: {hold: 0.9433, hold_measured: 0.9826, move_measured: 0.9825}
    verdict: stable
  - plant: "k = max"
    parameters: {k: 0.00012}
    rho: {hold: 0.9187, hold_measured: 0.9766, move_measured: 0.9766}
    verdict: stable
