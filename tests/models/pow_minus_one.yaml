# Issue 7, defect 1: the C printer dropped the parentheses of 1/(k + x**2) standing alone.
name: pow_minus_one
states: {x: {}}
inputs: {u: {}}
outputs: {y: x}
parameters: {k: 2.0}
dynamics: {x: u/(k + x**2)}
controller: {poles: {y: [-1]}}
