"""Input-sign branches: switching surfaces g(x, u) = 0 found in Piecewise conditions.

A condition such as `U >= 0` in a definition or a state equation makes the
model input-affine on each side of the surface, not globally.  Each distinct
surface is an `Atom` (orientation normalised, so `U < 0` and `-U <= 0` name
the same one); a `Branch` fixes the side of every atom of a block and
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
from itertools import product
from typing import Iterable, Mapping, Sequence

import sympy
from sympy.core.relational import Relational


@dataclass(frozen=True)
class Atom:
    """A switching surface g = 0; side True is g >= 0, side False is g < 0."""
    g: sympy.Expr

    def text(self, side: bool) -> str:
        return f"{sympy.sstr(self.g)} {'>=' if side else '<'} 0"

    @property
    def inputs(self) -> frozenset:
        return frozenset(self.g.free_symbols)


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


def enumerate_sides(atoms: Sequence[Atom]) -> list[Sides]:
    """Every assignment of sides, True (g >= 0) first.

    Example:
        >>> from synth.model.expressions import symbol
        >>> [s.condition for s in enumerate_sides([Atom(symbol("U"))])]
        ['U >= 0', 'U < 0']
    """
    atoms = tuple(atoms)
    return [Sides(atoms, values) for values in product((True, False), repeat=len(atoms))]
