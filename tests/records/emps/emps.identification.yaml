# The identification of emps.yaml by `synth identify` (synth 0.1.0): the
# estimates are in the model's units; `interval` is the 95 % interval from the fit's
# sandwich covariance scaled by the residuals (it assumes the model explains the data).
identification_of: "emps.yaml"
model_digest: "sha256:4062c324340e78fcc01bd8d9ee41e6d0384f682509dc7abad2c43ddcb9292cd9"
synth: "0.1.0"
data:
  - {file: "estimation.csv", digest: "sha256:da75631ff7d720ae73aa59ba11eb580c4e584114cdf0f9521febc0bf307d413b", samples: 4968}
method: {name: "inverse dynamics", cutoff_hz: 18.3, decimation: 2, rows: 2451}
parameters:
  M: {value: 95.3019, std: 0.272255, interval: [94.7683, 95.8355], unit: "kg"}
  F_v: {value: 210.382, std: 3.56668, interval: [203.391, 217.373], unit: "N s/m"}
  F_c: {value: 19.8095, std: 0.321772, interval: [19.1789, 20.4402], unit: "N"}
  OF: {value: -3.17465, std: 0.104361, interval: [-3.3792, -2.97011], unit: "N"}
