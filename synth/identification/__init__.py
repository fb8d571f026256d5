"""Grey-box identification on the model file the controller is made from (`synth identify`).

records (CSV, `data`) -> multiple shooting (`shooting`) -> estimates with intervals (`fit`).
"""
