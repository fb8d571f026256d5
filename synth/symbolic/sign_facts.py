"""Sign facts of the law's roots and divisors, proven over the declared ranges, and the form the C
takes from them.

A divisor of the model's equations (a definition it divides by) whose plain form interval
arithmetic cannot show nonzero, but whose form expanded over the definitions before it can, is
written expanded (`divisor_forms`): a mass matrix's determinant d11 d22 - d12^2 with cos(q2) in
each entry is e (a - e) - b^2 cos(q2)^2, which the proof's analysis bounds (it follows a square).

The C guards every root whose argument SymPy cannot see to be non-negative (`synth__sqrt`: a quiet
NaN below zero, the law's fallback).  A model of the field often has a root whose argument is
non-negative for a reason interval arithmetic does not see: the subsonic flow function of an
orifice, sqrt(r^(2/k) - r^((k+1)/k)) on 0 <= r <= 1, is a difference of two numbers in [0, 1].
Here each root of the law's definitions is bounded by interval arithmetic over the box the law runs
in (each state and disturbance in its declared range, the parameters at their values, each
definition's interval from those before it); where the plain form does not show the argument
non-negative, equivalent forms are tried -- a difference of powers of one base with the smaller
power factored out, r^a - r^b = r^a (1 - r^(b - a)) -- and a form that shows it (up to the rounding of
its terms, `tolerance`) replaces it.  The root is then `SqrtNear(form, tol)`: the root of the form
clamped at 0 where rounding took it below (never further than tol: below -tol it is still the quiet
NaN), which an analyser like Frama-C's Eva follows.  Each root the pass could not show is a
`RootFact` with its definition, key and interval, for the messages of `--prove`.

Example:
    >>> import sympy
    >>> from synth.model.expressions import symbol
    >>> r = symbol("r")
    >>> interval(r**sympy.Rational(10, 7) - r**sympy.Rational(12, 7), {r: (0.0, 1.0)})[0] < 0
    True
    >>> lo, hi = interval(factor_powers(r**sympy.Rational(10, 7) - r**sympy.Rational(12, 7), {}), {r: (0.0, 1.0)})
    >>> lo >= 0, hi <= 1
    (True, True)
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import sympy

from synth.model.model import inline_definitions

INF = math.inf
#: the rounding a root's form may leave below zero, relative to the largest magnitude of its terms:
#: 64 units in the last place of float (the law is the same in both precisions), far above what the
#: few operations of a form round by and far below any argument negative in exact arithmetic
ROUNDING = 64 * 2.0 ** -23


class SqrtNear(sympy.Function):
    """sqrt(v) where v >= -tol (v clamped at 0 first), a quiet NaN below: the root of an argument shown
    non-negative in exact arithmetic, which rounding may take a few units below zero.  Printed as
    `synth__sqrt_near(v, tol)` in C, an `if_else` in CasADi, `np.where` in NumPy."""
    nargs = 2

    def _eval_is_real(self):
        return True

    def _eval_is_nonnegative(self):
        return True

    def fdiff(self, argindex=1):
        """d/dv: 1 / (2 SqrtNear(v)) (infinite at 0: the estimator floors it, `_floor_roots`)."""
        if argindex == 1:
            return 1 / (2 * self)
        return sympy.S.Zero

    def _latex(self, printer):
        return r"\sqrt{%s}" % printer._print(self.args[0])


def sqrt_near(v, tol):
    """SqrtNear in NumPy (lambdify's module entry)."""
    import numpy as np
    v = np.asarray(v, dtype=float)
    return np.where(v >= -tol, np.sqrt(np.maximum(v, 0.0)), np.nan)


@dataclass(frozen=True)
class RootFact:
    """A root of the law's definitions: where it is, its argument, the interval found for it and
    whether that shows it non-negative (`form`: the form that did, "" where the plain one did)."""
    definition: str
    key: str
    argument: str
    interval: tuple[float, float]
    proven: bool
    form: str = ""


def _mul(a, b):
    """The product of two intervals (0 times an infinite end counts 0: the set's bound)."""
    def times(x, y):
        return 0.0 if x == 0 or y == 0 else x * y
    products = [times(x, y) for x in a for y in b]
    return (min(products), max(products))


def _pow(base, e: float):
    lo, hi = base
    if float(e).is_integer():
        n = int(e)
        if n >= 0:
            values = [lo ** n, hi ** n] if abs(lo) < INF and abs(hi) < INF else [-INF, INF]
            if n % 2 == 0 and lo <= 0 <= hi:
                values.append(0.0)
            if n % 2 == 0:
                values = [abs(v) for v in values]
            return (min(values), max(values))
        if lo > 0 or hi < 0:
            inv = (1.0 / hi, 1.0 / lo)
            return _pow((min(inv), max(inv)), -n)
        return (-INF, INF)
    if lo < 0:
        return (-INF, INF)          # outside the real domain somewhere: no bound
    values = [lo ** e if not (lo == 0 and e < 0) else INF, hi ** e if hi < INF else (INF if e > 0 else 0.0)]
    return (min(values), max(values))


def _monotone(fn, arg):
    lo, hi = arg
    try:
        return (fn(lo) if lo > -INF else fn(-1e308), fn(hi) if hi < INF else fn(1e308))
    except (OverflowError, ValueError):
        return (-INF, INF)


def interval(expr, env: Mapping[sympy.Symbol, tuple[float, float]]) -> tuple[float, float]:
    """An interval holding every value of `expr` where each symbol lies in its interval of `env`
    (an unknown symbol anywhere), by interval arithmetic on the expression tree."""
    if expr.is_Number:
        v = float(expr)
        return (v, v)
    if expr.is_Symbol:
        return env.get(expr, (-INF, INF))
    if expr is sympy.pi or expr is sympy.E:
        v = float(expr)
        return (v, v)
    if isinstance(expr, sympy.Add):
        lo = hi = 0.0
        for term in expr.args:
            a, b = interval(term, env)
            lo, hi = lo + a, hi + b
        return (lo if not math.isnan(lo) else -INF, hi if not math.isnan(hi) else INF)
    if isinstance(expr, sympy.Mul):
        out = (1.0, 1.0)
        for factor in expr.args:
            out = _mul(out, interval(factor, env))
        return out
    if isinstance(expr, sympy.Pow):
        base = interval(expr.base, env)
        exp = interval(expr.exp, env)
        if exp[0] != exp[1]:
            return (0.0, INF) if base[0] > 0 else (-INF, INF)
        if expr.base is sympy.E:
            return _monotone(math.exp, exp)
        return _pow(base, exp[0])
    if isinstance(expr, SqrtNear):
        lo, hi = interval(expr.args[0], env)
        return (math.sqrt(max(lo, 0.0)), math.sqrt(hi) if hi < INF else INF)
    if isinstance(expr, sympy.exp):
        return _monotone(math.exp, interval(expr.args[0], env))
    if isinstance(expr, sympy.log):
        lo, hi = interval(expr.args[0], env)
        return (-INF, INF) if lo <= 0 else (math.log(lo), math.log(hi) if hi < INF else INF)
    if isinstance(expr, (sympy.tanh, sympy.atan)):
        fn = math.tanh if isinstance(expr, sympy.tanh) else math.atan
        return _monotone(fn, interval(expr.args[0], env))
    if isinstance(expr, (sympy.sin, sympy.cos)):
        return (-1.0, 1.0)
    if isinstance(expr, sympy.Abs):
        lo, hi = interval(expr.args[0], env)
        return (0.0 if lo <= 0 <= hi else min(abs(lo), abs(hi)), max(abs(lo), abs(hi)))
    if isinstance(expr, sympy.sign):
        lo, hi = interval(expr.args[0], env)
        return (-1.0 if lo < 0 else 0.0 if lo == 0 else 1.0, 1.0 if hi > 0 else 0.0 if hi == 0 else -1.0)
    if isinstance(expr, (sympy.Min, sympy.Max)):
        parts = [interval(a, env) for a in expr.args]
        pick = min if isinstance(expr, sympy.Min) else max
        return (pick(p[0] for p in parts), pick(p[1] for p in parts))
    if isinstance(expr, sympy.Piecewise):
        parts = [_clipped(interval(e, env), e, cond, env) for e, cond in expr.args]
        return (min(p[0] for p in parts), max(p[1] for p in parts))
    return (-INF, INF)


def _clipped(found, value, cond, env):
    """A piece's interval narrowed by its own condition where that compares the piece's value with a
    bound (the pieces SymPy writes for Min and Max: (a, a <= b), (b, True))."""
    if not isinstance(cond, sympy.core.relational.Relational):
        return found
    lo, hi = found
    for side, other, flip in ((cond.lhs, cond.rhs, False), (cond.rhs, cond.lhs, True)):
        if side != value:
            continue
        b_lo, b_hi = interval(other, env)
        op = cond.rel_op
        below = op in ("<", "<=") if not flip else op in (">", ">=")
        if below:
            hi = min(hi, b_hi)
        else:
            lo = max(lo, b_lo)
    return (lo, hi) if lo <= hi else found


def _power_of(term, values):
    """(coefficient, base, exponent) of a term c * B**e (B not a number), else None."""
    coeff, factors = term.as_coeff_mul()
    powers = [f for f in factors if isinstance(f, sympy.Pow) and not f.base.is_number]
    if len(powers) != 1:
        return None
    rest = sympy.Mul(*[f for f in factors if f is not powers[0]])
    e = powers[0].exp.xreplace(values)
    if not e.is_number:
        return None
    return coeff * rest, powers[0].base, powers[0].exp, float(e)


def factor_powers(expr, values: Mapping[sympy.Symbol, float]):
    """`expr` with every sum of at least two powers of one base (c_i B**e_i) written as
    B**e_min * sum(c_i B**(e_i - e_min)), e_min the smallest exponent at the parameters' `values`
    (the same value wherever B > 0)."""
    def rewrite(add):
        groups: dict = {}
        others = []
        for term in add.args:
            found = _power_of(term, values)
            if found is None:
                others.append(term)
            else:
                groups.setdefault(found[1], []).append(found)
        out = list(others)
        for base, terms in groups.items():
            if len(terms) < 2:
                out += [c * base ** e for c, _, e, _ in terms]
                continue
            low = min(terms, key=lambda t: t[3])[2]
            inner = sympy.Add(*[c * base ** sympy.simplify(e - low) if sympy.simplify(e - low) != 0 else c
                                for c, _, e, _ in terms])
            out.append(base ** low * inner)
        return sympy.Add(*out)
    return expr.replace(lambda e: isinstance(e, sympy.Add), rewrite)


def _magnitude(expr, env) -> float:
    """The largest magnitude any term of `expr` (an Add's terms, else expr) takes on the box."""
    terms = expr.args if isinstance(expr, sympy.Add) else (expr,)
    out = 0.0
    for t in terms:
        lo, hi = interval(t, env)
        out = max(out, abs(lo), abs(hi))
    return out


#: a divisor's expanded form is tried only up to this many operations (a larger one is left as it is)
DIVISOR_FORM_OPS = 200


def _box(model) -> dict:
    """The box the law runs in: each state, disturbance and input in its declared range (unbounded
    where none is declared), the parameters at their values."""
    env: dict = {p.sym: (p.value, p.value) for p in model.parameters}
    for v in model.states + model.disturbances + model.inputs:
        env[v.sym] = (-INF if v.min is None else v.min, INF if v.max is None else v.max)
    return env


def _divisors(model) -> set:
    """The definitions the model's equations divide by (a negative power of one)."""
    names = {d.sym for d in model.definitions}
    exprs = list(model.dynamics) + [d.expr for d in model.definitions]
    return {e.base for x in exprs for e in x.atoms(sympy.Pow)
            if e.base in names and e.exp.is_number and e.exp < 0}


def divisor_forms(model, definitions):
    """The definitions with each divisor of the model's equations that its plain form cannot show
    nonzero on the box, but its form expanded over the definitions before it can (a mass matrix's
    determinant d11 d22 - d12^2, each entry a function of cos(q2), is e (a - e) - b^2 cos(q2)^2
    expanded: bounded away from 0 where the product of the plain form's intervals is not), written in
    that form (the same value in exact arithmetic, a form the proof's analysis follows).  Returned as
    given where nothing changed."""
    wanted = _divisors(model)
    if not wanted:
        return tuple(definitions)
    env = _box(model)
    values = {p.sym: sympy.Float(p.value) for p in model.parameters}
    inline = None
    out, changed = [], False
    for sym, expr in definitions:
        new = expr
        lo, hi = interval(expr, env)
        if sym in wanted and lo <= 0 <= hi:
            inline = inline_definitions(definitions) if inline is None else inline
            full = inline[sym]
        if sym in wanted and lo <= 0 <= hi and sympy.count_ops(full) <= DIVISOR_FORM_OPS:
            form = sympy.expand(full.xreplace(values))
            f_lo, f_hi = interval(form, env)
            if math.isfinite(f_lo) and math.isfinite(f_hi) and (f_lo > 0 or f_hi < 0) \
                    and sympy.count_ops(form) <= DIVISOR_FORM_OPS:
                new = sympy.expand(full)
        out.append((sym, new))
        changed = changed or new is not expr
        env[sym] = interval(new, env)
    return tuple(out) if changed else tuple(definitions)


def proven_forms(model, definitions):
    """`root_forms` of `divisor_forms`: the definitions in the forms the box shows their roots'
    arguments non-negative and their divisors nonzero in, and the facts of the roots."""
    return root_forms(model, divisor_forms(model, definitions))


def root_forms(model, definitions):
    """(the definitions with each root the box shows non-negative written as `SqrtNear`, the facts of
    every root whose argument may be negative in its plain form).  The box: each state and
    disturbance in its declared range (unbounded where none is declared), the parameters at their
    values.  The definitions come back as given where nothing changed."""
    values = {p.sym: sympy.Float(p.value) for p in model.parameters}
    env = _box(model)
    facts, out, changed = [], [], False
    names = {d.sym: d.name for d in model.definitions}
    for sym, expr in definitions:
        new = expr
        for root in sorted(expr.atoms(sympy.Pow), key=sympy.default_sort_key):
            if root.exp != sympy.S.Half or root.base.is_number or root.base.is_nonnegative:
                continue
            plain = interval(root.base, env)
            if plain[0] >= 0:
                continue
            name = names.get(sym, str(sym))
            key = f"definitions.{name}"
            form = factor_powers(root.base, values)
            found = interval(form, env)
            tol = ROUNDING * max(_magnitude(form, env), 1.0)
            proven = form != root.base and found[0] >= -tol and math.isfinite(found[1])
            facts.append(RootFact(name, key, sympy.sstr(root.base), found if proven else plain, proven,
                                  sympy.sstr(form) if proven else ""))
            if proven:
                new = new.xreplace({root: SqrtNear(form, sympy.Float(tol))})
        out.append((sym, new))
        changed = changed or new is not expr
        env[sym] = interval(new, env)
    return (tuple(out) if changed else tuple(definitions)), tuple(facts)
