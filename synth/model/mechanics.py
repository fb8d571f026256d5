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

import math
from typing import Sequence

import numpy as np
import sympy

from synth.errors import ModelError


def lagrange_accelerations(kinetic, potential, q: Sequence[sympy.Symbol], v: Sequence[sympy.Symbol],
                           forces: Sequence[sympy.Expr], where: dict | None = None,
                           potential_where: dict | None = None, samples: Sequence[dict] = (),
                           constants: dict | None = None) -> list[sympy.Expr]:
    """q'' from the Euler-Lagrange equations; T must be quadratic in the velocities.

    `where` locates errors of the kinetic energy, `potential_where` those of the potential;
    `samples` are points (coordinate symbol -> number; `constants` the parameters) where
    M = d2T/dv2 must be positive definite.
    """
    where = where or {}
    T, V = (e if isinstance(e, sympy.Basic) else sympy.Integer(e) for e in (kinetic, potential))
    mass = sympy.Matrix([[sympy.diff(T, a, b) for b in v] for a in v])
    if any(e.free_symbols & set(v) for e in mass):
        raise ModelError("the kinetic energy must be quadratic in the velocities "
                         "(its second derivatives by them may not depend on them)", **where)
    if any(sympy.diff(V, s) != 0 for s in v):
        raise ModelError("the potential energy may not depend on the velocities",
                         **(potential_where if potential_where is not None else where))
    check_mass_matrix(mass, samples, constants, where, "the kinetic energy's mass matrix d2T/dv2")
    rhs = []
    for i, qi in enumerate(q):
        coriolis = sum((sympy.diff(sympy.diff(T, v[i]), qj) * vj for qj, vj in zip(q, v)), sympy.S.Zero)
        rhs.append(forces[i] + sympy.diff(T, qi) - sympy.diff(V, qi) - coriolis)
    return solve_mass_matrix(mass, rhs, where)


def _number(expr: sympy.Expr, point: dict) -> float:
    """expr at point as a float; NaN where it is not a finite real number."""
    value = complex(expr.xreplace(point).evalf())
    return value.real if abs(value.imag) <= 1e-12 * abs(value) else math.nan


def _point_text(point: dict) -> str:
    return ", ".join(f"{k} = {float(x):.4g}" for k, x in point.items())


def sample_coordinates(coordinates: Sequence, count: int = 16, seed: int = 0) -> list[dict]:
    """Points (symbol -> number) in the coordinates' declared ranges; a coordinate without a
    range is drawn within 1 of its nominal value or declared bound (or of 0)."""
    rng = np.random.default_rng(seed)
    columns = []
    for c in coordinates:
        if c.min is not None and c.max is not None:
            lo, hi = c.min, c.max
        else:
            centre = c.nominal if c.nominal is not None else c.min if c.min is not None else \
                c.max if c.max is not None else 0.0
            lo = centre if c.min is not None else centre - 1.0
            hi = centre if c.max is not None else centre + 1.0
        columns.append(rng.uniform(lo, hi, count))
    return [{c.sym: float(col[k]) for c, col in zip(coordinates, columns)} for k in range(count)]


def check_mass_matrix(mass: sympy.Matrix, samples: Sequence[dict], constants: dict | None = None,
                      where: dict | None = None, what: str = "the mass matrix") -> None:
    """A mass matrix is symmetric and positive definite.

    Symmetry is checked exactly where there are no samples, else at each sample point
    (coordinate symbol -> number, with `constants` for the parameters); positive definiteness at
    the points. Points where an entry is not a finite real number are skipped (they are outside
    the model's domain).
    """
    where, constants = where or {}, constants or {}
    n = mass.rows
    if not samples:
        for i in range(n):
            for j in range(i + 1, n):
                if sympy.expand(mass[i, j] - mass[j, i]) != 0:
                    raise ModelError(f"{what} is not symmetric: entry ({i + 1}, {j + 1}) is {mass[i, j]} but "
                                     f"({j + 1}, {i + 1}) is {mass[j, i]}", **where)
    for point in samples:
        full = {k: sympy.Float(v) for k, v in {**constants, **point}.items()}
        try:
            values = np.array([[_number(mass[i, j], full) for j in range(n)] for i in range(n)])
        except (TypeError, ValueError):   # a symbol the point does not give
            continue
        if not np.all(np.isfinite(values)):
            continue
        scale = float(np.max(np.abs(values))) or 1.0
        gap = np.abs(values - values.T)
        if gap.max() > 1e-9 * scale:
            i, j = np.unravel_index(int(np.argmax(gap)), gap.shape)
            i, j = min(i, j), max(i, j)
            raise ModelError(f"{what} is not symmetric: entry ({i + 1}, {j + 1}) is {mass[i, j]} but "
                             f"({j + 1}, {i + 1}) is {mass[j, i]} ({values[i, j]:.4g} and {values[j, i]:.4g} "
                             f"at {_point_text(point)})", **where)
        low = float(np.linalg.eigvalsh(values)[0])
        if not low > 1e-12 * scale:
            raise ModelError(f"{what} is not positive definite at {_point_text(point)} (its smallest "
                             f"eigenvalue is {low:.4g}): a mass matrix gives every motion a positive "
                             "kinetic energy", **where)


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
