"""Manifest backend: `manifest.json`, the machine-readable contract of the generated C (`contract`)."""
from __future__ import annotations

from synth.emit.manifest.contract import emit_manifest
from synth.emit.options import EmitOptions
from synth.symbolic.law import ControlLaw


def emit(law: ControlLaw, options: EmitOptions) -> dict[str, str]:
    """`{"manifest.json": ...}` with the FMUs, the design and the proof `options` name."""
    return emit_manifest(law, options.real, options.fmu, options.fmu_plant, options.design, options.proof)
