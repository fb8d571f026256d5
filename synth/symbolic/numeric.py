"""Numeric evaluation of SymPy expressions at many points at once, with a rounding scale.

`Points` evaluates expressions (and the definitions they use, by name) with
NumPy over a batch of points, in double precision as the generated C does.
Alongside each value it carries a *scale*: a first-order bound of the sizes
that rounding errors are relative to (the sum of the magnitudes of the terms
of every sum, propagated through products, powers and functions).  A value
that is tiny against its scale is zero up to rounding: 2e-16 of a sum of O(1)
terms is 0, whereas 1e-30 of terms of size 1e-30 is not.

Example:
    >>> import sympy
    >>> from synth.model.expressions import symbol
    >>> x = symbol("x")
    >>> pts = Points({}, {x: np.array([0.3, 1.1])})
    >>> vanishes(*pts.evaluate(sympy.sin(x)**2 + sympy.cos(x)**2 - 1))
    True
    >>> vanishes(*pts.evaluate(1e-30 * x))
    False
"""
from __future__ import annotations

from typing import Mapping

import numpy as np
import sympy
from sympy.core.relational import Relational

from synth.symbolic.special_functions import erfc_
from synth.symbolic.sign_facts import SqrtNear

#: |argument| of exp/sinh/cosh beyond which double precision over- or underflows
EXP_LIMIT = 700.0
#: relative size below which a value counts as zero against its scale (45000 units of rounding)
ZERO_RTOL = 1e-11

Value = tuple[np.ndarray, np.ndarray]


class Points:
    """Values (and scales) of expressions at a fixed batch of points; memoized.

    `definitions` maps a symbol to its expression (evaluated on first use);
    `base` maps every other symbol to an array of values, one per point.
    `overflow` marks points where an exp/sinh/cosh argument left +-EXP_LIMIT.
    """

    def __init__(self, definitions: Mapping[sympy.Symbol, sympy.Basic],
                 base: Mapping[sympy.Symbol, np.ndarray]):
        self.definitions = definitions
        self.n = len(next(iter(base.values()))) if base else 1
        self.memo: dict[sympy.Basic, Value] = {
            s: (np.asarray(v, dtype=float), np.abs(np.asarray(v, dtype=float))) for s, v in base.items()}
        self.overflow = np.zeros(self.n, dtype=bool)

    def value(self, expr: sympy.Basic) -> np.ndarray:
        return self.evaluate(expr)[0]

    def evaluate(self, expr: sympy.Basic) -> Value:
        """(value, scale) arrays of `expr` at every point (NaN where undefined)."""
        hit = self.memo.get(expr)
        if hit is None:
            with np.errstate(all="ignore"):
                hit = self._eval(expr)
            hit = (np.broadcast_to(hit[0], (self.n,)), np.broadcast_to(hit[1], (self.n,)))
            self.memo[expr] = hit
        return hit

    def condition(self, cond: sympy.Basic) -> np.ndarray:
        """Boolean array of a condition (comparisons with NaN are false, as in C)."""
        if cond is sympy.true or cond == sympy.true:
            return np.ones(self.n, dtype=bool)
        if cond is sympy.false or cond == sympy.false:
            return np.zeros(self.n, dtype=bool)
        if isinstance(cond, Relational):
            a, b = self.value(cond.lhs), self.value(cond.rhs)
            with np.errstate(invalid="ignore"):
                return {">=": np.greater_equal, ">": np.greater, "<=": np.less_equal,
                        "<": np.less}[cond.rel_op](a, b)
        if isinstance(cond, sympy.And):
            return np.logical_and.reduce([self.condition(a) for a in cond.args])
        if isinstance(cond, sympy.Or):
            return np.logical_or.reduce([self.condition(a) for a in cond.args])
        if isinstance(cond, sympy.Not):
            return ~self.condition(cond.args[0])
        if isinstance(cond, sympy.ITE):
            c = self.condition(cond.args[0])
            return np.where(c, self.condition(cond.args[1]), self.condition(cond.args[2]))
        raise NotImplementedError(f"no numeric condition for {type(cond).__name__}")

    def _eval(self, e: sympy.Basic) -> Value:
        if e.is_Symbol:
            if e in self.definitions:
                return self.evaluate(self.definitions[e])
            raise KeyError(f"no value for symbol {e}")
        if e in (sympy.zoo, sympy.nan):
            return np.float64(np.nan), np.float64(np.nan)
        if e.is_Number or e in (sympy.pi, sympy.E):
            v = float(e)
            return np.float64(v), np.float64(abs(v))
        if e.is_Add:
            parts = [self.evaluate(a) for a in e.args]
            return sum(p[0] for p in parts), sum(p[1] for p in parts)
        if e.is_Mul:
            parts = [self.evaluate(a) for a in e.args]
            v, s = parts[0]
            for pv, ps in parts[1:]:
                v, s = v * pv, s * ps
            return v, s
        if e.is_Pow:
            return self._pow(e)
        if isinstance(e, sympy.Piecewise):
            conds = [self.condition(c) for _, c in e.args]
            vals = []
            taken = np.zeros(self.n, dtype=bool)
            for (v, _), c in zip(e.args, conds):
                # an exp that overflows in a piece not selected at a point does not mark that point
                before = self.overflow.copy()
                vals.append(self.evaluate(v))
                chosen = np.broadcast_to(c, (self.n,)) & ~taken
                self.overflow = before | (self.overflow & chosen)
                taken |= chosen
            value = np.select(conds, [np.broadcast_to(v[0], (self.n,)) for v in vals], np.nan)
            scale = np.select(conds, [np.broadcast_to(v[1], (self.n,)) for v in vals], np.nan)
            return value, scale
        if isinstance(e, sympy.Function):
            return self._function(e)
        raise NotImplementedError(f"no numeric evaluation for {type(e).__name__}")

    def _pow(self, e: sympy.Pow) -> Value:
        b, sb = self.evaluate(e.base)
        if e.exp.is_Number:
            x = float(e.exp)
            v = np.power(b, int(e.exp)) if e.exp.is_Integer else np.power(b, x)
            if x > 0:
                return v, np.power(sb, x)
            return v, np.abs(v) * np.power(sb / np.abs(b), -x)
        x, sx = self.evaluate(e.exp)
        v = np.power(b, x)
        return v, np.abs(v) * (1 + np.abs(np.log(np.abs(b))) * sx + np.abs(x) * sb / np.abs(b))

    def _function(self, e: sympy.Function) -> Value:
        if isinstance(e, SqrtNear):
            (a, sa), tol = self.evaluate(e.args[0]), float(e.args[1])
            v = np.where(a >= -tol, np.sqrt(np.maximum(a, 0.0)), np.nan)
            return v, np.sqrt(np.abs(sa))
        if isinstance(e, sympy.atan2):
            (a, sa), (b, sb) = self.evaluate(e.args[0]), self.evaluate(e.args[1])
            v = np.arctan2(a, b)
            return v, np.abs(v) + (np.abs(b) * sa + np.abs(a) * sb) / (a * a + b * b)
        a, sa = self.evaluate(e.args[0])
        if isinstance(e, (sympy.exp, sympy.sinh, sympy.cosh)):
            self.overflow |= np.broadcast_to(~(np.abs(a) <= EXP_LIMIT), (self.n,))
            v = {sympy.exp: np.exp, sympy.sinh: np.sinh, sympy.cosh: np.cosh}[type(e)](a)
            big = np.exp(a) if isinstance(e, sympy.exp) else np.cosh(a)
            return v, np.abs(big) * (1 + sa)
        table = {
            sympy.sin: (np.sin, lambda a, v: np.ones_like(a)),
            sympy.cos: (np.cos, lambda a, v: np.ones_like(a)),
            sympy.tan: (np.tan, lambda a, v: 1 + v * v),
            sympy.atan: (np.arctan, lambda a, v: 1 / (1 + a * a)),
            sympy.tanh: (np.tanh, lambda a, v: 1 - v * v),
            sympy.log: (np.log, lambda a, v: 1 / np.abs(a)),
            sympy.Abs: (np.abs, lambda a, v: np.ones_like(a)),
            sympy.asin: (np.arcsin, lambda a, v: 1 / np.sqrt(1 - a * a)),
            sympy.acos: (np.arccos, lambda a, v: 1 / np.sqrt(1 - a * a)),
        }
        if isinstance(e, sympy.sign):
            v = np.sign(a)
            return v, np.abs(v)
        if isinstance(e, erfc_):
            from scipy.special import erfc
            v = erfc(a)
            return v, np.abs(v) + 2 / np.sqrt(np.pi) * np.exp(-a * a) * sa
        if type(e) in table:
            fn, slope = table[type(e)]
            v = fn(a)
            return v, np.abs(v) + np.abs(slope(a, v)) * sa
        raise NotImplementedError(f"no numeric evaluation for {type(e).__name__}")


def vanishes(value: np.ndarray, scale: np.ndarray, rtol: float = ZERO_RTOL) -> bool | None:
    """True if zero up to rounding at every point where it is defined; None if defined nowhere."""
    value, scale = np.asarray(value), np.asarray(scale)
    ok = np.isfinite(value) & np.isfinite(scale)
    if not ok.any():
        return None
    return bool(np.all(np.abs(value[ok]) <= rtol * scale[ok]))
