"""CasADi backend: the control law (and the estimator of `_step`) as CasADi functions, `<name>.casadi`,
for optimization and simulation; the same expressions the C is printed from (`function`).
"""
from __future__ import annotations

from synth.emit.casadi.function import emit_casadi
from synth.emit.options import EmitOptions
from synth.symbolic.law import ControlLaw


def emit(law: ControlLaw, options: EmitOptions) -> dict[str, str]:
    """`{"<name>.casadi": ...}` and `<name>_estimator.casadi` with measurements (double only)."""
    return emit_casadi(law)
