# Issue 7, defect 1: the C printer dropped the parentheses of 1/(k + x**2) standing alone.
name: pow_minus_one
# a nondimensional test model: every quantity and its time are pure numbers
time_unit: "1"
states: {x: {unit: "-"}}
inputs: {u: {unit: "-"}}
outputs: {y: x}
parameters: {k: {value: 2.0, unit: "-"}}
dynamics: {x: u/(k + x**2)}
controller: {poles: {y: [-1]}}
