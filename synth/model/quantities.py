"""The unit of every quantity an emitter names, as text, from the model's checked units.

States, inputs, disturbances and parameters have the unit the model declares or the dimensional
check inferred (`model.units`); a derivative of order k is that unit per time unit^k (the
references' derivatives, the disturbances' in dist[] and in the estimator's chains); a gain c_j of
an output of relative degree r is 1/time^(r-j); an estimator's process noise is its quantity's unit
per sqrt(time), its initial std and a measurement's noise the quantity's own unit.  A unit the
model neither declares nor fixes is "" (and shown as nothing).  Declared units keep the model's
spelling, derived ones are written in SI (`m/s^2`).

Example:
    >>> from synth import load_model
    >>> q = QuantityUnits(load_model("examples/hydraulic_cylinder.yaml"))
    >>> q.of("x2"), q.derivative("y", 3), q.derivative("F_d", 1), q.of("U")
    ('m/s', 'm/s^3', 'N/s', '1')
    >>> q.gain(0, 3)
    '1/s^3'
"""
from __future__ import annotations

from fractions import Fraction

from synth.model.units import SECOND, Unit


class QuantityUnits:
    """`of(name)`, `derivative(name, k)`, `gain(order, r)`, `field(field)` as unit text."""

    def __init__(self, model):
        self.model = model
        report = model.units
        self.units: dict[str, Unit] = dict(report.units) if report is not None and report.checked else {}
        self.time = report.time_unit if report is not None else SECOND
        self.checked = bool(self.units)
        self.outputs = {o.name for o in model.outputs}

    def unit(self, name: str) -> Unit | None:
        return self.units.get(name)

    def of(self, name: str) -> str:
        u = self.units.get(name)
        return "" if u is None else str(u)

    def derivative(self, name: str, k: int) -> str:
        """The unit of the k-th time derivative of a quantity ("" where its unit is not known)."""
        u = self.units.get(name)
        if u is None:
            return ""
        if k == 0:
            return str(u)
        return _per_time(u, self.time, Fraction(k))

    def gain(self, order: int, r: int) -> str:
        """The unit of gain c_order of an output of relative degree r: 1/time^(r - order)."""
        if not self.checked:
            return ""
        return (self.time ** Fraction(order - r)).si()

    def per_sqrt_time(self, name: str, k: int = 0) -> str:
        """A process noise: the unit of the k-th derivative of `name` per sqrt(time)."""
        u = self.units.get(name)
        if u is None:
            return ""
        return _per_time(u, self.time, Fraction(k) + Fraction(1, 2))

    def z(self, design, name: str) -> tuple[str, int]:
        """(quantity, derivative order) of an estimator entry: a state, an estimated parameter, or
        entry k of a disturbance's chain (`F_d_1`: F_d's first derivative)."""
        if name in self.units or name in {s.name for s in self.model.states}:
            return name, 0
        base, _, order = name.rpartition("_")
        if base and order.isdigit() and base in {d.name for d in self.model.disturbances}:
            return base, int(order)
        return name, 0

    def z_unit(self, design, name: str) -> str:
        base, k = self.z(design, name)
        return self.derivative(base, k)

    def measurement(self, name: str) -> str:
        u = self.units.get(f"measurements.{name}")
        return "" if u is None else str(u)

    def bracket(self, text: str) -> str:
        """` [unit]` for a comment, nothing where the unit is not known."""
        return f" [{text}]" if text else ""


def _per_time(u: Unit, time: Unit, k: Fraction) -> str:
    """u per time^k: `N/s`, `rad/s^2` where u is one simple unit as written, else in SI."""
    import re
    text, t = str(u), str(time)
    if re.fullmatch(r"[A-Za-z\u00b5\u03a9]+", text) and re.fullmatch(r"[A-Za-z]+", t) and text not in ("1", "-"):
        power = "" if k == 1 else f"^{k}" if k.denominator == 1 else f"^({k})"
        return f"{text}/{t}{power}"
    return (u * time ** -k).si()
