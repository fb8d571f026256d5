"""Report backend: `report.md` for people (`report`, template in `templates/`)."""
from __future__ import annotations

from synth.emit.options import EmitOptions
from synth.emit.report.report import emit_report
from synth.symbolic.law import ControlLaw


def emit(law: ControlLaw, options: EmitOptions) -> dict[str, str]:
    """`{"report.md": ...}` with the design and the proof `options` name."""
    return emit_report(law, options.real, options.design, options.proof)
