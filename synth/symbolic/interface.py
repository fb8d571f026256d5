"""The array layouts and params struct of the generated functions, read from a law.

The C, the CasADi functions, the NumPy evaluator, the manifest, the FMU and the PIL runtime
agree on one `Interface`: the states' order, the inputs with their limits, the reference and
disturbance slots, and the params struct's fields (`Param`: the model's parameters, the gains,
the scheduled gains, the estimator's tuning). It reads the law and the estimator's design and
sits above both; the contract's constants (`symbolic.contract`) sit below them.

Example:
    >>> Param("c0_y", 27000.0, "gain", "y", 0).role
    'gain'
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from synth.symbolic.estimator import estimator_of
from synth.symbolic.law import ControlLaw


class Param(NamedTuple):
    """One field of the params struct: its name, nominal value, what it is, and for a gain the
    output and derivative order (for an uncertainty field, the state) it belongs to."""
    field: str
    value: float
    role: str
    output: str | None = None
    order: int | None = None


@dataclass(frozen=True)
class Interface:
    """Array layouts and params struct of the generated function (shared with the manifest)."""
    states: tuple[str, ...]
    inputs: tuple[tuple[str, float | None, float | None], ...]
    ref: tuple[tuple[str, int], ...]
    dist: tuple[tuple[str, int], ...]
    params: tuple[Param, ...]
    #: per input, the value while the decoupling matrix is singular (None: the fallback)
    on_singular: tuple[float | None, ...] = ()

    @staticmethod
    def of(law: ControlLaw) -> "Interface":
        m = law.model
        params = tuple(Param(p.name, p.value, "model") for p in m.parameters)
        params += tuple(Param(str(g.sym), g.value, "gain", g.output, g.order) for g in law.gains)
        params += tuple(Param(str(g.sym), g.value, "step_gain", g.output, g.order) for g in law.step_gains)
        params += tuple(Param(str(g.sym), g.value, "scheduled_gain", g.output, g.order)
                        for corner in law.schedule_gains for g in corner)
        params += tuple(Param(str(f.sym), 0.0, "uncertainty", f.state) for f in law.jump_fields)
        design = estimator_of(law)
        if design is not None:
            params += tuple(Param(f, v, "estimator") for f, v, _ in design.parameters())
        return Interface(tuple(s.name for s in m.states),
                         tuple((u.name, u.min, u.max) for u in m.inputs),
                         tuple((s.signal, s.order) for s in law.references),
                         tuple((s.signal, s.order) for s in law.disturbances), params,
                         tuple(u.on_singular for u in m.inputs))
