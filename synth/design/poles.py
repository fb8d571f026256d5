"""Poles as the design and tuning move them, their gains (`gain_fields`: the params fields of a set of
poles, what tune and the design search set) and a law with other poles (`with_poles`: the shortcut
`shipped.designed_law` takes where only the poles change).

The poles of an output with relative degree r are parametrized as in the
paper: one real pole -a per odd order and complex pairs -b (cos t +- j sin t)
(for r = 3: -a and -b e^(+-jt)), with a, b > 0 and 0 < t < pi/2 kept by
optimizing log a, log b and a logistic angle (`encode_poles`, `decode_poles`).
`with_poles` gives a law the gains of other poles (exact coefficients,
`symbolic.gains`); `round_poles` keeps three significant digits, the precision
a recorded design ships.

Example:
    >>> [round(abs(p), 3) for p in poles_of((300.0, 70.711, 0.7854), 3)]
    [300.0, 70.711, 70.711]
    >>> round_poles((-89.04 + 89.01j,))
    ((-89+89j),)
"""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Mapping

from synth.symbolic.gains import coefficients_from_poles, sampled_error_loops
from synth.symbolic.law import ControlLaw, gain_symbol


def poles_of(params, r: int) -> list[complex]:
    """Poles from (a..., b, t, b, t, ...): real poles -a for an odd r, then pairs -b e^(+-jt)."""
    out: list[complex] = []
    k = 0
    if r % 2:
        out.append(complex(-params[k]))
        k += 1
    while len(out) < r:
        b, t = params[k], params[k + 1]
        out += [complex(-b * math.cos(t), b * math.sin(t)), complex(-b * math.cos(t), -b * math.sin(t))]
        k += 2
    return out


def pole_parameters(poles) -> list[float]:
    """(a..., b, t, ...) of given poles: the real one first, then one of each pair."""
    poles = sorted((complex(p) for p in poles), key=lambda p: (abs(p.imag) > 1e-9, -p.imag))
    out: list[float] = []
    reals = [p for p in poles if abs(p.imag) <= 1e-9]
    pairs = [p for p in poles if p.imag > 1e-9]
    if len(reals) % 2:
        out.append(-reals.pop(0).real)
    for a, b in zip(reals[::2], reals[1::2]):   # two real poles as a pair with a small angle
        out += [math.sqrt(a.real * b.real), 1e-3]
    for p in pairs:
        out += [abs(p), math.atan2(p.imag, -p.real)]
    return out


def encode_poles(values: list[float], r: int) -> list[float]:
    """The unconstrained coordinates of pole parameters: log a, log b, logit of the angle."""
    z, k = [], 0
    if r % 2:
        z.append(math.log(values[0]))
        k = 1
    for b, t in zip(values[k::2], values[k + 1::2]):
        t = min(max(t, 1e-3), math.pi / 2 - 1e-3)
        z += [math.log(b), math.log(t / (math.pi / 2 - t))]
    return z


def decode_poles(z, r: int) -> list[float]:
    """Pole parameters from their unconstrained coordinates (the inverse of `encode_poles`)."""
    values, k = [], 0
    if r % 2:
        values.append(math.exp(z[0]))
        k = 1
    for lb, lt in zip(z[k::2], z[k + 1::2]):
        values += [math.exp(lb), (math.pi / 2) / (1 + math.exp(-lt))]
    return values


def round_poles(poles, digits: int = 3) -> tuple[complex, ...]:
    """Each pole's real and imaginary part to `digits` significant digits (decimal, exactly as it
    will be written), the pairs kept conjugate; a pair whose imaginary part is below the last digit
    of its magnitude is a double real pole (-4.01, -4.01, not -4.01+7.43e-05j).

    Example:
        >>> round_poles((-4.0123 + 7.43e-05j, -4.0123 - 7.43e-05j, -3.14159))
        ((-4.01+0j), (-4.01+0j), (-3.14+0j))
    """
    def sig(v: float) -> float:
        return 0.0 if v == 0 else float(f"{v:.{digits}g}")

    def imag(p: complex) -> float:
        return 0.0 if abs(p.imag) < 0.5 * 10.0 ** (math.floor(math.log10(abs(p))) - digits + 1) else sig(p.imag)
    return tuple(complex(sig(p.real), imag(p)) for p in poles)


def gain_fields(poles: Mapping[str, tuple[complex, ...]], namer=gain_symbol) -> dict[str, float]:
    """The params fields (c<j>_<output>, or as `namer` names them: `step_gain_symbol`) of these poles."""
    return {str(namer(n, j)): c for n, p in poles.items() for j, c in enumerate(coefficients_from_poles(p))}


def with_poles(law: ControlLaw, poles: Mapping[str, tuple[complex, ...]]) -> ControlLaw:
    """The law with these poles: its gain values, the analysis' gains and the model's controller."""
    a = law.analysis
    names = [o.name for o in a.outputs]
    coefficients = tuple(coefficients_from_poles(poles[n]) for n in names)
    sampled, stable = sampled_error_loops(coefficients, a.gains.sample_time)
    gains = replace(a.gains, coefficients=coefficients, poles=tuple(tuple(poles[n]) for n in names),
                    sampled_magnitudes=sampled, sampled_stable=stable)
    model = replace(a.model, controller=replace(a.model.controller, poles={n: tuple(poles[n]) for n in names}))
    analysis = replace(a, model=model, gains=gains)
    values = {(n, j): c for n, cs in zip(names, coefficients) for j, c in enumerate(cs)}
    return replace(law, analysis=analysis, gains=tuple(replace(g, value=values[(g.output, g.order)]) for g in law.gains))
