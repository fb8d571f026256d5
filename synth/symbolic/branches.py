"""Input-sign branches: switching surfaces g(x, u) = 0 found in Piecewise conditions.

A condition such as `U >= 0` in a definition or a state equation makes the
model input-affine on each side of the surface, not globally.  Each distinct
surface is an `Atom` (orientation normalised, so `U < 0` and `-U <= 0` name
the same one); a `Branch` fixes the sides of the atoms a block's decision tree meets
(`enumerate_branches`) and
`resolve` turns the model's Piecewise into the expressions valid on it.  The
surface itself belongs to the side its first matching condition says; it has
measure zero.

Example:
    >>> from synth.model.expressions import symbol
    >>> import sympy
    >>> U, x = symbol("U"), symbol("x")
    >>> e = sympy.Piecewise((x, U >= 0), (-x, True))
    >>> [a.text(True) for a in find_atoms(e, {U})]
    ['U >= 0']
    >>> resolve(e, {find_atoms(e, {U})[0]: False})
    -x
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Mapping, Sequence

import sympy
from sympy.core.relational import Relational


@dataclass(frozen=True)
class Atom:
    """A switching surface g = 0; side True is g >= 0, side False is g < 0."""
    g: sympy.Expr

    def text(self, side: bool) -> str:
        return f"{sympy.sstr(self.g)} {'>=' if side else '<'} 0"


def explicit_switches(expr: sympy.Basic, inputs: set) -> sympy.Basic:
    """`Abs` and `sign` of an argument with an input, as Piecewise: the switch becomes a branch.

    Example:
        >>> from synth.model.expressions import symbol
        >>> u, x = symbol("u"), symbol("x")
        >>> explicit_switches(x * abs(u), {u})
        x*Piecewise((u, u >= 0), (-u, True))
    """
    def switch(e):
        arg = e.args[0]
        if isinstance(e, sympy.sign):
            return sympy.Piecewise((1, arg > 0), (-1, True))
        return sympy.Piecewise((arg, arg >= 0), (-arg, True))
    return expr.replace(lambda e: isinstance(e, (sympy.Abs, sympy.sign)) and bool(e.args[0].free_symbols & inputs),
                        switch)


def _orient(rel: Relational) -> tuple[Atom, bool]:
    """The atom of a relational and whether the relation holds on its True side."""
    g = sympy.expand(rel.lhs - rel.rhs)
    holds_on_positive = isinstance(rel, (sympy.Ge, sympy.Gt))
    if g.could_extract_minus_sign():
        g, holds_on_positive = -g, not holds_on_positive
    return Atom(g), holds_on_positive


def _input_relationals(expr: sympy.Basic, inputs: set) -> set[Relational]:
    rels = set()
    for pw in expr.atoms(sympy.Piecewise):
        for _, cond in pw.args:
            for rel in cond.atoms(Relational):
                if rel.free_symbols & inputs:
                    rels.add(rel)
    return rels


def find_atoms(expr: sympy.Basic, inputs: Iterable[sympy.Symbol]) -> list[Atom]:
    """Switching surfaces in `expr` whose condition involves an input, in a stable order."""
    atoms = {_orient(rel)[0] for rel in _input_relationals(expr, set(inputs))}
    return sorted(atoms, key=lambda a: sympy.default_sort_key(a.g))


def resolve(expr: sympy.Basic, sides: Mapping[Atom, bool]) -> sympy.Basic:
    """`expr` with every input condition decided by `sides` (atoms not given are left)."""
    inputs = set().union(*(a.g.free_symbols for a in sides)) if sides else set()
    mapping = {}
    for rel in _input_relationals(expr, inputs):
        atom, holds_on_positive = _orient(rel)
        if atom in sides:
            mapping[rel] = sympy.true if sides[atom] == holds_on_positive else sympy.false
    return expr.xreplace(mapping) if mapping else expr


@dataclass(frozen=True)
class Sides:
    """One assignment of sides to a tuple of atoms: a branch of a block."""
    atoms: tuple[Atom, ...]
    values: tuple[bool, ...]

    def as_dict(self) -> dict[Atom, bool]:
        return dict(zip(self.atoms, self.values))

    @property
    def condition(self) -> str:
        """Readable condition, e.g. 'U >= 0'; 'always' for a block without switches."""
        return " & ".join(a.text(v) for a, v in zip(self.atoms, self.values)) or "always"



#: at most this many input-switched branches per block (each is a law of its own in the C)
MAX_BRANCHES = 64


class TooManyBranches(ValueError):
    """More than MAX_BRANCHES branches: the caller says where."""


def _bound(atom: Atom, side: bool) -> tuple[sympy.Symbol, str, float] | None:
    """`atom` on `side` as a bound on one input (u >= c, u < c, ...) if g = a*u + b with numbers a, b."""
    syms = atom.g.free_symbols
    if len(syms) != 1:
        return None
    (u,) = syms
    poly = atom.g.as_poly(u)
    if poly is None or poly.degree() != 1 or not all(c.is_number for c in poly.all_coeffs()):
        return None
    a, b = (float(c) for c in poly.all_coeffs())
    c = -b / a
    if a > 0:
        return u, (">=" if side else "<"), c
    return u, ("<=" if side else ">"), c


class _Interval:
    """What the sides decided so far say about each input: lower and upper bounds (value, strict)."""

    def __init__(self, bounds=None):
        self.bounds = dict(bounds or {})

    def implied(self, u, op: str, c: float) -> bool:
        lo, hi = self.bounds.get(u, ((-float("inf"), True), (float("inf"), True)))
        if op == ">=":
            return lo[0] >= c
        if op == ">":
            return lo[0] > c or (lo[0] == c and lo[1])
        if op == "<=":
            return hi[0] <= c
        return hi[0] < c or (hi[0] == c and hi[1])

    def with_bound(self, u, op: str, c: float) -> "_Interval":
        lo, hi = self.bounds.get(u, ((-float("inf"), True), (float("inf"), True)))
        if op in (">=", ">"):
            new = (c, op == ">")
            lo = max(lo, new, key=lambda b: (b[0], b[1]))
        else:
            new = (c, op == "<")
            hi = min(hi, new, key=lambda b: (b[0], not b[1]))
        out = _Interval(self.bounds)
        out.bounds[u] = (lo, hi)
        return out

    def empty(self) -> bool:
        for lo, hi in self.bounds.values():
            if lo[0] > hi[0] or (lo[0] == hi[0] and (lo[1] or hi[1])):
                return True
        return False


def enumerate_branches(exprs: Sequence[sympy.Basic], inputs: Iterable[sympy.Symbol],
                       limit: int = MAX_BRANCHES) -> list[Sides]:
    """The branches of `exprs`: a decision tree over the input conditions still present.

    Only atoms that remain after the sides chosen so far are decided (a
    Piecewise with k ordered input thresholds has k + 1 branches, not 2^k);
    sides that contradict bounds already decided on one input (U >= 1 after
    U < 0) are not branches, and sides they imply are resolved without a
    branch.  Branches list True (g >= 0) before False.  Raises
    TooManyBranches beyond `limit`.

    Example:
        >>> from synth.model.expressions import symbol
        >>> U, x = symbol("U"), symbol("x")
        >>> e = sympy.Piecewise((x, U >= 0), (2*x, U >= 1), (3*x, U >= -1), (4*x, True))
        >>> [s.condition for s in enumerate_branches([e], {U})]
        ['U >= 0', 'U < 0 & U + 1 >= 0', 'U < 0 & U + 1 < 0']
    """
    inputs = set(inputs)
    out: list[Sides] = []
    stack = [(tuple(exprs), (), (), _Interval())]
    while stack:
        current, atoms, values, interval = stack.pop()
        found = find_atoms(sympy.Tuple(*current), inputs)
        if not found:
            if len(out) == limit:
                raise TooManyBranches(f"more than {limit} input-switched branches")
            out.append(Sides(atoms, values))
            continue
        atom = found[0]
        if len(atoms) > 4 * limit:
            raise RuntimeError("branch enumeration does not terminate")  # an atom resolve cannot decide
        children = []
        for side in (True, False):
            bound = _bound(atom, side)
            if bound is not None and interval.implied(*_bound(atom, not side)):
                continue  # contradicts what is decided
            if bound is not None and interval.implied(*bound):
                children = [(tuple(resolve(e, {atom: side}) for e in current), atoms, values, interval)]
                break
            narrowed = interval.with_bound(*bound) if bound is not None else interval
            if narrowed.empty():
                continue
            children.append((tuple(resolve(e, {atom: side}) for e in current), atoms + (atom,),
                             values + (side,), narrowed))
        stack.extend(reversed(children))
    return out
