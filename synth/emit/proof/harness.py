"""Eva harness emitter: ControlLaw -> {"proof/<name>_eva.c", "proof/eva_prelude.h"} (pure).

The harness puts every input of the generated functions in a box and calls them once, so that
Frama-C's Eva analyses them on all the box's values at once (`synth.proof` runs it).  The box
is the model's: each state and disturbance in its declared range or, where none is declared,
in the interval the analysis' sampling domain draws it from (`symbolic.domain.box`); an
output's reference of order 0 in the range of the state it is (else the domain's magnitude of
a free variable), its derivatives and the disturbances' within the domain's magnitudes; a
measurement in the interval of its expression over the states' and disturbances' boxes.  The
parameters take their default values (in `synth_eva_control_any`, any double).  The prelude
gives the <math.h> functions Frama-C's libc leaves unspecified a sound specification.

Example:
    >>> from synth import analyze, derive_law, load_model
    >>> files = emit_proof_harness(derive_law(analyze(load_model("tests/models/pendulum.yaml"))))
    >>> sorted(files)
    ['proof/eva_prelude.h', 'proof/pendulum_eva.c']
"""
from __future__ import annotations

import math

import sympy

from synth.emit.c.estimator import COUNT_MEMBERS, FINITE_MEMBERS
from synth.emit.c.printer import real_literal
from synth.emit.templating import render
from synth.symbolic.domain import EXTRA_MAGNITUDE, box, signal_magnitude
from synth.symbolic.estimator import estimator_of
from synth.symbolic.law import ControlLaw
from synth.symbolic.singular_set import interval_of

#: the folder of the harness inside a build directory
FOLDER = "proof"
#: the harness's entry points: (name, run with non-finite values allowed)
ENTRIES = (("synth_eva_control", False), ("synth_eva_control_any", True))
STEP_ENTRY = "synth_eva_step"
#: the step's entry points on any double: (name, run with non-finite values allowed)
STEP_ANY_ENTRIES = (("synth_eva_init_any", True), ("synth_eva_step_any", True))


def harness_box(law: ControlLaw, real: str = "double") -> list[dict]:
    """Every interval the harness draws an input from (_control's, then _step's readings and
    references): where, index, name, lo, hi (C literals) and why ("declared" where the model
    declares it, else where it comes from)."""
    boxes, lit = variable_boxes(law), (lambda v: real_literal(v, real))
    ranges = _control_ranges(law, boxes, lit)
    step = _step(law, boxes, lit, real)
    return ranges + ([dict(r, where="step " + r["where"]) for r in step["ranges"]] if step else [])


def _control_ranges(law: ControlLaw, boxes, lit) -> list[dict]:
    m = law.model
    ranges = [_range("x", k, s.name, boxes[s.sym], boxes.why[s.sym], lit) for k, s in enumerate(m.states)]
    ranges += [_range("ref", k, f"{sig.signal}^({sig.order})" if sig.order else sig.signal,
                      *reference_box(law, sig.signal, sig.order), lit)
               for k, sig in enumerate(law.references)]
    dists = {d.name: d for d in m.disturbances}
    ranges += [_range("dist", k, f"{sig.signal}^({sig.order})" if sig.order else sig.signal,
                      _disturbance_box(m, boxes, sig.signal, sig.order),
                      boxes.why[dists[sig.signal].sym] if sig.order == 0
                      else "the sampling domain's magnitude of a derivative", lit)
               for k, sig in enumerate(law.disturbances)]
    return ranges


def emit_proof_harness(law: ControlLaw, real: str = "double") -> dict[str, str]:
    """The harness and prelude for the C of `law` in `real` ("double" or "float")."""
    m = law.model
    lit = lambda v: real_literal(v, real)  # noqa: E731
    boxes = variable_boxes(law)
    ranges = _control_ranges(law, boxes, lit)
    context = {"name": m.name, "NAME": m.name.upper(), "real_t": f"{m.name}_real_t", "ranges": ranges,
               "interval": "float" if real == "float" else "double", "zero": lit(0.0),
               "nx": len(m.states), "nu": len(m.inputs), "nref": max(len(law.references), 1),
               "ndist": max(len(law.disturbances), 1), "has_ref": bool(law.references),
               "has_dist": bool(law.disturbances), "step": _step(law, boxes, lit, real)}
    types = [{"real": "float" if real == "float" else "double", "suffix": "f" if real == "float" else "",
              "interval": "float" if real == "float" else "double", "zero": lit(0.0), "one": lit(1.0),
              "two": lit(2.0), "max": "FLT_MAX" if real == "float" else "DBL_MAX"}]
    return {f"{FOLDER}/eva_prelude.h": render("proof/eva_prelude.h.j2", types=types),
            f"{FOLDER}/{m.name}_eva.c": render("proof/eva_harness.c.j2", **context)}


class _Boxes(dict):
    """symbol -> (lo, hi), with `why` saying where each came from."""

    def __init__(self):
        super().__init__()
        self.why: dict = {}


def variable_boxes(law: ControlLaw) -> _Boxes:
    """Each state's and disturbance's interval, and why it is that one."""
    m = law.model
    out = _Boxes()
    for v in m.states + m.disturbances:
        out[v.sym] = box(m, v)
        out.why[v.sym] = "declared" if v.min is not None and v.max is not None else "the sampling domain"
    return out


def reference_box(law: ControlLaw, output: str, order: int) -> tuple[tuple[float, float], str]:
    """An output's reference (order 0): the range of the state the output is, else the sampling
    domain's magnitude of a free variable; its derivatives: that magnitude. With why."""
    m = law.model
    expr = next(o.expr for o in m.outputs if o.name == output)
    if order == 0 and expr in set(m.state_syms):
        return box(m, m.states[list(m.state_syms).index(expr)]), f"the range of {expr}"
    return (-EXTRA_MAGNITUDE, EXTRA_MAGNITUDE), "the sampling domain's magnitude of a free variable"


def _disturbance_box(m, boxes: _Boxes, name: str, order: int) -> tuple[float, float]:
    d = next(d for d in m.disturbances if d.name == name)
    if order == 0:
        return boxes[d.sym]
    a = signal_magnitude(m, d)
    return -a, a


def _range(where: str, index: int, name: str, bounds, why: str, lit) -> dict:
    lo, hi = (float(b) for b in bounds)
    return {"where": where, "index": index, "name": name, "lo": lit(lo), "hi": lit(hi), "why": why}


#: a reading whose expression is unbounded over the boxes (1/x1 with 0 in x1's range) is any
#: number up to this size (Frama_C_*_interval takes finite bounds)
UNBOUNDED = {"double": 1e300, "float": 1e38}


def _step(law: ControlLaw, boxes: _Boxes, lit, real: str) -> dict | None:
    design = estimator_of(law)
    if design is None:
        return None
    ranges = []
    for i, mm in enumerate(design.measurements):
        bounds = interval_of(mm.expr, dict(boxes)) or (-sympy.oo, sympy.oo)
        lo, hi = (float(b) if b.is_finite else math.copysign(UNBOUNDED[real], float(b)) for b in bounds)
        why = f"{sympy.sstr(mm.expr)} over the boxes" + ("" if all(b.is_finite for b in bounds) else ", unbounded")
        ranges.append(_range("meas", i, mm.name, (lo, hi), why, lit))
    if design.reference_filters:
        for k, rf in enumerate(design.reference_filters):
            ranges.append(_range("ref", k, f"{rf.output} (setpoint)", *reference_box(law, rf.output, 0), lit))
        nref = len(design.reference_filters)
    else:
        for k, sig in enumerate(law.references):
            ranges.append(_range("ref", k, f"{sig.signal}^({sig.order})" if sig.order else sig.signal,
                                 *reference_box(law, sig.signal, sig.order), lit))
        nref = len(law.references)
    return {"ranges": ranges, "nm": len(design.measurements), "nref": max(nref, 1),
            "nref_declared": nref > 0, "raw": bool(design.reference_filters),
            "invariant": _invariant_state(design, real)}


def _invariant_state(design, real: str) -> dict:
    """What synth_eva_step_any puts in the state: each member the invariant bounds anywhere in its
    bounds (P symmetric), the others any double."""
    from synth.emit.c.estimator import NEVER_SEEN, VARIANCE_BOUNDS, reach_bound, real_max, state_layout, z_bounds
    lit = lambda v: real_literal(v, real)  # noqa: E731
    big = real_max(real)
    layout = state_layout(design)
    members = [(m, size, "-" + big, big) for m, size, _ in layout if m in FINITE_MEMBERS]
    members += [(m, size, lit(0.0), lit(NEVER_SEEN)) for m, size, _ in layout if m in COUNT_MEMBERS]
    members += [(m, size, lit(0.0), lit(reach_bound(design)))
                for m, size, _ in layout if m == "reach"]
    z = [("-" + big if lo is None else lit(lo), big if hi is None else lit(hi)) for lo, hi in z_bounds(design)]
    low, high = VARIANCE_BOUNDS[real]
    return {"ekf": design.kind == "ekf", "z": z if design.kind == "ekf" else [], "var_min": lit(low),
            "var_max": lit(high), "members": members}
