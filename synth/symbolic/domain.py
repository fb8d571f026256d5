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
leaves +-700 (where double precision over- or underflows); a failing
candidate has the variables of its failing expressions drawn again, up to
_REPAIRS times.  If too few candidates survive, the analysis says which
declaration would help.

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
#: times a failing candidate's implicated variables are drawn again
_REPAIRS = 12


def _anchors(model, v) -> list[float]:
    values = [] if v.nominal is None else [v.nominal]
    values += [s.initial_state[v.name] for s in model.scenarios if v.name in s.initial_state]
    return [a for a in values if (v.min is None or a >= v.min) and (v.max is None or a <= v.max)]


def _anchored(v, anchors: Sequence[float]) -> tuple[float, float]:
    """Rule 2's interval: the anchors' hull widened by the spread, clipped to a declared bound."""
    a, b = min(anchors), max(anchors)
    spread = max(0.5 * max(abs(a), abs(b)), b - a) or 1.0
    a, b = a - spread, b + spread
    return (a if v.min is None else max(a, v.min)), (b if v.max is None else min(b, v.max))


def _draw(v, anchors: Sequence[float], rng: np.random.Generator, n: int, typical: bool = False) -> np.ndarray:
    lo, hi = v.min, v.max
    if lo is not None and hi is not None and not (typical and anchors):
        return rng.uniform(lo, hi, n)
    if anchors:
        return rng.uniform(*_anchored(v, anchors), n)
    if lo is not None or hi is not None:
        bound = lo if lo is not None else hi
        step = max(abs(bound), 1.0) * _pow10(rng.uniform(-3, 3, n))
        return bound + step if lo is not None else bound - step
    return rng.choice([-1.0, 1.0], n) * _pow10(rng.uniform(-2, 3, n))


def _pow10(exponents: np.ndarray) -> np.ndarray:
    """10 ** e, each computed by mpmath and rounded once: NumPy's power takes another path (and other
    last bits) on another CPU, and a sampled point may reach the files (a zero-dynamics operating
    point of a model without scenarios)."""
    import mpmath
    with mpmath.workdps(30):
        return np.array([float(mpmath.power(10, mpmath.mpf(float(e)))) for e in exponents])


#: the magnitude of the references and of `extra` symbols, and a disturbance derivative's multiple
#: of the disturbance's scale, at most (the draws of `sample`)
EXTRA_MAGNITUDE = 100.0
SIGNAL_MULTIPLE = 10.0
#: their decimal logarithms, exact
LOG_EXTRA_MAGNITUDE = 2.0
LOG_SIGNAL_MULTIPLE = 1.0


def box(model, v) -> tuple[float, float]:
    """The interval the sampling domain draws state, input or disturbance `v` from (rules 1-4;
    the log-uniform rules give their hull): what a static analysis of the C takes as its range."""
    anchors = _anchors(model, v)
    if v.min is not None and v.max is not None:
        return v.min, v.max
    if anchors:
        return _anchored(v, anchors)
    if v.min is not None:
        return v.min, v.min + 1e3 * max(abs(v.min), 1.0)
    if v.max is not None:
        return v.max - 1e3 * max(abs(v.max), 1.0), v.max
    return -1e3, 1e3


def signal_magnitude(model, v) -> float:
    """The largest |d^(k)| the sampling domain gives a derivative of disturbance `v`."""
    return SIGNAL_MULTIPLE * _scale(v, _anchors(model, v))


def _scale(v, anchors: Sequence[float]) -> float:
    """A typical magnitude of a variable (for the derivatives of a disturbance)."""
    known = [abs(x) for x in list(anchors) + [v.min, v.max] if x is not None]
    return max(known) if known and max(known) > 0 else 1.0


def _variables_of(exprs, defs) -> list[set]:
    """The base symbols each expression depends on, through the definitions (iteratively)."""
    memo: dict = {}

    def deps(sym):
        stack, order = [sym], []
        while stack:
            cur = stack.pop()
            if cur in memo or cur in order:
                continue
            order.append(cur)
            stack.extend(s for s in defs[cur].free_symbols if s in defs and s not in memo)
        for cur in reversed(order):
            out = set()
            for s in defs[cur].free_symbols:
                out |= memo.get(s, set()) if s in defs else {s}
            memo[cur] = out
        return memo[sym]

    result = []
    for e in exprs:
        out = set()
        for s in e.free_symbols:
            out |= deps(s) if s in defs else {s}
        result.append(out)
    return result


def sample(model, extra: Sequence[sympy.Symbol] = (), definitions=None, checks=(), count: int = COUNT,
           seed: int = 1, signals=None, typical: bool = False) -> dict[sympy.Symbol, np.ndarray]:
    """`count` points (arrays per symbol) in the plant's domain where the model evaluates finitely.

    `typical`: where the plant usually is rather than anywhere it may be: a variable with anchors
    (a nominal value, the scenarios' initial states) is drawn by rule 2 even where it declares
    both bounds (the declared range is what the machine may see, often far wider).

    `signals` maps a disturbance name to its derivative symbols (sampled at the
    disturbance's magnitude); `extra` symbols get a random sign and a magnitude
    log-uniform in [1e-2, 1e2].  `checks` are further expressions (besides the
    model's definitions and dynamics) that must be finite at a kept point.

    A candidate that fails is repaired rather than dropped: only the variables
    of the expressions that are not finite there are drawn again (with 32
    velocities each in its own exp(-v/c), whole points almost never pass).
    """
    rng = np.random.default_rng(seed)
    defs = {d.sym: d.expr for d in model.definitions} if definitions is None else dict(definitions)
    must_be_finite = list(defs.values()) + list(model.dynamics) + list(checks)
    kept: dict[sympy.Symbol, list] = {}
    total = 0
    drawers = {}
    for v in model.states + model.inputs + model.disturbances:
        anchors = _anchors(model, v)
        drawers[v.sym] = lambda n, v=v, anchors=anchors: _draw(v, anchors, rng, n, typical)
        for sym in (signals or {}).get(v.name, ()):
            drawers[sym] = lambda n, scale=_scale(v, anchors): rng.choice([-1.0, 1.0], n) * scale * \
                _pow10(rng.uniform(-2, LOG_SIGNAL_MULTIPLE, n))
    for s in extra:
        drawers.setdefault(s, lambda n: rng.choice([-1.0, 1.0], n) * _pow10(rng.uniform(-2, LOG_EXTRA_MAGNITUDE, n)))
    variables = [vs & drawers.keys() for vs in _variables_of(must_be_finite, defs)]
    for _ in range(_ROUNDS // 2):
        batch: dict[sympy.Symbol, np.ndarray] = {p.sym: np.full(_CANDIDATES, p.value) for p in model.parameters}
        batch.update({sym: draw(_CANDIDATES) for sym, draw in drawers.items()})
        for _ in range(_REPAIRS):
            pts = Points(defs, batch)
            bad = np.zeros(_CANDIDATES, dtype=bool)
            implicated = {}
            for expr, syms in zip(must_be_finite, variables):
                # overflow is attributed to the first expression that evaluates it (memoized after)
                pts.overflow = np.zeros(_CANDIDATES, dtype=bool)
                fails = ~np.isfinite(pts.value(expr)) | pts.overflow
                if fails.any():
                    bad |= fails
                    for sym in syms:
                        implicated[sym] = implicated.get(sym, False) | fails
            if not bad.any():
                break
            for sym, where in implicated.items():
                batch[sym] = np.where(where, drawers[sym](_CANDIDATES), batch[sym])
        ok = ~bad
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
