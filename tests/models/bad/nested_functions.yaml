# Twelve nested sines (the fuzzer, seed 28): SymPy's simplify and trigsimp ran for minutes on the
# 114-operation coefficient; now they are not tried beyond four levels of nesting, and the
# undecided zero test is one located error at once.
name: bad
states:
  x1: a
  x2: b
inputs:
  u1: {}
  u2: {}
outputs:
  y1: x1
  y2: "sin(sin(sin(sin(sin(sin(sin(sin(sin(sin(sin(sin(2*x2 + x1))))))))))))"
dynamics:
  x1: u1 + u2
  x2: 2*u1 + 2*u2
