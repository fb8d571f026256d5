"""Structured calculus: time derivatives along the dynamics, definitions kept by name.

Definitions stay symbols while differentiating; the chain rule goes through
them, and a definition's partial derivative that is not trivial becomes a new,
named derived definition (`dF_f__dx2` for dF_f/dx2).  That keeps Lie
derivatives as compact as a hand derivation and gives the code generators
named locals.  Derivatives are taken almost everywhere: the jumps of `sign`,
`Abs` and `Piecewise` contribute nothing (no DiracDelta or Heaviside survives).

Example:
    >>> import sympy
    >>> from synth.model.expressions import symbol
    >>> x, v, D = symbol("x"), symbol("v"), symbol("D")
    >>> calc = Calculus([x, v], [v, -D], {D: sympy.sin(x)}, [])
    >>> calc.time_derivative(D), calc.definitions[symbol("dD__dx")]
    (dD__dx*v, cos(x))
"""
from __future__ import annotations

from typing import Iterable, Mapping, Sequence

import sympy

from synth.model.expressions import symbol


def ae_diff(expr: sympy.Basic, var: sympy.Symbol) -> sympy.Expr:
    """d expr / d var almost everywhere: distributions from jumps are dropped.

    Example:
        >>> from synth.model.expressions import symbol
        >>> x = symbol("x")
        >>> ae_diff(sympy.sign(x) * x, x)
        sign(x)
    """
    if var not in expr.free_symbols:
        return sympy.S.Zero
    result = sympy.diff(expr, var)
    if result.has(sympy.DiracDelta, sympy.Heaviside):
        result = result.replace(sympy.DiracDelta, lambda *a: sympy.S.Zero)
        result = result.replace(sympy.Heaviside, lambda *a: sympy.S.Zero)
    if result.has(sympy.Derivative, sympy.Subs):
        raise ArithmeticError(f"SymPy left an unevaluated derivative of {expr} by {var}")
    return result


#: an output derivative larger than this (expression-tree nodes) is not differentiated again:
#: the zoo's and the published plants' derivatives stay below 600 nodes, while one
#: nested ten functions deep grows eightfold with every derivative
MAX_DERIVATIVE_NODES = 20_000


def tree_size(expr: sympy.Basic, limit: int) -> int:
    """The number of nodes of expr's tree, counted up to limit + 1 (then it stops)."""
    count = 0
    for _ in sympy.preorder_traversal(expr):
        count += 1
        if count > limit:
            break
    return count


def derivative_symbol(name: str, order: int) -> sympy.Symbol:
    """The symbol of the `order`-th time derivative of an external signal.

    Example:
        >>> derivative_symbol("F_d", 1)
        F_d__1
    """
    return symbol(name) if order == 0 else symbol(f"{name}__{order}")


def _is_simple(expr: sympy.Expr) -> bool:
    return not expr.has(sympy.Piecewise, sympy.Function) and sympy.count_ops(expr) <= 4


class Calculus:
    """Total time derivatives along `dynamics` with named definitions.

    `signals` are external signals (disturbances) whose derivatives enter as
    the symbols `derivative_symbol(name, k)`.  Derived definitions created on
    the way are appended to `definitions` (an ordered dict), after what they
    depend on.
    """

    def __init__(self, states: Sequence[sympy.Symbol], dynamics: Sequence[sympy.Expr],
                 definitions: Mapping[sympy.Symbol, sympy.Expr], signals: Iterable[sympy.Symbol]):
        self.states = tuple(states)
        self.dynamics = dict(zip(self.states, dynamics))
        self.definitions: dict[sympy.Symbol, sympy.Expr] = dict(definitions)
        self.signal_names = {s: str(s) for s in signals}
        self._signal_of: dict[sympy.Symbol, tuple[str, int]] = {
            s: (str(s), 0) for s in self.signal_names}
        self._partials: dict[tuple[sympy.Symbol, sympy.Symbol], sympy.Expr] = {}
        self._raw_partials: dict[tuple[sympy.Symbol, sympy.Symbol], sympy.Expr] = {}
        self._deps: dict[sympy.Symbol, frozenset] = {}

    def dependencies(self, expr: sympy.Basic) -> frozenset:
        """Base symbols `expr` depends on, looking through definitions."""
        stack = [s for s in expr.free_symbols if s in self.definitions and s not in self._deps]
        while stack:   # iteratively: chains of definitions may be 1000 long
            sym = stack[-1]
            inner = self.definitions[sym].free_symbols
            missing = [s for s in inner if s in self.definitions and s not in self._deps]
            if missing:
                stack.extend(missing)
                continue
            stack.pop()
            self._deps[sym] = frozenset().union(
                *(self._deps[s] if s in self.definitions else {s} for s in inner))
        out = set()
        for s in expr.free_symbols:
            out |= self._deps[s] if s in self.definitions else {s}
        return frozenset(out)

    def partial(self, expr: sympy.Expr, var: sympy.Symbol, named: bool = True) -> sympy.Expr:
        """Total partial derivative by a base symbol, chain rule through definitions.

        With `named=False` no derived definition is created: partials of
        definitions are written out (for checks that must not change the law).
        """
        result = ae_diff(expr, var)
        for d in sorted(expr.free_symbols & self.definitions.keys(), key=str):
            inner = self.definition_partial(d, var) if named else self._raw_partial(d, var)
            if inner != 0:
                result += ae_diff(expr, d) * inner
        return result

    def _raw_partial(self, d: sympy.Symbol, var: sympy.Symbol) -> sympy.Expr:
        key = (d, var)
        if key not in self._raw_partials:
            self._raw_partials[key] = (self.partial(self.definitions[d], var, named=False)
                                       if var in self.dependencies(d) else sympy.S.Zero)
        return self._raw_partials[key]

    def definition_partial(self, d: sympy.Symbol, var: sympy.Symbol) -> sympy.Expr:
        """d(definition)/d(var): inline when trivial, else a named derived definition."""
        key = (d, var)
        if key not in self._partials:
            if var not in self.dependencies(d):
                value = sympy.S.Zero
            else:
                raw = self.partial(self.definitions[d], var)
                if _is_simple(raw):
                    value = raw
                else:
                    value = symbol(f"d{d}__d{var}")
                    self.definitions[value] = raw
            self._partials[key] = value
        return self._partials[key]

    def signal_symbol(self, name: str, order: int) -> sympy.Symbol:
        sym = derivative_symbol(name, order)
        self._signal_of[sym] = (name, order)
        return sym

    def signal_order(self, sym: sympy.Symbol) -> tuple[str, int] | None:
        """(signal name, derivative order) for a signal-derivative symbol, else None."""
        return self._signal_of.get(sym)

    def time_derivative(self, expr: sympy.Expr,
                        dynamics: Mapping[sympy.Symbol, sympy.Expr] | None = None) -> sympy.Expr:
        """d/dt of `expr` along the dynamics (or along `dynamics` if given)."""
        flow = self.dynamics if dynamics is None else dynamics
        deps = self.dependencies(expr)
        total = sympy.S.Zero
        for s in self.states:
            if s in deps:
                total += self.partial(expr, s) * flow[s]
        for sym in sorted(deps & self._signal_of.keys(), key=str):
            name, order = self._signal_of[sym]
            total += self.partial(expr, sym) * self.signal_symbol(name, order + 1)
        return total
