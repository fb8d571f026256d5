"""Numeric spot checks of symbolic results at random points of the state space.

Some questions ("is this Lie derivative identically zero?", "is the decoupling
matrix singular everywhere?") are answered reliably by evaluating at random
points inside the declared bounds, with the parameter values of the model:
cheaper than `simplify` and immune to SymPy failing to find a cancellation.

Example:
    >>> from synth.model.expressions import symbol
    >>> import sympy
    >>> x = symbol("x")
    >>> is_identically_zero(sympy.sin(x)**2 + sympy.cos(x)**2 - 1, [], [{x: 0.3}, {x: 1.1}])
    True
"""
from __future__ import annotations

import math
import random
from typing import Mapping, Sequence

import sympy


def random_points(model, extra: Sequence[sympy.Symbol], count: int = 6,
                  seed: int = 1) -> list[dict[sympy.Symbol, float]]:
    """Points with states inside their bounds, parameters at their values.

    Unbounded coordinates and `extra` symbols (signals, references) are drawn
    from a range around the declared bound or [-1, 1].
    """
    rng = random.Random(seed)
    points = []
    for _ in range(count):
        point = {p.sym: p.value for p in model.parameters}
        for v in model.states + model.inputs + model.disturbances:
            lo = v.min if v.min is not None else (v.max - 2.0 if v.max is not None else -1.0)
            hi = v.max if v.max is not None else lo + 2.0
            point[v.sym] = rng.uniform(lo, hi)
        for s in extra:
            point.setdefault(s, rng.uniform(-1.0, 1.0))
        points.append(point)
    return points


def evaluate(expr: sympy.Expr, definitions: Sequence[tuple[sympy.Symbol, sympy.Expr]],
             point: Mapping[sympy.Symbol, float]) -> float:
    """Numeric value of `expr` at `point`, definitions evaluated in order (nan if undefined)."""
    values: dict[sympy.Basic, sympy.Basic] = {k: sympy.Float(v) for k, v in point.items()}
    needed = set(expr.free_symbols)
    for sym, value in reversed(definitions):
        if sym in needed:
            needed |= value.free_symbols
    for sym, value in definitions:
        if sym in needed:
            values[sym] = value.xreplace(values).evalf()
    result = complex(expr.xreplace(values).evalf())
    return result.real if abs(result.imag) <= 1e-12 * max(1.0, abs(result.real)) else math.nan


def is_identically_zero(expr: sympy.Expr, definitions, points) -> bool:
    """True when `expr` is 0 symbolically or at every one of `points` (relative to its terms)."""
    if expr == 0:
        return True
    terms = sympy.Add.make_args(sympy.expand(expr, deep=False))
    for point in points:
        value = evaluate(expr, definitions, point)
        scale = sum(abs(evaluate(t, definitions, point)) for t in terms)
        if math.isnan(value) or abs(value) > 1e-9 * max(scale, 1e-300):
            return False
    return True
