"""Dimensional analysis of a model: every equation's units checked, the missing ones inferred.

Each expression gets a unit from its symbols' (`model.units`): a product multiplies them, a
power raises them (sqrt(Pa) is Pa^(1/2)), and these must agree, scale included (mm + m is an
error, not a silent conversion):

- the terms of a sum, the two sides of a comparison, the pieces of a Piecewise (so Min and Max);
- the arguments of exp, log, the trigonometric and hyperbolic functions and of a power with a
  symbolic exponent are dimensionless (rad is);
- each state's equation has the unit of the state per time unit (`time_unit:`, s by default);
- a measurement's expression has the measurement's unit; a Lagrangian's kinetic and potential
  energy are in J (kg m^2 per time unit squared, where time is not in s).

A number -- any constant, `2`, `pi`, `exp(1)` -- is dimensionless where it multiplies, and takes
the unit of what it is added to or compared with (`x2 >= 0`, `1 - x/L` for a dimensionless x/L).  A quantity without a declared unit
is an unknown: its unit is inferred where the equations fix it (the cylinder's valve command U is
dimensionless) and reported where they do not.  The constraints are linear in the exponents (and in
the logarithms of the scales), so they are solved exactly by Gaussian elimination over fractions,
in the order the model writes them: the first one that contradicts the others is the error, named
with its two units and its subexpression.  A model that declares no unit at all is not checked.

Example:
    >>> from synth.model.loader import load_model_text
    >>> text = '''
    ... name: lag
    ... states: {x: {unit: m}}
    ... inputs: {u: {}}
    ... outputs: {y: x}
    ... parameters: {a: {value: 2.0}, b: {value: 1.0, unit: m/s}}
    ... dynamics: {x: -a*x + b*u}
    ... '''
    >>> report = load_model_text(text, "lag.yaml").units
    >>> str(report.units["a"]), str(report.units["u"])
    ('1/s', '1')
"""
from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from typing import Mapping

import sympy
from sympy.core.relational import Relational

from synth.errors import ModelError
from synth.model.units import BASE, DIMENSIONLESS, SECOND, Unit, UnitError, parse_unit

#: functions whose argument must be dimensionless (and whose value is)
_DIMENSIONLESS_FUNCTIONS = (sympy.exp, sympy.log, sympy.sin, sympy.cos, sympy.tan, sympy.atan, sympy.sinh,
                            sympy.cosh, sympy.tanh, sympy.asin, sympy.acos, sympy.asinh, sympy.acosh,
                            sympy.atanh)
JOULE = "J"


class UnitMismatch(ModelError):
    """Two units that must agree do not (or an argument that must be dimensionless is not)."""


@dataclass(frozen=True)
class UnitReport:
    """The units of a model's quantities: declared, inferred by the equations, or not fixed by them."""
    units: Mapping[str, Unit]
    inferred: Mapping[str, Unit] = field(default_factory=dict)
    undetermined: tuple[str, ...] = ()
    #: (key, the value as written, the value in the declared unit, the unit)
    conversions: tuple[tuple[str, str, float, str], ...] = ()
    time_unit: Unit = SECOND
    #: False where the model declares no unit at all (nothing was checked)
    checked: bool = True

    def of(self, name: str) -> str:
        """The unit of a quantity as text ("" where it has none)."""
        u = self.units.get(name)
        return "" if u is None else str(u)


@dataclass(frozen=True)
class _Term:
    """A unit times unknown units raised to powers; `literal` marks a bare number."""
    unit: Unit
    powers: tuple[tuple[str, Fraction], ...] = ()
    literal: bool = False

    def __mul__(self, other: "_Term") -> "_Term":
        powers = dict(self.powers)
        for name, e in other.powers:
            powers[name] = powers.get(name, Fraction(0)) + e
        return _Term(self.unit * other.unit, tuple((n, e) for n, e in powers.items() if e),
                     self.literal and other.literal)

    def __pow__(self, e: Fraction) -> "_Term":
        return _Term(self.unit ** e, tuple((n, p * e) for n, p in self.powers if p * e), self.literal)

    def inverse(self) -> "_Term":
        return self ** Fraction(-1)


_NUMBER = _Term(DIMENSIONLESS, (), True)


class _System:
    """Linear constraints on the unknown units (exponents of the base dimensions and the log of the
    scale), in echelon form as they come: `add` raises where a new one contradicts the others."""

    def __init__(self):
        #: pivot name -> (coefficients, dims, scale): u_pivot^1 * prod u^c = unit(dims, scale)
        self.rows: dict[str, tuple[dict[str, Fraction], tuple[Fraction, ...], sympy.Expr]] = {}

    def reduce(self, coeffs: dict[str, Fraction], dims: tuple, scale):
        coeffs = dict(coeffs)
        changed = True
        while changed:
            changed = False
            for pivot, (row, rdims, rscale) in self.rows.items():
                c = coeffs.get(pivot)
                if not c:
                    continue
                for name, v in row.items():
                    coeffs[name] = coeffs.get(name, Fraction(0)) - c * v
                coeffs.pop(pivot, None)
                coeffs = {n: v for n, v in coeffs.items() if v}
                dims = tuple(a - c * b for a, b in zip(dims, rdims))
                scale = scale / rscale ** sympy.Rational(c.numerator, c.denominator)
                changed = True
        return coeffs, dims, scale

    def add(self, coeffs: dict[str, Fraction], dims: tuple, scale) -> bool:
        """prod u^coeffs = unit(dims, scale); False where it contradicts what is known."""
        coeffs, dims, scale = self.reduce(coeffs, dims, scale)
        if not coeffs:
            return not any(dims) and sympy.simplify(scale) == 1
        pivot = min(coeffs, key=str)
        c = coeffs[pivot]
        row = {n: v / c for n, v in coeffs.items() if n != pivot}
        inv = Fraction(1) / c
        new = (row, tuple(d * inv for d in dims), scale ** sympy.Rational(inv.numerator, inv.denominator))
        # keep the rows reduced against the new pivot
        for p, (r, rd, rs) in list(self.rows.items()):
            k = r.get(pivot)
            if k:
                merged = dict(r)
                merged.pop(pivot)
                for n, v in row.items():
                    merged[n] = merged.get(n, Fraction(0)) - k * v
                self.rows[p] = ({n: v for n, v in merged.items() if v}, tuple(a - k * b for a, b in zip(rd, new[1])),
                                rs / new[2] ** sympy.Rational(k.numerator, k.denominator))
        self.rows[pivot] = new
        return True

    def value(self, name: str) -> Unit | None:
        """The unit of an unknown where the constraints fix it."""
        row = self.rows.get(name)
        if row is None or row[0]:
            return None
        return Unit(row[2], row[1])


class _Checker:
    def __init__(self, model, declared: Mapping[str, Unit], time_unit: Unit):
        self.model = model
        self.declared = dict(declared)
        self.time = time_unit
        self.system = _System()
        self.definitions: dict[sympy.Symbol, _Term] = {}
        self.def_exprs = {d.sym: d.expr for d in model.definitions}
        self.key = "document"
        self.names = {s.sym: s.name for s in model.states + model.inputs + model.disturbances}
        self.names.update({p.sym: p.name for p in model.parameters})

    # --- the unit of an expression -------------------------------------------------------------
    def term(self, e) -> _Term:
        if e.is_Symbol:
            if e in self.def_exprs:
                if e not in self.definitions:
                    saved = self.key
                    self.key = f"definitions.{e}"
                    self.definitions[e] = self.term(self.def_exprs[e])
                    self.key = saved
                return self.definitions[e]
            name = self.names.get(e, str(e))
            if name == "t":
                return _Term(self.time)
            if name in self.declared:
                return _Term(self.declared[name])
            return _Term(DIMENSIONLESS, ((name, Fraction(1)),))
        if e.is_Number or e.is_NumberSymbol or (isinstance(e, sympy.Expr) and not e.free_symbols):
            return _NUMBER      # a constant, however written (2, pi, exp(1), sqrt(2))
        if e.is_Add:
            return self.same([a for a in e.args], e, "the terms of a sum")
        if e.is_Mul:
            out = _Term(DIMENSIONLESS, (), True)
            for a in e.args:
                out = out * self.term(a)
            return out
        if e.is_Pow:
            base, exp = e.args
            if exp.is_Rational:
                return self.term(base) ** Fraction(int(exp.p), int(exp.q))
            if exp.is_Float:
                return self.term(base) ** Fraction(repr(float(exp)))
            self.dimensionless(base, e, "the base of a power with a variable exponent")
            self.dimensionless(exp, e, "a variable exponent")
            return _Term(DIMENSIONLESS)
        if isinstance(e, sympy.Piecewise):
            for _, cond in e.args:
                self.condition(cond)
            return self.same([v for v, _ in e.args], e, "the pieces of a Piecewise (or a Min, a Max)")
        if isinstance(e, sympy.Abs):
            return self.term(e.args[0])
        if isinstance(e, sympy.sign):
            self.term(e.args[0])
            return _Term(DIMENSIONLESS)
        if isinstance(e, sympy.atan2):
            self.same(list(e.args), e, "the two arguments of atan2")
            return _Term(DIMENSIONLESS)
        if isinstance(e, _DIMENSIONLESS_FUNCTIONS):
            self.dimensionless(e.args[0], e, f"the argument of {type(e).__name__}")
            return _Term(DIMENSIONLESS)
        if isinstance(e, (sympy.Min, sympy.Max)):
            return self.same(list(e.args), e, "the arguments of a Min or Max")
        if isinstance(e, sympy.Function):
            for a in e.args:
                self.term(a)
            return _Term(DIMENSIONLESS)
        raise ModelError(f"no unit for {sympy.sstr(e)[:80]}", **self.where())

    def condition(self, c) -> None:
        if isinstance(c, Relational):
            self.same([c.lhs, c.rhs], c, "the two sides of a comparison")
        elif isinstance(c, (sympy.And, sympy.Or, sympy.Not)):
            for a in c.args:
                self.condition(a)

    def same(self, parts, whole, what: str) -> _Term:
        """The common unit of `parts` (numbers take the others'); UnitMismatch where two differ."""
        terms = [(p, self.term(p)) for p in parts]
        anchored = [(p, t) for p, t in terms if not t.literal]
        if not anchored:
            return _NUMBER
        first, t0 = anchored[0]
        for p, t in anchored[1:]:
            self.equal(t0, t, f"{what} in {_short(whole)}: {_short(first)} is in {{a}}, {_short(p)} in {{b}}")
        return t0

    def dimensionless(self, part, whole, what: str) -> None:
        t = self.term(part)
        if not t.literal:
            self.equal(t, _Term(DIMENSIONLESS), f"{what} must be dimensionless, but {_short(part)} is in {{a}}"
                                                f" (in {_short(whole)})")

    def equal(self, a: _Term, b: _Term, message: str) -> None:
        """Constrain a = b; a located UnitMismatch naming both units where they cannot agree."""
        ratio = a * b.inverse()
        coeffs = dict(ratio.powers)
        dims = tuple(-d for d in ratio.unit.dims)
        if self.system.add(coeffs, dims, 1 / ratio.unit.scale):
            return
        ua, ub = self.show(a), self.show(b)
        text = message.format(a=ua, b=ub)
        factor = ""
        sa, sb = self.known(a), self.known(b)
        if sa is not None and sb is not None and sa.same_dimension(sb):
            r = sympy.simplify(sa.scale / sb.scale)
            factor = f": the same dimension, scales apart by a factor {_number(r)} (a unit is not converted " \
                     "inside an equation: write both in one unit)"
        raise UnitMismatch(text + factor, **self.where())

    def known(self, t: _Term) -> Unit | None:
        unit = t.unit
        for name, e in t.powers:
            v = self.system.value(name)
            if v is None:
                return None
            unit = unit * (v ** e)
        return unit

    def show(self, t: _Term) -> str:
        u = self.known(t)
        if u is not None:
            return _unit_text(u, t)
        names = ", ".join(n for n, _ in t.powers)
        return f"{t.unit} times the units of {names} (not fixed)"

    def where(self) -> dict:
        return self.model.where(self.key)


def _unit_text(u: Unit, t: _Term) -> str:
    """The unit as the model writes it where the term is one declared unit, else its SI form."""
    if not t.powers and t.unit.text:
        return t.unit.text
    return u.si()


def _short(e) -> str:
    text = sympy.sstr(e)
    return text if len(text) <= 60 else text[:57] + "..."


def _number(r) -> str:
    """A factor as a reader takes it in: 1000, 1/60 (0.0166667), and 0.0174533 for pi/180 (a long fraction)."""
    if r.is_Rational and len(str(r)) <= 24:
        return str(r) if r.q == 1 else f"{r} ({float(r):.6g})"
    return f"{float(r):.6g}"


def declared_units(model) -> tuple[dict[str, Unit], list[tuple[str, str]]]:
    """(name -> unit for every quantity with a unit, [(key, text)] of the units written)."""
    out, written = {}, []
    groups = (("states", model.states), ("inputs", model.inputs), ("disturbances", model.disturbances),
              ("parameters", model.parameters))
    for section, items in groups:
        for item in items:
            if item.unit:
                written.append((f"{section}.{item.name}.unit", item.unit))
                out[item.name] = _parse(item.unit, model, f"{section}.{item.name}")
    for mm in model.measurements:
        if mm.unit:
            written.append((f"measurements.{mm.name}.unit", mm.unit))
            out[f"measurements.{mm.name}"] = _parse(mm.unit, model, f"measurements.{mm.name}")
    return out, written


def _parse(text: str, model, key: str) -> Unit:
    try:
        return parse_unit(text)
    except UnitError as exc:
        where = model.where(f"{key}.unit")
        raise ModelError(str(exc), **where) from None


def check_units(model, energies=(), conversions=(), time_unit: str = "s") -> UnitReport:
    """The units of `model` checked and completed (see the module doc).  `energies` are the
    (key, expression) of a Lagrangian's kinetic and potential energy; `conversions` the values the
    loader converted from quantities."""
    declared, written = declared_units(model)
    # s needs no registry: a model without units never loads pint
    time = SECOND if time_unit in ("", "s") else _parse(time_unit, model, "time_unit")
    if not written:
        return UnitReport({}, checked=False, time_unit=time, conversions=tuple(conversions))
    c = _Checker(model, declared, time)
    for d in model.definitions:
        c.key = f"definitions.{d.name}"
        c.term(d.sym)
    # a Lagrangian's energies first: the equations of its velocities come from them
    # an energy is in J where time is in s, in kg m^2 per time unit squared otherwise; a model whose
    # time is a pure number is nondimensional and has no joule
    for key, expr in energies if not time.dimensionless else ():
        energy = parse_unit(JOULE) * (SECOND / time) ** 2
        c.key = key
        t = c.term(expr)
        if not t.literal:
            c.equal(t, _Term(energy), f"an energy must be in {energy if time.same(SECOND) else energy.si()}: "
                                      f"{_short(expr)} is in {{a}}")
    for s, f in zip(model.states, model.dynamics):
        c.key = f"dynamics.{s.name}"
        rate = c.term(f)
        state = c.term(s.sym) * _Term(time).inverse()
        if not rate.literal:
            c.equal(rate, state, f"the equation of {s.name} must be in the unit of {s.name} per {time}: it is in "
                                 "{a}, and " + s.name + " per " + str(time) + " is {b}")
    for o in model.outputs:
        c.key = f"outputs.{o.name}"
        c.term(o.expr)
    for mm in model.measurements:
        c.key = f"measurements.{mm.name}"
        t = c.term(mm.expr)
        if f"measurements.{mm.name}" in declared and not t.literal:
            c.equal(t, _Term(declared[f"measurements.{mm.name}"]),
                    f"the expression of {mm.name} is in {{a}}, its unit is {{b}}")
    units = dict(declared)
    inferred = {}
    undetermined = []
    for name in [v.name for v in model.states + model.inputs + model.disturbances] + \
            [p.name for p in model.parameters]:
        if name in declared:
            continue
        v = c.system.value(name)
        if v is None:
            undetermined.append(name)
        else:
            units[name] = inferred[name] = Unit(v.scale, v.dims, v.si())
    for d in model.definitions + model.outputs:
        t = c.definitions.get(d.sym) if d in model.definitions else None
        if t is None:
            c.key = "document"
            t = c.term(d.expr)
        u = c.known(t)
        if u is not None and not t.literal:
            units[d.name] = Unit(u.scale, u.dims, _unit_text(u, t) if not t.powers else u.si())
    return UnitReport(units, inferred, tuple(undetermined), tuple(conversions), time)


__all__ = ["BASE", "UnitMismatch", "UnitReport", "check_units", "declared_units"]
