"""The candidates `synth design` starts from: the given poles scaled, pole families, and the
controller's free choices.

A candidate is one vector z: each output's poles in the unconstrained coordinates of
`design.poles` (log a, log b, logit t), then each free choice of the controller's model
(`controller.model` parameters with a range) as the logit of its position in the range (on a log
scale where the range is positive).

* `scaled_grid`: the given poles with their real poles and their pairs slowed or sped up and the
  pairs turned to other angles (the grid `synth design` always had);
* `family_grid`: poles from a bandwidth w and a shape, whatever the given ones: a real pole at
  ratio x w for an odd order and pairs of magnitude w at an angle from the negative real axis, w on a
  geometric grid bounded by what the loop can carry (`bandwidth_bounds`: the sample time and the
  slowest declared actuator lag above, the scenarios' duration below);
* each choice at its start, its min and its max.

Example:
    >>> lo, hi = bandwidth_bounds(0.001, 0.002, 3.0)
    >>> round(lo, 3), round(hi, 1)
    (1.667, 500.0)
    >>> c = Choice("v_s", 0.01, 0.2)
    >>> round(c.decode(c.encode(0.05)), 12)
    0.05
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from synth.design.poles import encode_poles, pole_parameters

#: factors the scaled grid applies to the given real poles and, separately, to the pairs: a slower
#: real pole with faster pairs is where a sampled hydraulic loop finds its margin
GRID_REAL = (0.25, 0.35, 0.5, 0.7, 1.0)
GRID_PAIR = (0.25, 0.35, 0.5, 0.7, 1.0, 1.4, 2.0, 2.8)
#: angles (degrees from the negative real axis) the grids also give the pairs: a sampled loop with a
#: lagging actuator keeps its margin at fast, lightly damped pairs (the hydraulic example's 45
#: degrees are unstable at twice the speed, 65-70 degrees are not)
GRID_ANGLE = (30.0, 55.0, 70.0)
#: bandwidths of the family grid (geometric between the bounds)
FAMILY_BANDWIDTHS = 8
#: the real pole of an odd order at these multiples of the bandwidth
FAMILY_RATIOS = (0.5, 1.0, 2.0)
#: the family grid's pair angles: nearly real (two equal poles), then GRID_ANGLE
FAMILY_ANGLES = (0.1, 45.0, 70.0)
#: the fastest bandwidth the family grid tries, times the sample time (the example's pairs run at
#: 1.07 / T) and times the slowest declared lag of an input
BANDWIDTH_PER_SAMPLE = 1.5
BANDWIDTH_PER_LAG = 1.0
#: the slowest bandwidth: this many time constants within the shortest scenario, and at most this
#: factor below the fastest
SETTLE_TIME_CONSTANTS = 5.0
BANDWIDTH_SPAN = 300.0


@dataclass(frozen=True)
class Choice:
    """A parameter of the controller's model whose value the design chooses in [lo, hi]."""
    name: str
    lo: float
    hi: float

    @property
    def logarithmic(self) -> bool:
        return self.lo > 0

    def _position(self, value: float) -> float:
        if self.logarithmic:
            return math.log(value / self.lo) / math.log(self.hi / self.lo)
        return (value - self.lo) / (self.hi - self.lo)

    def encode(self, value: float) -> float:
        """The unconstrained coordinate of a value (the logit of its position, kept off the ends)."""
        s = min(max(self._position(value), 1e-3), 1 - 1e-3)
        return math.log(s / (1 - s))

    def decode(self, z: float) -> float:
        s = 1.0 / (1.0 + math.exp(-z))
        return self.lo * (self.hi / self.lo) ** s if self.logarithmic else self.lo + s * (self.hi - self.lo)

    def rounded(self, value: float) -> float:
        """Three significant digits, inside the range."""
        return min(max(float(f"{value:.3g}"), self.lo), self.hi)

    @property
    def middle(self) -> float:
        return math.sqrt(self.lo * self.hi) if self.logarithmic else (self.lo + self.hi) / 2

    def grid(self, start: float) -> tuple[float, ...]:
        """Where the family grid puts this choice: its start, the middle of its range, its ends."""
        return tuple(dict.fromkeys((start, self.middle, self.lo, self.hi)))


def bandwidth_bounds(sample_time: float, lag: float, duration: float) -> tuple[float, float]:
    """(slowest, fastest) bandwidth [rad per time unit] the family grid spans: the fastest a sampled
    loop behind its slowest declared lag can carry, the slowest that settles within the shortest
    scenario (at most BANDWIDTH_SPAN below the fastest)."""
    hi = BANDWIDTH_PER_SAMPLE / sample_time
    if lag > 0:
        hi = min(hi, BANDWIDTH_PER_LAG / lag)
    lo = max(SETTLE_TIME_CONSTANTS / duration, hi / BANDWIDTH_SPAN) if duration > 0 else hi / BANDWIDTH_SPAN
    return min(lo, hi), hi


def scaled(values: list[float], r: int, real: float, pair: float, angle: float | None = None) -> list[float]:
    """Pole parameters with the real pole's magnitude and the pairs' magnitudes scaled, the pairs at
    `angle` degrees from the negative real axis (None: their own)."""
    out, k = [], 0
    if r % 2:
        out.append(values[0] * real)
        k = 1
    for b, t in zip(values[k::2], values[k + 1::2]):
        out += [b * pair, t if angle is None else math.radians(angle)]
    return out


def family(r: int, bandwidth: float, angle: float, ratio: float) -> list[float]:
    """Pole parameters of one family member: a real pole at ratio x bandwidth (odd r), pairs of
    magnitude `bandwidth` at `angle` degrees."""
    out = [ratio * bandwidth] if r % 2 else []
    return out + [bandwidth, math.radians(angle)] * (r // 2)


def scaled_grid(given, outputs, choice_start) -> list[np.ndarray]:
    """The given poles (per output name) scaled by GRID_REAL x GRID_PAIR at their own angle and at
    GRID_ANGLE, the choices at their start; each candidate once."""
    values = [pole_parameters(given[name]) for name, _ in outputs]
    out, seen = [], set()
    for angle in (None,) + GRID_ANGLE:
        for real in GRID_REAL:
            for pair in GRID_PAIR:
                z = np.concatenate([encode_poles(scaled(v, r, real, pair, angle), r)
                                    for v, (_, r) in zip(values, outputs)] + [choice_start])
                if tuple(z) not in seen:   # no real pole (an even order): the real factor changes nothing
                    seen.add(tuple(z))
                    out.append(z)
    return out


def family_grid(outputs, bounds: tuple[float, float], choice_start) -> list[np.ndarray]:
    """Every output's poles from one family member (the same bandwidth and shape for each, a start the
    search then moves apart), over FAMILY_BANDWIDTHS bandwidths x FAMILY_ANGLES x FAMILY_RATIOS (the
    ratio only where an order is odd), the choices at their start (`choice_grid` varies them)."""
    lo, hi = bounds
    widths = np.geomspace(hi, lo, FAMILY_BANDWIDTHS) if hi > lo else np.array([hi])
    odd = any(r % 2 for _, r in outputs)
    paired = any(r > 1 for _, r in outputs)
    shapes = itertools.product(FAMILY_ANGLES if paired else (0.1,), FAMILY_RATIOS if odd else (1.0,))
    out, seen = [], set()
    for (angle, ratio), w in itertools.product(list(shapes), widths):
        z = np.concatenate([encode_poles(family(r, float(w), angle, ratio), r) for _, r in outputs]
                           + [choice_start])
        if tuple(z) not in seen:
            seen.add(tuple(z))
            out.append(z)
    return out


def choice_grid(candidates, n_poles: int, choices: tuple[Choice, ...], start) -> list[np.ndarray]:
    """Each candidate's poles with every combination of the choices at their start, middle and ends."""
    combos = list(itertools.product(*[c.grid(v) for c, v in zip(choices, start)]))
    out, seen = [], set()
    for z in candidates:
        for picked in combos:
            w = np.concatenate([z[:n_poles], [c.encode(v) for c, v in zip(choices, picked)]])
            if tuple(w) not in seen:
                seen.add(tuple(w))
                out.append(w)
    return out
