"""Where the plant lives: the sampling domain of the analysis's numeric checks.

Numeric checks ("is this coefficient identically zero?", "is det A singular
everywhere?") are made at points where the plant can actually be, per
variable (state, input, disturbance), in this order of preference:

1. `min` and `max` both declared: uniform in [min, max];
2. a `nominal` value and/or the scenarios' initial states (states only): a
   range around them, of half their largest magnitude on each side (or their
   spread, if larger), clipped to a declared bound;
3. one bound only: the bound plus (or minus) a magnitude log-uniform in
   [1e-3, 1e3] times max(|bound|, 1);
4. nothing: a random sign times a magnitude log-uniform in [1e-2, 1e3].

Parameters take their values.  A candidate point is kept only where every
definition and every state equation is finite and no exp/sinh/cosh argument
leaves +-700 (where double precision over- or underflows); if too few
candidates survive, the analysis says which declaration would help.

Example:
    >>> from synth.model.model import Model
    >>> from synth.model.expressions import symbol
    >>> T, u = symbol("T"), symbol("u")
    >>> m = Model.build("arrhenius", states={"T": -symbol("k") * sympy.exp(-8750 / T) + u},
    ...                 inputs=["u"], outputs={"y": T}, parameters={"k": 1e10})
    >>> points = sample(m, [])
    >>> bool((np.abs(points[T]) > 8750 / 700).all())
    True
"""
from __future__ import annotations

from typing import Sequence

import numpy as np
import sympy

from synth.errors import AnalysisError
from synth.symbolic.numeric import Points

#: valid points the checks use
COUNT = 8
_CANDIDATES = 64
_ROUNDS = 6


def _anchors(model, v) -> list[float]:
    values = [] if v.nominal is None else [v.nominal]
    values += [s.initial_state[v.name] for s in model.scenarios if v.name in s.initial_state]
    return [a for a in values if (v.min is None or a >= v.min) and (v.max is None or a <= v.max)]


def _draw(v, anchors: Sequence[float], rng: np.random.Generator, n: int) -> np.ndarray:
    lo, hi = v.min, v.max
    if lo is not None and hi is not None:
        return rng.uniform(lo, hi, n)
    if anchors:
        a, b = min(anchors), max(anchors)
        spread = max(0.5 * max(abs(a), abs(b)), b - a) or 1.0
        a, b = a - spread, b + spread
        if lo is not None:
            a = max(a, lo)
        if hi is not None:
            b = min(b, hi)
        return rng.uniform(a, b, n)
    if lo is not None or hi is not None:
        bound = lo if lo is not None else hi
        step = max(abs(bound), 1.0) * 10.0 ** rng.uniform(-3, 3, n)
        return bound + step if lo is not None else bound - step
    return rng.choice([-1.0, 1.0], n) * 10.0 ** rng.uniform(-2, 3, n)


def _scale(v, anchors: Sequence[float]) -> float:
    """A typical magnitude of a variable (for the derivatives of a disturbance)."""
    known = [abs(x) for x in list(anchors) + [v.min, v.max] if x is not None]
    return max(known) if known and max(known) > 0 else 1.0


def sample(model, extra: Sequence[sympy.Symbol] = (), definitions=None, checks=(), count: int = COUNT,
           seed: int = 1, signals=None) -> dict[sympy.Symbol, np.ndarray]:
    """`count` points (arrays per symbol) in the plant's domain where the model evaluates finitely.

    `signals` maps a disturbance name to its derivative symbols (sampled at the
    disturbance's magnitude); `extra` symbols get a random sign and a magnitude
    log-uniform in [1e-2, 1e2].  `checks` are further expressions (besides the
    model's definitions and dynamics) that must be finite at a kept point.
    """
    rng = np.random.default_rng(seed)
    defs = {d.sym: d.expr for d in model.definitions} if definitions is None else dict(definitions)
    must_be_finite = list(defs.values()) + list(model.dynamics) + list(checks)
    kept: dict[sympy.Symbol, list] = {}
    total = 0
    for _ in range(_ROUNDS):
        batch: dict[sympy.Symbol, np.ndarray] = {p.sym: np.full(_CANDIDATES, p.value) for p in model.parameters}
        for v in model.states + model.inputs + model.disturbances:
            anchors = _anchors(model, v)
            batch[v.sym] = _draw(v, anchors, rng, _CANDIDATES)
            for sym in (signals or {}).get(v.name, ()):
                batch[sym] = rng.choice([-1.0, 1.0], _CANDIDATES) * _scale(v, anchors) * \
                    10.0 ** rng.uniform(-2, 1, _CANDIDATES)
        for s in extra:
            if s not in batch:
                batch[s] = rng.choice([-1.0, 1.0], _CANDIDATES) * 10.0 ** rng.uniform(-2, 2, _CANDIDATES)
        pts = Points(defs, batch)
        ok = np.ones(_CANDIDATES, dtype=bool)
        for expr in must_be_finite:
            ok &= np.isfinite(pts.value(expr))
        ok &= ~pts.overflow
        for sym, values in batch.items():
            kept.setdefault(sym, []).extend(values[ok].tolist())
        total += int(ok.sum())
        if total >= count:
            break
    if total < 2:
        loose = [v.name for v in model.states if v.min is None or v.max is None]
        hint = f"; declare min/max or nominal for {', '.join(loose)}" if loose else ""
        raise AnalysisError("the model is not finite (NaN, Inf or exp overflow) at any point the "
                            f"numeric checks sampled{hint}", **model.where("states"))
    return {sym: np.array(values[:count]) for sym, values in kept.items()}
