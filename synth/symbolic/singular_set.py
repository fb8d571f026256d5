"""The singular set of a decoupling matrix as a reader can use it: det A = 0, factored.

det A's numerator is factored (when its expansion stays small, so the report never
waits on SymPy), and a factor is dropped when it cannot vanish: a constant, a factor SymPy knows to be
nonzero (exp(...)), or one whose range, bounded by interval arithmetic over all real
values of the variables (the parameters at their values), excludes 0 -- such as a
square of a positive sum, or 1 - a cos(th) with |a| < 1. A factor kept is marked when
the same bound over the declared ranges excludes 0 (the set lies outside them). What
is left is printed in the user's names, with the variables the set depends on.

Example:
    >>> from synth.model.expressions import symbol
    >>> th, w, a = symbol("th"), symbol("w"), symbol("a")
    >>> det = a * sympy.cos(th) * (1 + w**2) / (a**2 * sympy.cos(th)**2 - 1)
    >>> singular_factors(det, {a: 0.2}, {th: (-2.0, 2.0)})
    ((cos(th), True),)
    >>> singular_factors(det, {a: 0.2}, {th: (-1.0, 1.0)})   # cos(th) = 0 lies outside the range
    ((cos(th), False),)
"""
from __future__ import annotations

import math
from typing import Callable, Mapping

import sympy
from sympy.calculus.accumulationbounds import AccumBounds

#: det A's numerator is factored only when its expansion has at most this many terms
EXPAND_LIMIT = 4000
#: factors larger than this (count_ops) are not trig-simplified
TRIGSIMP_LIMIT = 50


def expanded_terms(expr: sympy.Expr) -> float:
    """An upper bound of the number of terms of expand(expr), found without expanding."""
    if expr.is_Add:
        return sum(expanded_terms(a) for a in expr.args)
    if expr.is_Mul:
        return math.prod(expanded_terms(a) for a in expr.args)
    if expr.is_Pow and expr.exp.is_Integer and expr.exp > 0:
        base = expanded_terms(expr.base)
        n = int(expr.exp)
        return math.comb(int(min(base, 1e6)) + n - 1, n) if base < 1e6 else math.inf
    return 1


def interval_of(expr: sympy.Expr, ranges: Mapping[sympy.Symbol, tuple[float | None, float | None]]):
    """The range of expr over the box, or None where interval arithmetic gives up."""
    box = {}
    for sym in expr.free_symbols:
        lo, hi = ranges.get(sym, (None, None))
        box[sym] = AccumBounds(-sympy.oo if lo is None else lo, sympy.oo if hi is None else hi)
    try:
        value = expr.xreplace(box) if box else expr
        value = value.doit() if isinstance(value, sympy.Basic) else value
    except (TypeError, ValueError, ArithmeticError, NotImplementedError, AttributeError, RecursionError):
        return None
    if isinstance(value, AccumBounds):
        return value.min, value.max
    if value.is_number and value.is_real:
        return value, value
    return None


def never_zero(expr: sympy.Expr, values: Mapping, ranges: Mapping) -> bool:
    """True when expr (parameters at `values`) provably has no zero on the box `ranges`."""
    fixed = expr.xreplace(dict(values))
    if fixed.is_nonzero or fixed.is_positive or fixed.is_negative:
        return True
    if not fixed.free_symbols:
        return bool(fixed.is_number and fixed != 0 and fixed.is_finite)
    bounds = interval_of(fixed, ranges)
    if bounds is None:
        return False
    lo, hi = bounds
    return bool((lo.is_extended_real and lo > 0) or (hi.is_extended_real and hi < 0))


#: a trig argument with a numeric factor beyond this is not trig-simplified: SymPy's futrig writes
#: sin(128 x) out by multiple-angle formulas (minutes for one small determinant)
TRIG_MULTIPLE_LIMIT = 4


def _trigsimp(expr: sympy.Expr) -> sympy.Expr:
    for f in expr.atoms(sympy.sin, sympy.cos, sympy.tan):
        for term in sympy.Add.make_args(f.args[0]):
            coeff = term.as_coeff_Mul()[0]
            if coeff.is_Number and abs(coeff) > TRIG_MULTIPLE_LIMIT:
                return expr
    try:
        return sympy.trigsimp(expr)
    except (TypeError, ValueError, sympy.PolynomialError):   # SymPy's own failures: keep expr
        return expr


def singular_factors(det: sympy.Expr, values: Mapping, ranges: Mapping,
                     inline: Callable[[sympy.Expr], sympy.Expr] = lambda e: e) -> tuple[tuple[sympy.Expr, bool], ...]:
    """The factors of det's numerator that can vanish for some real values, simplified, each
    with whether it can vanish inside the box too.

    `values` gives the parameters' values; `ranges` (symbol -> (min, max), None for no bound)
    the declared domain; `inline` writes definitions out so that a factor is judged on the
    variables.
    """
    numerator = sympy.fraction(sympy.together(det))[0]
    if numerator.has(sympy.sin, sympy.cos, sympy.tan) and sympy.count_ops(numerator) <= TRIGSIMP_LIMIT:
        numerator = _trigsimp(numerator)
    if expanded_terms(numerator) <= EXPAND_LIMIT:
        try:
            numerator = sympy.factor(numerator)
        except (TypeError, ValueError, sympy.PolynomialError, NotImplementedError):
            numerator = sympy.factor_terms(numerator)
    else:
        numerator = sympy.factor_terms(numerator)
    out = []
    for f in sympy.Mul.make_args(numerator):
        if f.is_Pow and f.exp.is_positive:
            f = f.base
        if f.has(sympy.sin, sympy.cos, sympy.tan) and sympy.count_ops(f) <= TRIGSIMP_LIMIT:
            f = _trigsimp(f)
        full = inline(f)
        if not (full.free_symbols - set(values)) or never_zero(full, values, {}):
            continue
        if all(f != g and -f != g for g, _ in out):
            out.append((f, not never_zero(full, values, ranges)))
    return tuple(out)
