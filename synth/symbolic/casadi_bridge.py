"""SymPy -> CasADi SX translation, shared by the CasADi emitter and the analysis.

The analysis uses it for what SymPy does slowly: high-order Lie derivatives
needed only to report a disturbance relative degree beyond r (CasADi's
expression graphs grow far slower than SymPy trees).

Example:
    >>> from synth.model.expressions import symbol
    >>> import casadi as ca, sympy
    >>> x = symbol("x"); X = ca.SX.sym("x")
    >>> f = ca.Function("f", [X], [Translator({x: X})(sympy.Piecewise((x**2, x >= 0), (-x, True)))])
    >>> float(f(3.0)), float(f(-2.0))
    (9.0, 2.0)
"""
from __future__ import annotations

from typing import Mapping

import casadi as ca
import sympy

from synth.symbolic.contract import SINGULAR_FLOOR
from synth.symbolic.special_functions import erfc_
from synth.symbolic.sign_facts import SqrtNear

_FUNCS = {sympy.exp: ca.exp, sympy.log: ca.log, sympy.sin: ca.sin, sympy.cos: ca.cos,
          sympy.tan: ca.tan, sympy.atan: ca.atan, sympy.sinh: ca.sinh, sympy.cosh: ca.cosh,
          sympy.tanh: ca.tanh, sympy.Abs: ca.fabs, sympy.sign: ca.sign, sympy.asin: ca.asin,
          sympy.acos: ca.acos, erfc_: lambda v: 1 - ca.erf(v)}
_RELATIONS = {sympy.Ge: lambda a, b: a >= b, sympy.Gt: lambda a, b: a > b,
              sympy.Le: lambda a, b: a <= b, sympy.Lt: lambda a, b: a < b}


class Translator:
    """SymPy -> CasADi SX for the expression language of synth (memoized)."""

    def __init__(self, env: Mapping[sympy.Symbol, ca.SX]):
        self.env = dict(env)
        self.memo: dict[sympy.Basic, ca.SX] = {}

    def bind(self, definitions) -> None:
        for sym, expr in definitions:
            self.env[sym] = self(expr)

    def __call__(self, expr: sympy.Basic):
        if expr in self.memo:
            return self.memo[expr]
        out = self._convert(expr)
        self.memo[expr] = out
        return out

    def _convert(self, e: sympy.Basic):
        if e.is_Symbol:
            return self.env[e]
        if e.is_Number or e in (sympy.pi, sympy.E):
            return ca.SX(float(e))
        if e.is_Add:
            return sum((self(a) for a in e.args[1:]), self(e.args[0]))
        if e.is_Mul:
            out = self(e.args[0])
            for a in e.args[1:]:
                out = out * self(a)
            return out
        if e.is_Pow:
            base, exp = self(e.base), e.exp
            if exp == sympy.S.Half:
                return ca.sqrt(base)
            if exp.is_Integer:
                return base ** int(exp)
            return base ** self(exp)
        if isinstance(e, sympy.Piecewise):
            *pieces, (last, _) = e.args
            out = self(last)
            for value, cond in reversed(pieces):
                out = ca.if_else(self(cond), self(value), out)
            return out
        if isinstance(e, sympy.atan2):
            return ca.atan2(self(e.args[0]), self(e.args[1]))
        if isinstance(e, SqrtNear):      # the C's synth__sqrt_near; derivative 0 where v <= 0
            v, tol = self(e.args[0]), float(e.args[1])
            return ca.if_else(v > 0, ca.sqrt(v), ca.if_else(v >= -tol, ca.SX(0), ca.SX(float("nan"))))
        if type(e) in _RELATIONS:
            return _RELATIONS[type(e)](self(e.lhs), self(e.rhs))
        if isinstance(e, sympy.And):
            return fold(ca.logic_and, [self(a) for a in e.args])
        if isinstance(e, sympy.Or):
            return fold(ca.logic_or, [self(a) for a in e.args])
        if isinstance(e, sympy.ITE):
            return ca.if_else(self(e.args[0]), self(e.args[1]), self(e.args[2]))
        if isinstance(e, sympy.Not):
            return ca.logic_not(self(e.args[0]))
        if e == sympy.true:
            return ca.SX(1)
        if e == sympy.false:
            return ca.SX(0)
        if e.func in _FUNCS:
            return _FUNCS[e.func](self(e.args[0]))
        raise NotImplementedError(f"no CasADi translation for {type(e).__name__}")


def fold(op, items):
    out = items[0]
    for item in items[1:]:
        out = op(out, item)
    return out




def choose_inputs(blocks, shared: Translator, rhs_of, input_syms, fallback: list, limit: float,
                  on_singular: list | None = None) -> list:
    """u per block from the first branch whose solution agrees with its own condition, as the C does.

    `blocks` are law or analysis blocks (`inputs`, `branches` with `sides`,
    `definitions`, `matrix`); `rhs_of(branch)` gives the right-hand side w of
    A u = w; a branch's solution counts only when every |u_j| < `limit`;
    `fallback` holds the values where no branch is taken; `on_singular` (per input,
    None for the fallback) the values where no branch is taken because a solution
    reached the limit while A and w were not NaN, as the C's SINGULAR. Returns the list of u.
    """
    u = list(fallback)
    for block in blocks:
        k = len(block.inputs)
        start = [None if on_singular is None else on_singular[j] for j in block.inputs]
        taken = []                           # (ok, solution) per branch, the last branch first
        singular, nan = ca.SX(0), ca.SX(0)   # as the C's flags: some solution reached the limit / NaN
        for br in reversed(block.branches):
            local = Translator(shared.env)
            local.memo = dict(shared.memo)
            local.bind(br.definitions)
            rhs = ca.vertcat(*[local(w) for w in rhs_of(br)])
            matrix = ca.SX(k, k)
            for r in range(k):
                for c in range(k):
                    matrix[r, c] = local(br.matrix[r, c])
            if k == 1:
                cand = [rhs[0] / matrix[0, 0]]
            else:
                sol = ca.solve(matrix, rhs)
                cand = [sol[r] for r in range(k)]
            ok = fold(ca.logic_and, [ca.fabs(c) < limit for c in cand])
            if k == 1:   # as the C: a gain at or below FLOOR is singular, whatever w
                ok = ca.logic_and(ok, ca.fabs(matrix[0, 0]) > SINGULAR_FLOOR["double"])
            if any(v is not None for v in start):
                # NaN is told from Inf by |v| <= inf, which CasADi does not fold away
                entries = [rhs[r] for r in range(k)] + [matrix[r, c] for r in range(k) for c in range(k)]
                not_nan = fold(ca.logic_and, [ca.fabs(v) <= ca.inf for v in entries])
                bounded = ca.logic_and(ca.fabs(rhs[0]) < limit * ca.fabs(matrix[0, 0]),
                                       ca.fabs(matrix[0, 0]) > SINGULAR_FLOOR["double"]) if k == 1 else ok
                nan = ca.logic_or(nan, ca.logic_not(not_nan))
                singular = ca.logic_or(singular, ca.logic_and(not_nan, ca.logic_not(bounded)))
            side_env = dict(local.env)
            side_env.update({input_syms[j]: c for j, c in zip(block.inputs, cand)})
            sides = Translator(side_env)
            for atom, side in zip(br.sides.atoms, br.sides.values):
                g = sides(atom.g)
                ok = ca.logic_and(ok, g >= 0 if side else g < 0)
            taken.append((ok, cand))
        # no branch taken: the declared start-up input while SINGULAR (not DOMAIN), else the fallback
        use = ca.logic_and(singular, ca.logic_not(nan))
        chosen = [u[j] if v is None else ca.if_else(use, ca.SX(v), u[j]) for j, v in zip(block.inputs, start)]
        for ok, cand in taken:
            chosen = [ca.if_else(ok, c, prev) for c, prev in zip(cand, chosen)]
        for j, value in zip(block.inputs, chosen):
            u[j] = value
    return u
