# The identification of emps.yaml by `synth identify` (synth 0.1.0): the
# estimates are in the model's units; `interval` is the 95 % interval from the inverse
# Gauss-Newton Hessian scaled by the residuals (it assumes the model explains the data).
identification_of: "emps.yaml"
model_digest: "sha256:4062c324340e78fcc01bd8d9ee41e6d0384f682509dc7abad2c43ddcb9292cd9"
synth: "0.1.0"
data:
  - {file: "estimation.csv", digest: "sha256:da75631ff7d720ae73aa59ba11eb580c4e584114cdf0f9521febc0bf307d413b", samples: 4968}
method: {name: "multiple shooting", segment_samples: 10, substeps: 10}
parameters:
  M: {value: 94.5303, std: 0.0328915, interval: [94.4658, 94.5947], unit: "kg"}
  F_v: {value: 199.839, std: 0.312431, interval: [199.227, 200.451], unit: "N s/m"}
  F_c: {value: 20.8552, std: 0.0278649, interval: [20.8006, 20.9098], unit: "N"}
  OF: {value: -3.19051, std: 0.0114591, interval: [-3.21297, -3.16805], unit: "N"}
