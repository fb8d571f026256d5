# Issue 7, defect 2 with the parameters typed in as numbers: the rounding residue of
# 1/(0.3 - 0.1) + 1/(0.1 - 0.3) in binary floating point must not pass for a coefficient.
name: hidden_zero_numbers
# a nondimensional test model: every quantity and its time are pure numbers
time_unit: "1"
states: {x1: {unit: "-"}, x2: {unit: "-"}}
inputs: {u: {unit: "-"}}
outputs: {y: x1 + x2}
dynamics:
  x1: x2 + u/(0.3 - 0.1)
  x2: -x1 + u/(0.1 - 0.3)
controller: {poles: {y: [-1, -2]}}
