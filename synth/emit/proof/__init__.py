"""Proof backend: the Frama-C Eva harness the proof ran (`proof/<name>_eva.c`, `proof/eva_prelude.h`);
`harness` also gives the boxes the proof assumes to `synth.proof`.
"""
from __future__ import annotations

from synth.emit.options import EmitOptions
from synth.emit.proof.harness import emit_proof_harness
from synth.symbolic.law import ControlLaw


def emit(law: ControlLaw, options: EmitOptions) -> dict[str, str]:
    """The harness and prelude for the C in `options.real`."""
    return emit_proof_harness(law, options.real)
