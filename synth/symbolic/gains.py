"""Gains of the tracking-error ODEs: poles to coefficients, and the sampled-loop check.

Per output the error obeys e^(r) + c_{r-1} e^(r-1) + ... + c_0 e = 0.  Poles
are turned into the c_j (complex ones in conjugate pairs, all in the open left
half plane).  With a sample time, the error dynamics are checked as a chain of
r integrators driven through a zero-order hold by the sampled feedback
-sum c_j e^(j): the eigenvalues of that discrete loop must lie inside the unit
circle.

Example:
    >>> coefficients_from_poles([-300, -50+50j, -50-50j])
    (1500000.0, 35000.0, 400.0)
    >>> [round(m, 2) for m in sampled_eigenvalue_magnitudes((1.5e6, 35000.0, 400.0), 0.004)]
    [0.82, 0.82, 0.5]
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from synth.errors import LawError


def coefficients_from_poles(poles: Sequence[complex]) -> tuple[float, ...]:
    """(c_0, ..., c_{r-1}) of prod (s - p); poles must be stable and closed under conjugation."""
    poles = [complex(p) for p in poles]
    for p in poles:
        if p.real >= 0:
            raise LawError(f"pole {_fmt(p)} is not stable (its real part must be negative)")
    remaining = list(poles)
    while remaining:
        p = remaining.pop(0)
        if abs(p.imag) > 1e-12 * max(1.0, abs(p)):
            match = [q for q in remaining if abs(q - p.conjugate()) <= 1e-9 * max(1.0, abs(p))]
            if not match:
                raise LawError(f"complex pole {_fmt(p)} needs its conjugate {_fmt(p.conjugate())}")
            remaining.remove(match[0])
    with np.errstate(all="ignore"):
        monic = np.real(np.poly(poles))
    coefficients = tuple(float(c) for c in monic[::-1][:-1])
    _check_finite(coefficients)
    return coefficients


def _check_finite(coefficients: Sequence[float]) -> None:
    if not all(math.isfinite(c) and abs(c) <= MAX_COEFFICIENT for c in coefficients):
        raise LawError(f"the error-ODE coefficients overflow (beyond {MAX_COEFFICIENT:g}): the poles are too "
                       "fast for double precision")


#: larger coefficients leave no headroom for the products of the law in double precision
MAX_COEFFICIENT = 1e150


def check_coefficients(coefficients: Sequence[float]) -> None:
    """Coefficients given directly must make the error ODE Hurwitz-stable."""
    _check_finite(coefficients)
    roots = np.roots([1.0] + list(coefficients)[::-1])
    unstable = [r for r in roots if r.real >= 0]
    if unstable:
        raise LawError("coefficients give an unstable error ODE (root "
                       f"{_fmt(complex(unstable[0]))}); all roots need negative real parts")


def sampled_eigenvalue_magnitudes(coefficients: Sequence[float], period: float) -> list[float]:
    """|eigenvalues| of the r-integrator chain under sampled feedback with zero-order hold."""
    r = len(coefficients)
    with np.errstate(all="ignore"):
        a = np.diag(np.ones(r - 1), 1) * period
        ad = sum(np.linalg.matrix_power(a, k) / math.factorial(k) for k in range(r + 1))
        bd = np.array([[np.float64(period) ** (r - i) / math.factorial(r - i)] for i in range(r)])
        loop = ad - bd @ np.array([list(coefficients)])
    if not np.all(np.isfinite(loop)):
        raise LawError(f"sample_time {period:g} s is too long to check the sampled loop (it overflows)")
    return sorted((float(abs(z)) for z in np.linalg.eigvals(loop)), reverse=True)


def _fmt(z: complex) -> str:
    return f"{z.real:g}" if z.imag == 0 else f"{z.real:g}{z.imag:+g}j"
