"""Parameter-only subexpressions of the law, computed once per parameter change instead of per call.

`lift` rewrites the law's expressions so that every maximal subexpression
over the model's physical parameters alone (1/m_ta, E_oil/m_ta, A_A*B_v*K_v,
1/c_s, ...) becomes a symbol `synth__q<k>`: in the C a field `derived[k]` of
the params struct, filled by the generated `<name>_params_update()` and
precomputed in `<name>_params_default`.  Gains are never part of a derived
value, so retuning a gain at run time needs no update; changing a physical
parameter does (the header says so).

Example:
    >>> from synth.model.expressions import symbol
    >>> m, k, x = symbol("m"), symbol("k"), symbol("x")
    >>> lift = ParameterLift({m, k})
    >>> lift(x / m + 2 * k * x**2 / m + k)
    k + synth__q0*x + synth__q1*x**2
    >>> [(str(s), e) for s, e in lift.derived]
    [('synth__q0', 1/m), ('synth__q1', 2*k/m)]
"""
from __future__ import annotations

from dataclasses import replace

import sympy


def _cheap(e: sympy.Expr) -> bool:
    """-F_s, 2*k, k + 1: one operation with a constant, free inside a larger expression."""
    return (e.is_Mul or e.is_Add) and len(e.args) == 2 and any(a.is_Number for a in e.args) and \
        any(a.is_Symbol for a in e.args)


class ParameterLift:
    """Replaces maximal parameter-only subexpressions by derived symbols (memoized, in order)."""

    def __init__(self, parameters: set):
        self.parameters = frozenset(parameters)
        self.derived: list[tuple[sympy.Symbol, sympy.Expr]] = []
        self._by_expr: dict[sympy.Expr, sympy.Symbol] = {}
        self._memo: dict[sympy.Basic, sympy.Basic] = {}

    def _only_parameters(self, e: sympy.Basic) -> bool:
        return isinstance(e, sympy.Expr) and bool(e.free_symbols) and e.free_symbols <= self.parameters

    def _symbol(self, e: sympy.Expr) -> sympy.Expr:
        if e.is_Symbol or e.is_Number or _cheap(e):
            return e
        sym = self._by_expr.get(e)
        if sym is None:
            sym = sympy.Symbol(f"synth__q{len(self.derived)}", real=True)
            self._by_expr[e] = sym
            self.derived.append((sym, e))
        return sym

    def __call__(self, e: sympy.Basic) -> sympy.Basic:
        hit = self._memo.get(e)
        if hit is None:
            hit = self._lift(e)
            self._memo[e] = hit
        return hit

    def _lift(self, e: sympy.Basic) -> sympy.Basic:
        if not e.args or e.is_Symbol or e.is_Number:
            return e
        if self._only_parameters(e):
            return self._symbol(e)
        if e.is_Mul or e.is_Add:
            # the parameter-only operands (numbers included) as one derived value
            fixed = [a for a in e.args if self._only_parameters(a) or a.is_Number]
            rest = [self(a) for a in e.args if not (self._only_parameters(a) or a.is_Number)]
            op = sympy.Mul if e.is_Mul else sympy.Add
            if len([a for a in fixed if not a.is_Number]) and (len(fixed) > 1 or not fixed[0].is_Symbol):
                return op(self._symbol(op(*fixed)), *rest)
            return op(*fixed, *rest)
        if isinstance(e, sympy.Piecewise):
            return sympy.Piecewise(*[(self(v), self(c)) for v, c in e.args])
        return e.func(*[self(a) for a in e.args])

    def branch(self, br):
        """A BranchLaw with its expressions lifted."""
        return replace(br, definitions=tuple((s, self(v)) for s, v in br.definitions),
                       matrix=br.matrix.applyfunc(self), rhs=tuple(self(v) for v in br.rhs),
                       solution=tuple(self(v) for v in br.solution),
                       sides=replace(br.sides, atoms=tuple(replace(a, g=self(a.g)) for a in br.sides.atoms)))

    def block(self, block):
        return replace(block, branches=tuple(self.branch(br) for br in block.branches))
