"""Gains of the tracking-error ODEs: poles to coefficients, and the sampled-loop check, exactly.

Per output the error obeys e^(r) + c_{r-1} e^(r-1) + ... + c_0 e = 0.  Poles
are turned into the c_j (complex ones in conjugate pairs, all in the open left
half plane).  With a sample time, the error dynamics are checked as a chain of
r integrators driven through a zero-order hold by the sampled feedback
-sum c_j e^(j): the eigenvalues of that discrete loop must lie inside the unit
circle.

Everything here is exact, so the numbers a build writes do not depend on the
machine: a pole is the decimal it was written as (the shortest decimal that
gives its double), the coefficients are the product of the pole factors in
rational arithmetic, rounded once to the nearest double; stability (Hurwitz,
inside the unit circle) is decided by Routh's test on rational numbers, and the
sampled eigenvalues' magnitudes come from the exact loop matrix (mpmath's QR
iteration in 40 digits, computed on integers: the same on every machine).

Example:
    >>> coefficients_from_poles([-300, -50+50j, -50-50j])
    (1500000.0, 35000.0, 400.0)
    >>> coefficients_from_poles([-107, "-80.1+80j", "-80.1-80j"])[0]    # 107 * 12816.01, not 1371313.0699999998
    1371313.07
    >>> [round(m, 2) for m in sampled_eigenvalue_magnitudes((1.5e6, 35000.0, 400.0), 0.004)]
    [0.82, 0.82, 0.5]
"""
from __future__ import annotations

import math
from fractions import Fraction
from typing import Sequence

from synth.errors import LawError

#: larger coefficients leave no headroom for the products of the law in double precision
MAX_COEFFICIENT = 1e150


def decimal(value: float) -> Fraction:
    """The exact value of the shortest decimal that gives the double `value` (what was written)."""
    return Fraction(repr(float(value)))


def coefficients_from_poles(poles: Sequence[complex | str]) -> tuple[float, ...]:
    """(c_0, ..., c_{r-1}) of prod (s - p), exact and rounded once; poles must be stable and closed
    under conjugation."""
    poles = [complex(p.replace(" ", "")) if isinstance(p, str) else complex(p) for p in poles]
    for p in poles:
        if p.real >= 0:
            raise LawError(f"pole {_fmt(p)} is not stable (its real part must be negative)")
    factors = []
    remaining = list(poles)
    while remaining:
        p = remaining.pop(0)
        re = decimal(p.real)
        if abs(p.imag) > 1e-12 * max(1.0, abs(p)):
            match = [q for q in remaining if abs(q - p.conjugate()) <= 1e-9 * max(1.0, abs(p))]
            if not match:
                raise LawError(f"complex pole {_fmt(p)} needs its conjugate {_fmt(p.conjugate())}")
            remaining.remove(match[0])
            im = decimal(abs(p.imag))
            factors.append([re * re + im * im, -2 * re, Fraction(1)])     # s^2 - 2 Re p s + |p|^2
        else:
            factors.append([-re, Fraction(1)])                            # s - p
    poly = [Fraction(1)]
    for f in factors:
        poly = _multiply(poly, f)
    if any(abs(c) > MAX_COEFFICIENT for c in poly):
        raise LawError(f"the error-ODE coefficients overflow (beyond {MAX_COEFFICIENT:g}): the poles are too "
                       "fast for double precision")
    return tuple(float(c) for c in poly[:-1])


def _multiply(a: list[Fraction], b: list[Fraction]) -> list[Fraction]:
    """Product of two polynomials, coefficients lowest order first."""
    out = [Fraction(0)] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        for j, y in enumerate(b):
            out[i + j] += x * y
    return out


def _check_finite(coefficients: Sequence[float]) -> None:
    if not all(math.isfinite(c) and abs(c) <= MAX_COEFFICIENT for c in coefficients):
        raise LawError(f"the error-ODE coefficients overflow (beyond {MAX_COEFFICIENT:g}): the poles are too "
                       "fast for double precision")


def check_coefficients(coefficients: Sequence[float]) -> None:
    """Coefficients given directly must make the error ODE Hurwitz-stable (decided exactly)."""
    _check_finite(coefficients)
    monic = [Fraction(c) for c in coefficients] + [Fraction(1)]
    if not hurwitz(monic):
        import numpy as np
        roots = np.roots([1.0] + list(coefficients)[::-1])
        worst = complex(max(roots, key=lambda r: r.real))
        raise LawError("coefficients give an unstable error ODE (root "
                       f"{_fmt(worst)}); all roots need negative real parts")


def hurwitz(poly: Sequence[Fraction]) -> bool:
    """Do all roots of the polynomial (coefficients lowest order first, exact) have negative real
    parts?  Routh's test; a zero in the first column (a root on the axis, or a pair mirrored about
    it) counts as not stable."""
    coeffs = list(reversed([Fraction(c) for c in poly]))          # highest order first
    while coeffs and coeffs[0] == 0:
        coeffs.pop(0)
    if len(coeffs) <= 1:
        return bool(coeffs)
    if coeffs[0] < 0:
        coeffs = [-c for c in coeffs]
    rows = [coeffs[0::2], coeffs[1::2]]
    for _ in range(len(coeffs) - 2):
        upper, lower = rows[-2], rows[-1]
        if not lower or lower[0] <= 0:
            return False
        width = max(len(upper) - 1, 0)
        nxt = [(lower[0] * (upper[i + 1] if i + 1 < len(upper) else 0)
                - upper[0] * (lower[i + 1] if i + 1 < len(lower) else 0)) / lower[0] for i in range(width)]
        rows.append(nxt)
    return all(r and r[0] > 0 for r in rows)


def sampled_loop_matrix(coefficients: Sequence[float], period: float) -> list[list[Fraction]]:
    """The r-integrator chain under sampled feedback -c e with zero-order hold, exactly:
    Ad - Bd c with Ad = e^(A T), Bd its input (rows of rationals).  LawError where an entry is
    beyond double precision (the sample time is too long to check)."""
    r = len(coefficients)
    if not all(math.isfinite(c) for c in coefficients) or not math.isfinite(period):
        raise LawError(f"sample_time {period:g} s is too long to check the sampled loop (it overflows)")
    t = Fraction(period)
    c = [Fraction(v) for v in coefficients]
    fact = [Fraction(math.factorial(k)) for k in range(r + 1)]
    loop = [[(t ** (j - i) / fact[j - i] if j >= i else Fraction(0)) - t ** (r - i) / fact[r - i] * c[j]
             for j in range(r)] for i in range(r)]
    if any(abs(v) > MAX_ENTRY for row in loop for v in row):
        raise LawError(f"sample_time {period:g} s is too long to check the sampled loop (it overflows)")
    return loop


#: entries of the sampled loop beyond this are beyond what the loop's doubles can hold
MAX_ENTRY = 1e300


def sampled_loop_polynomial(coefficients: Sequence[float], period: float) -> list[Fraction]:
    """The characteristic polynomial (lowest order first, monic, exact) of `sampled_loop_matrix`."""
    return _charpoly(sampled_loop_matrix(coefficients, period))


def _charpoly(a: list[list[Fraction]]) -> list[Fraction]:
    """det(z I - A) by Faddeev-LeVerrier in rational arithmetic (lowest order first)."""
    n = len(a)
    coeffs = [Fraction(0)] * (n + 1)
    coeffs[n] = Fraction(1)
    m = [[Fraction(0)] * n for _ in range(n)]
    for k in range(1, n + 1):
        # M_k = A M_{k-1} + c_{n-k+1} I
        am = [[sum(a[i][l] * m[l][j] for l in range(n)) for j in range(n)] for i in range(n)]
        m = [[am[i][j] + (coeffs[n - k + 1] if i == j else 0) for j in range(n)] for i in range(n)]
        amk = [[sum(a[i][l] * m[l][j] for l in range(n)) for j in range(n)] for i in range(n)]
        coeffs[n - k] = -sum(amk[i][i] for i in range(n)) / k
    return coeffs


def schur_stable(poly: Sequence[Fraction]) -> bool:
    """Do all roots of the polynomial (lowest order first, exact) lie strictly inside the unit
    circle?  The bilinear map z = (1 + s) / (1 - s) takes the disc to the left half plane:
    Routh's test on (1 - s)^n p((1 + s) / (1 - s))."""
    n = len(poly) - 1
    total = [Fraction(0)] * (n + 1)
    for k, ck in enumerate(poly):
        term = [Fraction(ck)]
        for _ in range(k):
            term = _multiply(term, [Fraction(1), Fraction(1)])       # (1 + s)^k
        for _ in range(n - k):
            term = _multiply(term, [Fraction(1), Fraction(-1)])      # (1 - s)^(n - k)
        total = [a + b for a, b in zip(total, term + [Fraction(0)] * (n + 1 - len(term)))]
    return hurwitz(total)


def sampled_eigenvalue_magnitudes(coefficients: Sequence[float], period: float) -> list[float]:
    """|eigenvalues| of the r-integrator chain under sampled feedback with zero-order hold, largest
    first: the exact matrix's eigenvalues by mpmath's QR iteration in 40 digits, each magnitude
    rounded once to a double."""
    import mpmath
    loop = sampled_loop_matrix(coefficients, period)
    with mpmath.workdps(40):
        m = mpmath.matrix([[mpmath.mpf(v.numerator) / v.denominator for v in row] for row in loop])
        try:
            values = [m[0, 0]] if m.rows == 1 else mpmath.eig(m, left=False, right=False)
        except (ZeroDivisionError, ValueError, mpmath.libmp.NoConvergence):
            raise LawError(f"sample_time {period:g} s is too long to check the sampled loop (its eigenvalues "
                           "do not converge)") from None
        magnitudes = sorted((float(abs(v)) for v in values), reverse=True)
    if not all(math.isfinite(v) for v in magnitudes):
        raise LawError(f"sample_time {period:g} s is too long to check the sampled loop (it overflows)")
    return magnitudes


def sampled_loop_stable(coefficients: Sequence[float], period: float) -> bool:
    """Is the sampled error loop stable (every eigenvalue strictly inside the unit circle)? Exact."""
    return schur_stable(sampled_loop_polynomial(coefficients, period))


def sampled_error_loops(coefficients: Sequence[Sequence[float]], period: float | None):
    """(|eigenvalues| of each output's sampled error loop, whether each is stable), or (None, None)
    without a sample time: what the analysis records of a set of gains and a law given other poles
    (`design.poles.with_poles`) records again."""
    if period is None:
        return None, None
    return (tuple(tuple(sampled_eigenvalue_magnitudes(c, period)) for c in coefficients),
            tuple(sampled_loop_stable(c, period) for c in coefficients))


def _fmt(z: complex) -> str:
    return f"{z.real:g}" if z.imag == 0 else f"{z.real:g}{z.imag:+g}j"


def schedule_weights(t: Sequence[float]) -> list[Fraction]:
    """The weight of each corner of a schedule at the normalized point `t` (t_i in [0, 1]: 0 at
    the min of parameter i, 1 at its max), exactly: corner k weighs prod_i (t_i where bit i of k is
    set, else 1 - t_i), the weights of multilinear interpolation (they sum to 1).

    Example:
        >>> [str(w) for w in schedule_weights([0.25])]
        ['3/4', '1/4']
    """
    out = []
    for k in range(2 ** len(t)):
        w = Fraction(1)
        for i, x in enumerate(t):
            w *= Fraction(x) if k >> i & 1 else 1 - Fraction(x)
        out.append(w)
    return out


def schedule_mixture(corners: Sequence[Sequence[float]], t: Sequence[float]) -> tuple[Fraction, ...]:
    """The coefficients `<name>_step` runs at `t` between the corners' coefficients, exactly."""
    weights = schedule_weights(t)
    return tuple(sum((w * Fraction(c[j]) for w, c in zip(weights, corners)), Fraction(0))
                 for j in range(len(corners[0])))
