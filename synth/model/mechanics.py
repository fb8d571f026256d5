"""Second-order mechanical models as users write them, turned into first-order dynamics.

A `mechanics:` section names generalized coordinates q (and optionally their
velocities v = q') and gives either

- a Lagrangian: kinetic energy `kinetic` T(q, v), potential energy
  `potential` V(q) and generalized forces `forces` Q (inputs and
  disturbances enter here): d/dt dT/dv - dT/dq + dV/dq = Q, that is
  M(q) v' = Q + dT/dq - dV/dq - (d(M v)/dq) v with M = d2T/dv2; or
- the manipulator form `mass_matrix` M(q) and `forces` F(q, v, u, d), the
  whole right-hand side of M(q) q'' = F (F = B(q) u - C(q, q') q' - G(q)).

The states are the coordinates, then the velocities, then any other states
of the model; q' = v, and v' = M^-1 (...) solved with the adjugate (no general
equation solver), det M factored.

Example:
    >>> from synth.model.expressions import symbol
    >>> x, v, F, m = (symbol(n) for n in ("x", "v", "F", "m"))
    >>> lagrange_accelerations(m * v**2 / 2, 0, [x], [v], [F])
    [F/m]
"""
from __future__ import annotations

from typing import Sequence

import sympy

from synth.errors import ModelError


def lagrange_accelerations(kinetic, potential, q: Sequence[sympy.Symbol], v: Sequence[sympy.Symbol],
                           forces: Sequence[sympy.Expr], where: dict | None = None) -> list[sympy.Expr]:
    """q'' from the Euler-Lagrange equations; T must be quadratic in the velocities."""
    where = where or {}
    T, V = (e if isinstance(e, sympy.Basic) else sympy.Integer(e) for e in (kinetic, potential))
    mass = sympy.Matrix([[sympy.diff(T, a, b) for b in v] for a in v])
    if any(e.free_symbols & set(v) for e in mass):
        raise ModelError("the kinetic energy must be quadratic in the velocities "
                         "(its second derivatives by them may not depend on them)", **where)
    if any(sympy.diff(V, s) != 0 for s in v):
        raise ModelError("the potential energy may not depend on the velocities", **where)
    rhs = []
    for i, qi in enumerate(q):
        coriolis = sum((sympy.diff(sympy.diff(T, v[i]), qj) * vj for qj, vj in zip(q, v)), sympy.S.Zero)
        rhs.append(forces[i] + sympy.diff(T, qi) - sympy.diff(V, qi) - coriolis)
    return solve_mass_matrix(mass, rhs, where)


def solve_mass_matrix(mass: sympy.Matrix, rhs: Sequence[sympy.Expr], where: dict | None = None) -> list[sympy.Expr]:
    """M^-1 rhs by the adjugate over the factored determinant; M must not be singular identically."""
    mass = sympy.Matrix(mass)
    if mass.rows != mass.cols or mass.rows != len(rhs):
        raise ModelError(f"the mass matrix must be {len(rhs)} x {len(rhs)}", **(where or {}))
    det = sympy.factor(sympy.expand(mass.det(method="berkowitz")))
    if det == 0:
        raise ModelError("the mass matrix is singular identically", **(where or {}))
    if mass.rows == 1:
        return [sympy.together(rhs[0] / mass[0, 0])]
    adj = mass.adjugate()
    return [sympy.Add(*[adj[i, j] * rhs[j] for j in range(len(rhs))]) / det for i in range(len(rhs))]
