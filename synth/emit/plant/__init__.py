"""Simulation-plant backend: the model's right-hand side and RK4 stepper as C for the host
(`code`), and the sampled loop's growth driver (`templates/loop_growth.c.j2`, rendered by
`sim.sampled_loop`). Not firmware: `synth simulate` compiles it with the controller.
"""
from __future__ import annotations

from synth.emit.options import EmitOptions
from synth.emit.plant.code import emit_plant
from synth.symbolic.law import ControlLaw


def emit(law: ControlLaw, options: EmitOptions) -> dict[str, str]:
    """`{"<name>_plant.c": ...}`: the controller's own model as a plant (a scenario's plant and
    limits go through `emit_plant`)."""
    return {f"{law.model.name}_plant.c": emit_plant(law.model)}
