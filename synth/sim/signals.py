"""Scenario signals: references and disturbances of t, their derivatives, and the estimator.

Exact derivatives are taken symbolically from the scenario's expressions and
evaluated with NumPy.  `estimated` derivatives come from a discrete
state-variable filter on the sampled disturbance, as a testbed with a force
sensor has to do: the filter H(s) = w^n / (s + w)^n with n = rho~ + 1,
discretized exactly for the samples joined by straight lines, with its corner
w = (pi / T) / 5 (a fifth of the Nyquist frequency: 157 rad/s at T = 4 ms).
The controller gets the raw sample as the order-0 value and the filter's
internal derivatives as the higher orders.

Example:
    >>> import numpy as np
    >>> round(filter_corner(0.004), 1)
    157.1
"""
from __future__ import annotations

import math

import numpy as np
import sympy

from synth.model.time_signals import T_SYM, derivative_functions  # noqa: F401 (the simulation reads them here)


def _expm(a: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a Taylor series (small matrices)."""
    norm = np.linalg.norm(a, 1)
    squarings = max(0, int(math.ceil(math.log2(norm / 0.25)))) if norm > 0.25 else 0
    scaled = a / 2 ** squarings
    result = np.eye(len(a))
    term = np.eye(len(a))
    for k in range(1, 20):
        term = term @ scaled / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


def filter_corner(period: float) -> float:
    """The estimator's corner frequency for a sample period: a fifth of Nyquist [rad/s]."""
    return math.pi / period / 5.0


def estimate_derivatives(samples: np.ndarray, period: float, order: int) -> np.ndarray:
    """Columns: the raw samples, then estimates of derivatives 1..order (state-variable filter).

    The filter starts at rest at the first sample (all derivatives zero).
    """
    samples = np.asarray(samples, dtype=float)
    if order == 0:
        return samples[:, None].copy()
    n = order + 1
    w = filter_corner(period)
    poly = np.poly(np.full(n, -w)).real  # s^n + a_{n-1} s^{n-1} + ... + a_0
    a = np.diag(np.ones(n - 1), 1)
    a[-1, :] = -poly[::-1][:-1]
    # Exact discretization for the signal interpolated linearly between samples:
    # the augmented state (z, d, d-dot) with d-dot constant over the period.
    aug = np.zeros((n + 2, n + 2))
    aug[:n, :n] = a
    aug[n - 1, n] = poly[-1]
    aug[n, n + 1] = 1.0
    e = _expm(aug * period)
    phi, g_value, g_slope = e[:n, :n], e[:n, n], e[:n, n + 1]
    z = np.zeros(n)
    z[0] = samples[0]
    out = np.empty((len(samples), order + 1))
    previous = samples[0]
    for k, value in enumerate(samples):
        z = phi @ z + g_value * previous + g_slope * (value - previous) / period
        previous = value
        out[k, 0] = value
        out[k, 1:] = z[1:]
    return out
