"""Units as a model writes them, parsed by pint into an exact scale and SI dimensions.

A `Unit` is what one of it is in SI: an exact positive scale (a SymPy number: `mm` is 1/1000,
`bar` 100000, `sqrt(mm)` 10^(-3/2)) and the exponents of the seven SI base dimensions (`m^3/(s
sqrt(Pa))` is m^(7/2) kg^(-1/2)).  Two units are the same when both agree: mm and m have the same
dimension and are not the same unit.  `-`, `1`, `dimensionless` and an empty unit are
dimensionless; `rad` is dimensionless too.  pint reads the units (its registry built once, with
exact fractions), so engineers' units work: `bar`, `mm`, `l/min`, `cm^3`, `N s/m`, `rpm`.  An
offset unit (`degC`) cannot be multiplied and is refused; use `K`.

A parameter's value may be a quantity, `"80 bar"`: `quantity_value` converts it exactly into the
declared unit of the parameter (8000000 for Pa), so the equations, the law and the C keep their
units.

Example:
    >>> parse_unit("mm").scale, parse_unit("mm").same(parse_unit("m"))
    (1/1000, False)
    >>> parse_unit("m^3/(s sqrt(Pa))").dims
    (Fraction(7, 2), Fraction(-1, 2), Fraction(0, 1), Fraction(0, 1), Fraction(0, 1), Fraction(0, 1), Fraction(0, 1))
    >>> quantity_value("2 l/min", parse_unit("m^3/s"))
    Fraction(1, 30000)
"""
from __future__ import annotations

import functools
import re
from dataclasses import dataclass, field
from fractions import Fraction

import sympy

#: the SI base dimensions, in the order of `Unit.dims`
BASE = ("m", "kg", "s", "A", "K", "mol", "cd")
_PINT_BASE = {"meter": 0, "kilogram": 1, "second": 2, "ampere": 3, "kelvin": 4, "mole": 5, "candela": 6}
#: pint base units that are dimensionless for a model's equations
_DIMENSIONLESS_BASE = {"radian", "steradian", "bit", "count", "turn", "degree"}
#: spellings of a dimensionless unit
DIMENSIONLESS_TEXT = {"", "-", "1", "dimensionless", "none", "p.u.", "pu"}
#: a unit string longer than this is refused (a model file is not a place for essays)
MAX_UNIT_LENGTH = 200
#: and no dimension's exponent beyond this
MAX_EXPONENT = 60


class UnitError(ValueError):
    """A unit pint does not know, cannot read, or cannot multiply (an offset unit)."""


@dataclass(frozen=True)
class Unit:
    """An exact scale (the SI value of one of the unit) and the SI dimensions; `text` is how it is written."""
    scale: sympy.Expr
    dims: tuple[Fraction, ...]
    #: as the model writes it (empty for a unit composed from others: shown in SI)
    text: str = field(default="", compare=False)

    def __mul__(self, other: "Unit") -> "Unit":
        if other.scale == 1 and not any(other.dims):
            return self
        if self.scale == 1 and not any(self.dims):
            return other
        return Unit(self.scale * other.scale, tuple(a + b for a, b in zip(self.dims, other.dims)))

    def __truediv__(self, other: "Unit") -> "Unit":
        return self * other ** -1

    def __pow__(self, exponent) -> "Unit":
        e = Fraction(exponent)
        if e == 1:
            return self
        return Unit(self.scale ** sympy.Rational(e.numerator, e.denominator), tuple(a * e for a in self.dims))

    @property
    def dimensionless(self) -> bool:
        return not any(self.dims)

    def same(self, other: "Unit") -> bool:
        """The same unit: the same dimensions and the same scale (exactly)."""
        return self.dims == other.dims and sympy.simplify(self.scale / other.scale) == 1

    def same_dimension(self, other: "Unit") -> bool:
        return self.dims == other.dims

    def si(self) -> str:
        """The unit in SI base units, with its scale where that is not 1: `kg/(m*s^2)`, `1/1000 m`."""
        def power(name, e):
            return name if e == 1 else f"{name}^{_fraction_text(e)}"
        up = [power(n, e) for n, e in zip(BASE, self.dims) if e > 0]
        down = [power(n, -e) for n, e in zip(BASE, self.dims) if e < 0]
        body = "*".join(up) or "1"
        if down:
            body += "/" + (down[0] if len(down) == 1 else "(" + "*".join(down) + ")")
        return body if self.scale == 1 else f"{_scale_text(self.scale)} {body}"

    def __str__(self) -> str:
        return self.text or self.si()


DIMENSIONLESS = Unit(sympy.Integer(1), (Fraction(0),) * len(BASE), "1")
SECOND = Unit(sympy.Integer(1), tuple(Fraction(1) if b == "s" else Fraction(0) for b in BASE), "s")


def _fraction_text(e: Fraction) -> str:
    return str(e.numerator) if e.denominator == 1 else f"({e.numerator}/{e.denominator})"


def _scale_text(scale: sympy.Expr) -> str:
    if scale.is_Rational:
        return str(scale) if scale.q == 1 or len(str(scale)) <= 12 else f"{float(scale):.6g}"
    return f"{float(scale):.6g}"


@functools.lru_cache(maxsize=1)
def registry():
    """pint's registry with exact fractions (built once per process, nothing cached on disk).

    pint fills its cache of every unit's root units when it builds a registry (about 0.12 s of its
    0.25 s here, a twentieth of the reference plant's analysis); the cache starts empty instead and
    fills as units are met (pint looks there first and computes what is missing), so a model pays
    for the dozen units it writes.  The answers are pint's own: tests/test_units.py compares them
    with a registry built the usual way."""
    import pint
    from pint.facets.plain.registry import RegistryCache

    class LazyRegistry(pint.UnitRegistry):
        def _build_cache(self, loaded_files=None) -> None:
            self._cache = RegistryCache()
            self._caches[()] = self._cache
    return LazyRegistry(non_int_type=Fraction, cache_folder=None)


#: spellings of the field that pint reads otherwise or not at all: Modelica's and FMI's `Ohm` (with
#: an SI prefix), and per-unit quantities of power systems (`p.u.`, `pu`: dimensionless; pint would
#: read `pu` as a pico atomic mass unit)
_SPELLINGS = ((re.compile(r"(?<![A-Za-z_])([kMGmuµ]?)Ohm(?![A-Za-z_])"), r"\1ohm"),
              (re.compile(r"(?<![\w.])(?:p\.u\.|pu)(?![\w.])"), "1"))


def _pint_text(text: str) -> str:
    """A unit as pint reads it: `sqrt(X)` as `(X)**(1/2)`, `^` as `**`, the field's spellings
    (`Ohm`, `p.u.`) as pint's."""
    out = text.strip()
    for pattern, replacement in _SPELLINGS:
        out = pattern.sub(replacement, out)
    while True:
        m = re.search(r"\bsqrt\(", out)
        if not m:
            break
        depth, end = 0, None
        for i in range(m.end() - 1, len(out)):
            depth += {"(": 1, ")": -1}.get(out[i], 0)
            if depth == 0:
                end = i
                break
        if end is None:
            raise UnitError(f"unbalanced parentheses in {text!r}")
        out = out[:m.start()] + "(" + out[m.end():end] + ")**0.5" + out[end + 1:]
    return out.replace("^", "**")


@functools.lru_cache(maxsize=512)
def parse_unit(text: str) -> Unit:
    """The unit a model writes (UnitError where pint does not know it or cannot read it)."""
    if not isinstance(text, str):
        raise UnitError(f"a unit is written as text, not {type(text).__name__}")
    if len(text) > MAX_UNIT_LENGTH:
        raise UnitError(f"a unit of more than {MAX_UNIT_LENGTH} characters")
    if text.strip().lower() in DIMENSIONLESS_TEXT:
        return Unit(DIMENSIONLESS.scale, DIMENSIONLESS.dims, text.strip() or "1")
    scale, dims = _base_units(text)
    return Unit(scale, dims, text.strip())


#: a power written in a unit (`^x`, `**x`, `**(x`): read before pint, which raises exact fractions to it
_POWER = re.compile(r"\*\*\s*\(?\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)")


def _largest_power(written: str) -> float:
    """The largest power any name or number of a unit (in pint's spelling) is raised to, the powers of
    the groups around it multiplied in: `(cm^3)^4` gives 12."""
    factor = [1.0] * len(written)
    largest = 1.0
    for m in _POWER.finditer(written):
        power = abs(float(m.group(1)))
        largest = max(largest, power)
        j = m.start() - 1
        while j >= 0 and written[j] == " ":
            j -= 1
        if j >= 0 and written[j] == ")":       # a group: back to its opening parenthesis
            k, depth = j, 0
            while k >= 0:
                depth += {")": 1, "(": -1}.get(written[k], 0)
                if depth == 0:
                    break
                k -= 1
            start = max(k, 0)
        else:                                   # a name or a number
            k = j
            while k >= 0 and (written[k].isalnum() or written[k] in "._"):
                k -= 1
            start = k + 1
        for i in range(start, j + 1):
            factor[i] *= power
    return max([largest] + factor)


def _base_units(text: str) -> tuple[sympy.Expr, tuple[Fraction, ...]]:
    import pint
    ureg = registry()
    written = _pint_text(text)
    # pint raises an exact scale to the power as written (cm^-1e200 is 10^(2e200), and nested powers
    # multiply): refuse a power beyond the bound before pint computes it
    if not _largest_power(written) <= MAX_EXPONENT:
        raise UnitError(f"the unit {text!r} has an exponent beyond {MAX_EXPONENT}")
    try:
        q = ureg.Quantity(Fraction(1), written)
        if not q._ok_for_muldiv():
            raise UnitError(f"'{text}' is an offset unit, which cannot be multiplied: use K")
        base = q.to_base_units()
    except UnitError:
        raise
    except pint.UndefinedUnitError as exc:
        unknown = str(exc).split(' is not defined')[0].strip().strip("'")
        hint = ""
        try:
            spelled = str(ureg.parse_units(unknown, case_sensitive=False))
            if spelled:
                hint = f" (did you mean '{spelled}'? units are case-sensitive)"
        except Exception:   # noqa: BLE001 - no hint then
            pass
        raise UnitError(f"unknown unit '{unknown}' in {text!r}{hint}") from None
    except Exception:   # noqa: BLE001 - pint's parser of a user's text fails in many ways (even assert)
        raise UnitError(f"cannot read the unit {text!r}") from None
    dims = [Fraction(0)] * len(BASE)
    for name, exponent in base.unit_items():
        if name in _DIMENSIONLESS_BASE:
            continue
        if name not in _PINT_BASE:
            raise UnitError(f"the unit {text!r} has the dimension '{name}', which is not an SI base dimension")
        dims[_PINT_BASE[name]] += Fraction(exponent)
    if any(abs(e) > MAX_EXPONENT for e in dims):
        raise UnitError(f"the unit {text!r} has an exponent beyond {MAX_EXPONENT}")
    magnitude = base.magnitude
    if not isinstance(magnitude, Fraction):
        magnitude = Fraction(str(magnitude))
    if magnitude <= 0:
        raise UnitError(f"the unit {text!r} has no positive scale")
    return sympy.Rational(magnitude.numerator, magnitude.denominator), tuple(dims)


#: a number, then a unit
QUANTITY = re.compile(r"^\s*([-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?)\s*([^\s\d.+-].*?)\s*$")


def is_quantity(value) -> bool:
    """Is `value` a number with a unit, as text (`"80 bar"`, not `"1.2e9"`)?"""
    if not isinstance(value, str):
        return False
    try:
        float(value)
        return False
    except ValueError:
        return bool(QUANTITY.match(value))


def split_quantity(text: str) -> tuple[Fraction, str]:
    """(the number exactly, the unit as written) of a quantity."""
    m = QUANTITY.match(text)
    if not m:
        raise UnitError(f"{text!r} is not a number with a unit")
    return Fraction(m.group(1)), m.group(2)


#: temperatures on a scale with an offset, as a value (`"90 degC"`): (offset, factor) with
#: T [K] = (t + offset) * factor, exactly; a unit that multiplies them stays refused
OFFSET_UNITS = {"degC": (Fraction(27315, 100), Fraction(1)), "°C": (Fraction(27315, 100), Fraction(1)),
                "degF": (Fraction(45967, 100), Fraction(5, 9)), "°F": (Fraction(45967, 100), Fraction(5, 9))}


def quantity_value(text: str, unit: Unit) -> Fraction:
    """The value of a quantity written with its unit (`"80 bar"`), exactly, in `unit`; a temperature
    on an offset scale (`"90 degC"`) is converted as a value (363.15 K).

    Example:
        >>> float(quantity_value("90 degC", parse_unit("K"))), float(quantity_value("32 degF", parse_unit("K")))
        (363.15, 273.15)
    """
    number, written = split_quantity(text)
    if written.strip() in OFFSET_UNITS:
        offset, factor = OFFSET_UNITS[written.strip()]
        kelvin = parse_unit("K")
        if not kelvin.same_dimension(unit):
            raise UnitError(f"{text!r} is a temperature, not in the dimension of {unit} ({unit.si()})")
        ratio = kelvin.scale / unit.scale
        if not ratio.is_Rational:
            raise UnitError(f"{text!r} does not convert exactly into {unit}")
        return (number + offset) * factor * Fraction(int(ratio.p), int(ratio.q))
    given = parse_unit(written)
    if not given.same_dimension(unit):
        raise UnitError(f"{text!r} is in {given.si()}, not in the dimension of {unit} ({unit.si()})")
    ratio = given.scale / unit.scale
    if not ratio.is_Rational:
        raise UnitError(f"{text!r} does not convert exactly into {unit}")
    return number * Fraction(int(ratio.p), int(ratio.q))


#: pint's symbols that Modelica spells otherwise (its unit strings are ASCII: `Ohm`, the prefix `u`, `degC`)
_MODELICA_SYMBOLS = (("Ω", "Ohm"), ("µ", "u"), ("μ", "u"), ("°C", "degC"), ("°F", "degF"), ("°", "deg"))


def modelica_unit(text: str) -> str:
    """A unit in Modelica's (and FMI's) unit-string syntax: factors joined by `.`, integer exponents
    written after the symbol, one `/` before a factor or a parenthesized product (`kg.m/s2`,
    `N.s/m`, `1/s3`, `kOhm`); a dimensionless one is "1".  A unit with a fractional power has no
    such form (`m^3/(s sqrt(Pa))`) and is returned as written, as is one pint does not read.

    Example:
        >>> [modelica_unit(t) for t in ("m/s^2", "N s/m", "kg*m^2/(A*s^3)", "1/s^3", "rad/s", "kOhm", "-")]
        ['m/s2', 'N.s/m', 'kg.m2/(A.s3)', '1/s3', 'rad/s', 'kOhm', '1']
        >>> modelica_unit("m^3/(s sqrt(Pa))")
        'm^3/(s sqrt(Pa))'
    """
    written = text.strip()
    if written.lower() in DIMENSIONLESS_TEXT or written in {"1", "-"}:
        return "1"
    try:
        units = registry().parse_units(_pint_text(written))
    except Exception:       # noqa: BLE001 -- pint raises several kinds for text it cannot read
        return written
    if any(Fraction(e).denominator != 1 for e in units._units.values()):
        return written

    def factor(name: str, power: int) -> str:
        symbol = registry().get_symbol(name)
        for theirs, ours in _MODELICA_SYMBOLS:
            symbol = symbol.replace(theirs, ours)
        return symbol + (str(power) if power != 1 else "")
    up = [factor(n, int(e)) for n, e in units._units.items() if e > 0]
    down = [factor(n, -int(e)) for n, e in units._units.items() if e < 0]
    numerator = ".".join(up) or "1"
    if not down:
        return numerator
    return f"{numerator}/{down[0]}" if len(down) == 1 else f"{numerator}/({'.'.join(down)})"
