"""The singular set's interval proofs, checked against point evaluation on random expression trees.

`singular_set.interval_of` bounds an expression over a box by interval arithmetic (SymPy's
AccumBounds) and `never_zero` drops a factor of det A when that bound excludes 0. A wrong bound
would hide a real singularity from the report, so on random trees (not the zoo's shapes) every
value at random points of the box must lie inside the bound, and a factor called never zero must
keep one sign there.
"""
from __future__ import annotations

import numpy as np
import sympy
from hypothesis import given

from synth.errors import ExpressionError
from synth.model.expressions import parse_expression, symbol
from synth.symbolic import singular_set
from synth.symbolic.singular_set import interval_of, never_zero, singular_factors

from helpers import fuzz_settings
from trees import expressions

X, Y = symbol("x"), symbol("y")
BOX = {X: (-2.0, 3.0), Y: (0.5, 4.0)}


def _points(n: int = 400) -> dict:
    rng = np.random.default_rng(7)
    corners = np.array([[a, b] for a in BOX[X] for b in BOX[Y]])
    inner = np.column_stack([rng.uniform(*BOX[X], n), rng.uniform(*BOX[Y], n)])
    grid = np.vstack([corners, inner])
    return {X: grid[:, 0], Y: grid[:, 1]}


POINTS = _points()


def _values(expr) -> np.ndarray:
    fn = sympy.lambdify([X, Y], expr, modules=[{"sign": np.sign, "Abs": np.abs}, "numpy"])
    with np.errstate(all="ignore"):
        out = np.broadcast_to(np.asarray(fn(POINTS[X], POINTS[Y]), dtype=complex), POINTS[X].shape)
    real = np.isfinite(out) & (np.abs(out.imag) <= 1e-12 * np.maximum(np.abs(out.real), 1.0))
    return out.real[real]


@fuzz_settings(150)
@given(expressions(("x", "y"), max_leaves=8))
def test_interval_bounds_enclose_every_value_and_never_zero_keeps_its_sign(text):
    try:
        expr = parse_expression(text, {"x": X, "y": Y})
    except ExpressionError:          # a tree the parser refuses (1/0): no model has it
        return
    if not isinstance(expr, sympy.Expr):
        return
    bounds = interval_of(expr, BOX)
    values = _values(expr)
    if bounds is not None and values.size:
        lo, hi = (float(b) if b.is_finite else float(b.evalf()) for b in bounds)
        slack = 1e-9 * max(1.0, abs(lo) if np.isfinite(lo) else 0.0, abs(hi) if np.isfinite(hi) else 0.0)
        assert values.min() >= lo - slack and values.max() <= hi + slack, (text, bounds)
    if never_zero(expr, {}, BOX) and values.size:
        assert (values > 0).all() or (values < 0).all(), text


def test_a_factor_that_vanishes_in_the_box_is_kept_inside():
    det = (X - 1) * (Y ** 2 + 1) * sympy.exp(X) / (X ** 2 + 3)
    assert singular_factors(det, {}, BOX) == ((X - 1, True),)
    outside = singular_factors(det, {}, {X: (2.0, 3.0), Y: (0.5, 4.0)})
    assert outside == ((X - 1, False),)


def test_trig_multiples_are_not_written_out_by_multiple_angle_formulas():
    """sin(128 x^7) in a determinant took SymPy's futrig minutes (found by the random coupled
    plants): such an argument keeps its factor as it is; a small multiple is still simplified."""
    x = sympy.Symbol("x", real=True)
    big = 3 + sympy.sin(128 * x ** 7) * sympy.sin(sympy.sin(10))
    assert singular_set._trigsimp(big) == big
    assert singular_set._trigsimp(sympy.sin(2 * x) ** 2 + sympy.cos(2 * x) ** 2) == 1
