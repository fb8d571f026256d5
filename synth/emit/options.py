"""What a build asks of the backends: one frozen value every backend's `emit(law, options)` reads.

Example:
    >>> EmitOptions(real="float").real
    'float'
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

REALS = ("double", "float")


@dataclass(frozen=True)
class EmitOptions:
    """`real`: the C type ("double" or "float"); `fmu`: the controller FMU (and the firmware FMU of a
    model with measurements); `fmu_plant`: the plant FMU; `design`: where the shipped poles come from
    (`design.shipped.Shipped.data`); `proof`: what Eva proved of this C (`synth.proof.prove`)."""
    real: str = "double"
    fmu: bool = False
    fmu_plant: bool = False
    design: Mapping[str, Any] | None = None
    proof: Mapping[str, Any] | None = None

    def __post_init__(self):
        if self.real not in REALS:
            raise ValueError(f"real must be 'double' or 'float', not {self.real!r}")
