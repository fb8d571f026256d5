"""Deciding on the mathematics whether an expression vanishes identically.

The analysis asks this of input coefficients (relative degree), disturbance
coefficients (disturbance relative degree), decoupling-matrix determinants
(singularity) and second input derivatives (input-affinity).  The decision is
made on the expression with every definition inlined where needed:

1. numerically, at the sampled points of the plant's domain, relative to the
   rounding scale of its terms (`numeric.vanishes`): one point where it is
   clearly nonzero proves it is not identically zero;
2. if it vanishes at every point, symbolically, on the inlined expression with
   every constant exact (together/cancel, then simplify): 0 confirms it;
3. otherwise symbolic and numeric disagree, and the analysis refuses with a
   message that says so (and whether it holds only at the given parameter
   values) instead of guessing.

Example:
    >>> import numpy as np, sympy
    >>> from synth.model.expressions import symbol
    >>> from synth.symbolic.numeric import Points
    >>> a, b, x = symbol("a"), symbol("b"), symbol("x")
    >>> test = ZeroTest(Points({}, {a: np.array([2.0, 2.0]), b: np.array([0.5, 0.5]), x: np.array([1.0, 3.0])}),
    ...                 lambda e: e, {a: 2.0, b: 0.5})
    >>> test(1 / (a - b) + 1 / (b - a), "the coefficient", {}), test(x / (a - b), "the coefficient", {})
    (True, False)
"""
from __future__ import annotations

from typing import Callable, Mapping

import sympy

from synth.errors import AnalysisError
from synth.model.expressions import number
from synth.symbolic.numeric import Points, vanishes

#: expressions larger than this (count_ops) get only the cheap symbolic simplifications ...
SIMPLIFY_LIMIT = 120
#: ... and beyond this none: the answer is then "cannot decide", in bounded time
CANCEL_LIMIT = 3000
#: functions nested deeper than this (sin(sin(sin(...)))) get no simplify either: its trigonometric
#: and factoring passes grow without bound on them, at any size (114 operations took minutes)
NESTING_LIMIT = 4


def nesting(expr: sympy.Basic) -> int:
    """How deeply function applications nest in `expr` (x: 0, sin(x): 1, sin(cos(x)): 2)."""
    if not expr.args:
        return 0
    inner = max(nesting(a) for a in expr.args)
    return inner + 1 if isinstance(expr, sympy.Function) else inner


def exact(expr: sympy.Basic) -> sympy.Basic:
    """`expr` with every Float replaced by the exact decimal it prints as."""
    floats = expr.atoms(sympy.Float)
    return expr.xreplace({f: number(float(f)) for f in floats}) if floats else expr


def symbolically_zero(expr: sympy.Basic) -> bool:
    """True when SymPy can show that `expr` is 0 (False means "not shown", not "nonzero")."""
    if expr == 0:
        return True
    expr = sympy.piecewise_fold(expr)
    if isinstance(expr, sympy.Piecewise):
        return all(symbolically_zero(value) for value, _ in expr.args)
    try:
        size = sympy.count_ops(expr)
        if size > CANCEL_LIMIT:
            return False
        if sympy.cancel(sympy.together(expr)) == 0:
            return True
        return size <= SIMPLIFY_LIMIT and nesting(expr) <= NESTING_LIMIT and sympy.simplify(expr) == 0
    except (sympy.PolynomialError, TypeError, ValueError, RecursionError):
        return False


class ZeroTest:
    """`test(expr, what, where) -> bool`: is `expr` identically zero (see the module doc).

    `inline` maps an expression to the same expression over base symbols only;
    `parameters` are the parameter values (for the "only at these values" case);
    `what` names the expression in messages; `where` locates them.
    """

    def __init__(self, points: Points, inline: Callable[[sympy.Basic], sympy.Basic],
                 parameters: Mapping[sympy.Symbol, float]):
        self.points = points
        self.inline = inline
        self.parameters = {s: number(v) for s, v in parameters.items()}

    def __call__(self, expr: sympy.Basic, what: str, where: Mapping) -> bool:
        if expr == 0:
            return True
        verdict = vanishes(*self.points.evaluate(expr))
        if verdict is False:
            return False
        full = exact(self.inline(expr))
        if symbolically_zero(full):
            return True
        size = sympy.count_ops(full)
        small = size <= SIMPLIFY_LIMIT and nesting(full) <= NESTING_LIMIT
        shown = sympy.sstr(sympy.trigsimp(full) if small and full.has(sympy.sin, sympy.cos) else full)
        shown = shown if len(shown) <= 200 else shown[:197] + "..."
        if verdict is None:
            raise AnalysisError(f"cannot decide whether {what} is zero: it is NaN or infinite at every "
                                f"sampled point ({shown}); declare min/max or nominal values where the "
                                "model is defined", **where)
        if size > CANCEL_LIMIT:
            raise AnalysisError(f"cannot decide whether {what} is identically zero: it vanishes at every "
                                f"sampled point, but it has grown to {size} operations, more than the "
                                f"symbolic test takes ({CANCEL_LIMIT}): simplify the model's expressions "
                                f"({shown})", **where)
        if symbolically_zero(full.xreplace(self.parameters)):
            raise AnalysisError(f"{what} vanishes at the given parameter values but not identically "
                                f"({shown}): the structure of the model depends on its parameters",
                                **where)
        raise AnalysisError(f"cannot decide whether {what} is identically zero: it vanishes at every "
                            f"sampled point, but symbolic simplification leaves {shown}", **where)
