"""Signals of time as the model file writes them: t, and an expression with its derivatives.

The scenario's references and disturbances are expressions of `t`; the estimator's
design (which scales its noise by them) and the simulation (which feeds them) both
evaluate them here, below either.

Example:
    >>> import sympy
    >>> fns = derivative_functions(sympy.sin(2 * T_SYM), 1)
    >>> [round(float(f(0.0)), 6) for f in fns]
    [0.0, 2.0]
"""
from __future__ import annotations

import numpy as np
import sympy

from synth.model.expressions import symbol

T_SYM = symbol("t")


def derivative_functions(expr: sympy.Expr, order: int):
    """NumPy callables of t for expr and its derivatives up to `order`."""
    out = []
    current = expr
    for _ in range(order + 1):
        fn = sympy.lambdify(T_SYM, current, modules="numpy")
        out.append(lambda t, fn=fn: np.broadcast_to(np.asarray(fn(t), dtype=float), np.shape(t)).copy())
        current = sympy.diff(current, T_SYM)
    return out
