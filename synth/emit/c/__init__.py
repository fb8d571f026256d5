"""C backend: the firmware, `<name>.h` and `<name>.c` (C99, no heap, reentrant), in double or float32.

`code` lays out the controller and its interface, `estimator` the `_step` (EKF, filters, resets,
fallbacks), `printer` and `statements` print SymPy as guarded C with shared subexpressions, `params`
lifts the parameters into the params struct; the templates are in `templates/`.
"""
from __future__ import annotations

from synth.emit.c.code import emit_c
from synth.emit.options import EmitOptions
from synth.symbolic.law import ControlLaw


def emit(law: ControlLaw, options: EmitOptions) -> dict[str, str]:
    """`{"<name>.h": ..., "<name>.c": ...}` in `options.real`."""
    return emit_c(law, options.real)
