"""Jumps of the law's definitions in a state, taken in expectation over the estimate's uncertainty.

A model such as the cylinder's friction F_f = Piecewise((F_c + ..., x2 >= 0), (-F_c - ..., True))
jumps by 2 (F_c + F_s) at x2 = 0.  Fed an *estimate* of x2, the law evaluated at that estimate
picks one side by the sign of an estimation error near every reversal.  Where the estimate
x^ has the standard deviation sigma, the principled value is the expectation of the definition
under x ~ N(x^, sigma^2).  To first order (the condition g(x) >= 0 linearized, each piece
evaluated at the conditional mean of the states on its own side, which is exact for pieces
affine in the state, conditions of one Piecewise taken as independent) that is

    E[f] = P(g >= 0) f_1(E[x | g >= 0]) + P(g < 0) f_2(E[x | g < 0]),
    P(g >= 0) = Phi(t),  t = g(x^) / sigma_g,  sigma_g^2 = sum_j (dg/dx_j)^2 sigma_j^2,
    E[x_j | g >= 0] = x^_j + (dg/dx_j) sigma_j^2 / sigma_g * phi(t) / Phi(t)   (truncated normal).

The model is rewritten so (`expected_model`) and analyzed again for the law's terms, so the
derivatives the law uses are those of the expectation: they include the jump's own slope.

`expected_model` rewrites every Piecewise of a definition whose condition is one relation
of states and whose pieces differ on the switching surface (checked at sampled points): each
state in such a condition gets a params field `sigma_<state>` (default 0), and with every sigma
0 the rewritten definition is the plain Piecewise, bit for bit.  With the estimator's
`jumps: expected`, `<name>_step` sets the fields from its EKF's posterior covariance (for the law
and its own prediction); `_control` users can set them from their own observer.  `jumps: plain`
(the default) keeps the plain law, and the model has no such fields: measured on the
cylinder, the expectation loses to the plain law once the gains are robust and the parameters
estimated (docs/guides/estimators.md, "Jumps in an estimated state").

Example:
    >>> from dataclasses import replace
    >>> from synth import analyze, load_model
    >>> from synth.symbolic.law import derive_law
    >>> m = load_model("examples/hydraulic_cylinder.yaml")       # without its jump_side (one or the other)
    >>> m = replace(m, controller=replace(m.controller, jump_side=()),
    ...             estimator=replace(m.estimator, jumps="expected"))
    >>> law = derive_law(analyze(m))
    >>> [(f.state, str(f.sym)) for f in law.jump_fields]
    [('x2', 'sigma_x2')]
    >>> str(dict(law.definitions)[symbol("F_f")].args[0][1])
    'sigma_x2 > 0'
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy

from synth.model.expressions import symbol
from synth.symbolic.domain import sample
from synth.symbolic.special_functions import erfc_


@dataclass(frozen=True)
class JumpField:
    """The params field holding the standard deviation of a state's estimate (0: plain evaluation)."""
    state: str
    sym: sympy.Symbol


def jump_field_symbol(state: str) -> sympy.Symbol:
    """The field `sigma_<state>` of the params struct.

    Example:
        >>> jump_field_symbol("x2")
        sigma_x2
    """
    return symbol(f"sigma_{state}")


def expected_model(model, points=None):
    """(the model with every definition that jumps in a state taken in expectation, its JumpFields).

    The fields become parameters of the returned model with the value 0, so that its analysis (the
    law's derivatives, `analysis.law_terms`) differentiates the expectation: the derivative of the
    mixture includes the jump's density term (f1 - f2) phi(g / sigma) / sigma.  `points` (symbol ->
    array) are where a jump is looked for (default: the analysis' sampling domain).  Without jumps
    the model itself is returned, with no fields."""
    from dataclasses import replace
    from synth.model.model import Named, Parameter
    states = {s.sym: s.name for s in model.states}
    inputs = set(model.input_syms)
    if points is None:
        points = sample(model, count=8)
    known = dict(points)
    known.update(model.parameter_values)
    fields: dict[str, JumpField] = {}
    weights: dict = {}
    out: list = []
    for d in model.definitions:
        new = _rewrite(d.expr, states, inputs, known, fields, weights, out)
        out.append((d.sym, new))
        _extend(known, d.sym, new)
    if not fields:
        return model, ()
    ordered = tuple(sorted(fields.values(), key=lambda f: [s.name for s in model.states].index(f.state)))
    params = model.parameters + tuple(Parameter(str(f.sym), 0.0) for f in ordered)
    definitions = tuple(Named(str(sym), expr) for sym, expr in out)
    return replace(model, definitions=definitions, parameters=params), ordered


def jump_surfaces(model, points=None) -> tuple[sympy.Expr, ...]:
    """The g(x) of every switching surface g = 0 across which a definition or a state equation of
    the model jumps in its value (a Piecewise on one relation of states, a sign of a state expression
    whose factor does not vanish there), inputs excluded (the law's branches handle those).

    Example:
        >>> from synth import load_model
        >>> jump_surfaces(load_model("examples/hydraulic_cylinder.yaml"))
        (x2,)
    """
    states = {s.sym: s.name for s in model.states}
    inputs = set(model.input_syms)
    if points is None:
        points = sample(model, count=8)
    known = dict(points)
    known.update(model.parameter_values)
    found: list[sympy.Expr] = []
    exprs = [(d.sym, d.expr) for d in model.definitions] + [(None, f) for f in model.dynamics]
    for sym, expr in exprs:
        for node in sympy.preorder_traversal(expr):
            if isinstance(node, sympy.Piecewise) and node.args[-1][1] == sympy.true:
                for i, (value, cond) in enumerate(node.args[:-1]):
                    g = _margin(cond, states, inputs)
                    if g is not None and g not in found and _jumps(value, node.args[i + 1][0], g, states, known):
                        found.append(g)
            elif isinstance(node, sympy.sign):
                g = node.args[0]
                if (g.free_symbols & set(states) and not g.free_symbols & inputs and g not in found
                        and _jumps(expr.xreplace({node: 1}), expr.xreplace({node: -1}), g, states, known)):
                    found.append(g)
        if sym is not None:
            _extend(known, sym, expr)
    return tuple(found)


def _extend(known: dict, sym, expr) -> None:
    """The definition's values at the sample points, for later jump tests that use it."""
    try:
        fn = sympy.lambdify(sorted(expr.free_symbols, key=str), expr, modules=[{"erfc_": _np_erfc}, "numpy"])
        args = [known[s] for s in sorted(expr.free_symbols, key=str)]
        with np.errstate(all="ignore"):
            known[sym] = np.asarray(fn(*args), dtype=float)
    except (KeyError, TypeError, ValueError, ZeroDivisionError):
        pass


def _np_erfc(x):
    from scipy.special import erfc
    return erfc(x)


def _rewrite(expr, states, inputs, known, fields, weights, out):
    def visit(e):
        if not isinstance(e, sympy.Piecewise):
            return None
        pieces = [(visit_all(v), c) for v, c in e.args]
        plain = sympy.Piecewise(*pieces)
        conditions = [c for _, c in pieces[:-1]]
        if pieces[-1][1] != sympy.true or not conditions:
            return plain
        gs = [_margin(c, states, inputs) for c in conditions]
        if any(g is None for g in gs):
            return plain
        if not any(_jumps(pieces[i][0], pieces[i + 1][0], g, states, known) for i, g in enumerate(gs)):
            return plain
        sigmas, sides = [], []
        for g in gs:
            sigma_g = _sigma(g, states, fields)
            sigmas.append(sigma_g)
            sides.append(_sides(g, sigma_g, states, fields, weights, out))
        # each piece at the conditional mean of the states on its own side (exact for affine pieces;
        # a piece is never evaluated across the switch, where a Stribeck exp(-x2/c_s) would explode),
        # weighted by the probability of that side; a side of probability below TINY is skipped
        mixture = pieces[-1][0]
        for (value, _), (p_true, at_true, p_false, at_false) in zip(reversed(pieces[:-1]), reversed(sides)):
            mixture = sympy.Piecewise((p_true * value.xreplace(at_true), p_true > TINY), (0, True)) + \
                sympy.Piecewise((p_false * mixture.xreplace(at_false), p_false > TINY), (0, True))
        active = sympy.Or(*[s > 0 for s in sigmas])
        return sympy.Piecewise((mixture, active), *pieces)

    def visit_all(e):
        return e.replace(lambda a: isinstance(a, sympy.Piecewise), lambda a: visit(a) or a) \
            if e.has(sympy.Piecewise) else e
    return visit_all(expr)


def _margin(cond, states, inputs):
    """g with the condition g >= 0 (or g > 0): one relation whose free symbols include a state and
    no input; None otherwise (compound conditions stay plain)."""
    if not isinstance(cond, (sympy.Ge, sympy.Gt, sympy.Le, sympy.Lt)):
        return None
    free = cond.free_symbols
    if free & inputs or not (free & set(states)):
        return None
    return cond.lhs - cond.rhs if isinstance(cond, (sympy.Ge, sympy.Gt)) else cond.rhs - cond.lhs


def _jumps(high, low, g, states, known) -> bool:
    """Do the pieces on both sides of g = 0 differ there?  One state of g is solved for at the
    sample points (g linear in it), the rest taken from the points."""
    for s in sorted(g.free_symbols & set(states), key=str):
        if sympy.diff(g, s, 2) != 0 or sympy.diff(g, s) == 0:
            continue
        at = sympy.solve(g, s)
        if len(at) != 1:
            continue
        diff = (high - low).xreplace({s: at[0]})
        size = (sympy.Abs(high) + sympy.Abs(low)).xreplace({s: at[0]})
        free = sorted(diff.free_symbols | size.free_symbols, key=str)
        try:
            fn = sympy.lambdify(free, diff, modules="numpy")
            fs = sympy.lambdify(free, size, modules="numpy")
            with np.errstate(all="ignore"):
                d = np.asarray(fn(*[known[f] for f in free]), dtype=float)
                scale = np.asarray(fs(*[known[f] for f in free]), dtype=float)
        except (KeyError, TypeError, ValueError, ZeroDivisionError):
            return True      # cannot tell: take it in expectation (harmless where it is continuous)
        d, scale = (np.atleast_1d(v) for v in np.broadcast_arrays(d, scale))
        finite = np.isfinite(d) & np.isfinite(scale)
        if not finite.any():
            return True
        return bool(np.any(np.abs(d[finite]) > 1e-9 * np.maximum(scale[finite], 1e-300)))
    return True


def _sigma(g, states, fields):
    """sigma_g = sqrt(sum_j (dg/dx_j)^2 sigma_j^2) over the states of g (one state: |dg/dx| sigma)."""
    terms = []
    for s in sorted(g.free_symbols & set(states), key=str):
        name = states[s]
        field = fields.setdefault(name, JumpField(name, jump_field_symbol(name)))
        terms.append((sympy.diff(g, s), field.sym))
    if len(terms) == 1 and terms[0][0].is_Number:
        return abs(terms[0][0]) * terms[0][1]
    return sympy.sqrt(sum((d * f) ** 2 for d, f in terms))


#: a side of a switch with a smaller probability than this is not evaluated: its share of the value
#: is far below any resolution that matters, and the derivatives of its conditional mean divide by
#: powers of the probability, which must stay above float's smallest normal number (1.2e-38)
TINY = sympy.Float(1e-10)


def _sides(g, sigma_g, states, fields, weights, out):
    """(P(g >= 0), the states at their conditional mean given g >= 0, P(g < 0), at their mean given
    g < 0) of the truncated normal: x_j + (dg/dx_j sigma_j^2 / sigma_g) phi(t) / Phi(t) with
    t = g / sigma_g (and -phi(t) / (1 - Phi(t)) on the other side).  The probabilities are
    definitions synth__P<k>, synth__Q<k> (0 where sigma_g is 0: the plain Piecewise is used there)."""
    key = (g, sigma_g)
    if key in weights:
        return weights[key]
    k = len(weights)
    t = g / sigma_g
    p_true, p_false = symbol(f"synth__P{k}"), symbol(f"synth__Q{k}")
    zero = sympy.Integer(0)
    out.append((p_true, sympy.Piecewise((erfc_(-t / sympy.sqrt(2)) / 2, sigma_g > 0), (zero, True))))
    out.append((p_false, sympy.Piecewise((erfc_(t / sympy.sqrt(2)) / 2, sigma_g > 0), (zero, True))))
    density = sympy.exp(-t ** 2 / 2) / sympy.sqrt(2 * sympy.pi)
    at_true, at_false = {}, {}
    for s in sorted(g.free_symbols & set(states), key=str):
        gain = sympy.diff(g, s) * fields[states[s]].sym ** 2 / sigma_g
        at_true[s] = s + gain * density / p_true
        at_false[s] = s - gain * density / p_false
    weights[key] = (p_true, at_true, p_false, at_false)
    return weights[key]
