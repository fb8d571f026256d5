"""Units: every `unit:` parsed, every equation checked, missing units inferred, quantities converted.

The seven mistakes of issue 26 (each a copy of the example with one error people make) are
refused with one located line that names the units; the example itself is accepted with its
valve command inferred dimensionless; `"80 bar"` reaches the C as 8e6 Pa.  A property test draws
random expressions over quantities with random units and checks the checker against an
independent evaluation with pint's own unit arithmetic (exact fractions): a model is accepted
exactly when every definition is consistent, and refused at the first one that is not; and
random units on the example itself (a scale apart, or another dimension) are refused at the first
definition or equation pint finds inconsistent, at its line, and accepted otherwise.
"""
from __future__ import annotations

import functools
import json
import math
import re
from fractions import Fraction

import pytest
import sympy
from hypothesis import assume, given
from hypothesis import strategies as st

import synth
from synth.cli import main
from synth.errors import ModelError, SynthError
from synth.model.dimensions import UnitMismatch
from synth.model.units import BASE, parse_unit, quantity_value

from helpers import CYLINDER, fuzz_settings

TEXT = CYLINDER.read_text()
#: (what was changed, the new text, the key of the error, fragments of its message)
MISTAKES = [
    ("x1: {description: piston position, unit: m,", "x1: {description: piston position, unit: mm,",
     "definitions.V_A", ["m^3", "1/1000 m^3", "factor 1000"]),
    ("x2: ((x3 - x4/phi)*A_A - F_f - F_d)/m_ta", "x2: ((x3 - x4/phi)*A_A - F_f - F_d)",
     "dynamics.x2", ["in N", "m/s^2"]),
    ("c_s:     {value: 0.01,      unit: m/s,", "c_s:     {value: 0.01,      unit: m,",
     "definitions.F_f", ["argument of exp must be dimensionless", "1/s"]),
    ("p0:      {value: 80.0e5,    unit: Pa,", "p0:      {value: 80.0,    unit: bar,",
     "definitions.a1", ["p0 is in bar", "in Pa", "factor 100000"]),
    ("unit: kg, description: total accelerated mass", "unit: kilogramz, description: total accelerated mass",
     "parameters.m_ta.unit", ["unknown unit 'kilogramz'"]),
    ("(f_vi*x2 - F_c - F_s*exp(x2/c_s), x2 < 0))", "((f_vi*x2 - F_c - F_s*exp(x2/c_s))/m_ta, x2 < 0))",
     "definitions.F_f", ["pieces of a Piecewise", "in N", "m/s^2"]),
    ("x3: E_oil/V_A*(-A_A*x2 + B_v*K_v*a1*U)", "x3: E_oil*(-A_A*x2 + B_v*K_v*a1*U)",
     "dynamics.x3", ["the equation of x3", "x3 per s"]),
]


def _line_of(text: str, fragment: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), 1) if fragment in line)


@pytest.mark.parametrize("old,new,key,fragments", MISTAKES, ids=[m[2] + ":" + m[1][:16] for m in MISTAKES])
def test_each_mistake_is_one_located_line_that_names_the_units(old, new, key, fragments, tmp_path, capsys):
    assert TEXT.count(old) == 1
    text = TEXT.replace(old, new)
    path = tmp_path / "cyl.yaml"
    path.write_text(text)
    for argv in (["analyze", str(path)], [str(path), "-o", str(tmp_path / "out")]):
        assert main(argv) == 1
        out, err = capsys.readouterr()
        assert out == "" and err.count("\n") == 1, err
        where = {"definitions.V_A": "V_A:", "definitions.F_f": "F_f:", "definitions.a1": "a1:",
                 "dynamics.x2": "  x2: ((x3", "dynamics.x3": "  x3: E_oil", "parameters.m_ta.unit": "m_ta:"}[key]
        assert err.startswith(f"{path}:{_line_of(text, where)}: {key}: "), err
        for fragment in fragments:
            assert fragment in err, (fragment, err)
    assert not (tmp_path / "out").exists()


def test_the_example_is_consistent_and_its_valve_command_inferred():
    model = synth.load_model(CYLINDER)
    r = model.units
    assert r.checked and r.undetermined == () and {n: str(u) for n, u in r.inferred.items()} == {"U": "1"}
    assert str(r.units["V_A"]) == "m^3" and str(r.units["F_f"]) == "N" and str(r.units["y"]) == "m"
    assert parse_unit(str(r.units["a1"])).same(parse_unit("Pa") ** Fraction(1, 2))


def test_a_quantity_reaches_the_c_in_the_declared_unit(tmp_path, capsys):
    """p0: "80 bar" with unit Pa: 8000000.0 in the params' defaults, listed as a conversion."""
    text = TEXT.replace("p0:      {value: 80.0e5,    unit: Pa,", 'p0:      {value: "80 bar",    unit: Pa,')
    model = synth.load_model_text(text, "cyl.yaml")
    assert [p.value for p in model.parameters if p.name == "p0"] == [8000000.0]
    law = synth.derive_law(synth.analyze(model))
    files = synth.build_files(law)
    source = files["hydraulic_cylinder.c"]
    default = source.split("hydraulic_cylinder_params_default = {")[1].split("};")[0]
    assert "8000000.0,  /* p0 */" in default
    manifest = json.loads(files["manifest.json"])
    assert manifest["units"]["conversions"] == [{"key": "parameters.p0.value", "written": "80 bar",
                                                 "value": 8000000.0, "unit": "Pa"}]
    assert "| `parameters.p0.value` | 80 bar | 8000000.0 | Pa |" in files["report.md"]


def test_engineering_units_convert_exactly():
    assert quantity_value("2 l/min", parse_unit("m^3/s")) == Fraction(1, 30000)
    assert quantity_value("63 mm", parse_unit("m")) == Fraction(63, 1000)
    assert quantity_value("1.6 GPa", parse_unit("Pa")) == 1600000000
    assert quantity_value("2 cm^3", parse_unit("m^3")) == Fraction(2, 10 ** 6)
    with pytest.raises(ValueError, match="not in the dimension"):
        quantity_value("80 m", parse_unit("Pa"))


@pytest.mark.parametrize("old,new,key,fragment", [
    ("unit: kg, description: total", "unit: degC, description: total", "parameters.m_ta.unit", "offset unit"),
    ("unit: kg, description: total", "unit: 7, description: total", "parameters.m_ta.unit", "written as text"),
    ("unit: kg, description: total", "unit: \"kg/(m\", description: total", "parameters.m_ta.unit", "cannot read"),
    ("unit: kg, description: total", "unit: Kg, description: total", "parameters.m_ta.unit", "unknown unit"),
    ("value: 80.0e5,    unit: Pa,", "value: \"80 m\",    unit: Pa,", "parameters.p0.value", "not in the dimension"),
    ("p_A: {expr: x3, unit: Pa,", "p_A: {expr: x3, unit: N,", "measurements.p_A", "its unit is N"),
    ("x1: {description: piston position, unit: m, min: 0.0,", "x1: {description: piston position, unit: m, min: \"3 s\",",
     "states.x1.min", "not in the dimension"),
    ("name: hydraulic_cylinder", "name: hydraulic_cylinder\ntime_unit: kg", "dynamics.x1", "per kg"),
    # powers pint would raise an exact scale to as written (the fuzzer's hang: 10^(2e200))
    ("unit: kg, description: total", "unit: cm^-1.0e+200, description: total", "parameters.m_ta.unit",
     "exponent beyond 60"),
    ("unit: kg, description: total", "unit: \"(((cm^8)^8)^8)^8\", description: total", "parameters.m_ta.unit",
     "exponent beyond 60"),
])
def test_bad_units_are_located(old, new, key, fragment, tmp_path, capsys):
    assert old in TEXT, old
    path = tmp_path / "cyl.yaml"
    path.write_text(TEXT.replace(old, new, 1))
    assert main(["analyze", str(path), "--no-robustness"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f": {key}: " in err and fragment in err, err


def test_a_model_without_units_is_not_checked_and_one_with_a_unit_not_fixed_says_so(capsys, tmp_path):
    bare = "name: lag\nstates: {x: {}}\ninputs: {u: {}}\noutputs: {y: x}\nparameters: {a: 2.0}\ndynamics: {x: -x + a*u}\n"
    assert not synth.load_model_text(bare, "lag.yaml").units.checked
    partial = bare.replace("states: {x: {}}", "states: {x: {unit: m}}").replace("-x + a*u", "-a*x + u/a")
    r = synth.load_model_text(partial, "lag.yaml").units
    assert str(r.units["a"]) == "1/s" and str(r.units["u"]) == "m/s^2"
    free = "name: f\nstates: {x: {unit: m}}\ninputs: {u: {}}\noutputs: {y: x}\nparameters: {a: 2.0, b: 1.0}\n" \
           "dynamics: {x: a*b*u}\n"
    path = tmp_path / "f.yaml"
    path.write_text(free)
    assert main(["analyze", str(path), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["units"]["checked"] and set(data["units"]["undetermined"]) == {"a", "b", "u"}


def test_a_lagrangian_s_energies_are_in_joules():
    text = """
name: cart
mechanics:
  coordinates: {s: {unit: m}}
  velocities: {s: {name: v, unit: m/s}}
  kinetic: m*v**2/2
  potential: k*s**2/2
  forces: {s: F}
inputs: {F: {unit: N}}
outputs: {y: s}
parameters: {m: {value: 1.0, unit: kg}, k: {value: 2.0, unit: N/m}}
"""
    assert synth.load_model_text(text, "cart.yaml").units.checked
    with pytest.raises(ModelError, match="an energy must be in J") as info:
        synth.load_model_text(text.replace("unit: N/m", "unit: N"), "cart.yaml")
    assert "mechanics.potential" in str(info.value)


def test_the_fmus_carry_units(tmp_path, capsys):
    pytest.importorskip("fmpy")
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu
    # the units are the model description's: the loop's verification (ten seconds) is not under test
    assert main([str(CYLINDER), "-o", str(tmp_path / "out"), "--fmu", "--fmu-plant", "--no-compile-check"]) == 0
    for fmu in sorted((tmp_path / "out").glob("*.fmu")):
        assert validate_fmu(str(fmu)) == [], fmu
        md = read_model_description(str(fmu))
        units = {u.name: u for u in md.unitDefinitions}
        reals = [v for v in md.modelVariables if v.type == "Real"]
        assert all(v.unit for v in reals), [v.name for v in reals if not v.unit]
        assert all(v.unit in units for v in reals)
        if "m/s" in units:
            base = units["m/s"].baseUnit
            assert (base.m, base.s, base.kg) == (1, -1, 0)


# --- the checker against pint's own arithmetic, on random expressions --------------------------------

#: units in a few dimensions, several scales each: sums of two quantities often share a dimension,
#: and then a scale apart (mm + m) is the question
UNITS = ["m", "mm", "km", "Pa", "bar", "N/m^2", "kg", "g", "1", "percent", "s", "m/s"]
SYMBOLS = ["a", "b", "c", "d"]


def _trees():
    leaf = st.one_of(st.sampled_from(SYMBOLS), st.sampled_from(["2", "0.5", "3"]))

    def grow(inner):
        return st.one_of(
            st.tuples(st.sampled_from(["+", "-"]), inner, inner).map(lambda t: f"({t[1]} {t[0]} {t[2]})"),
            st.tuples(st.sampled_from(["+", "-", "*", "/"]), inner, inner).map(lambda t: f"({t[1]} {t[0]} {t[2]})"),
            st.tuples(inner, st.sampled_from(["2", "-1", "3"])).map(lambda t: f"({t[0]})**{t[1]}"),
            st.tuples(st.sampled_from(["exp", "sin", "Abs", "sign"]), inner).map(lambda t: f"{t[0]}({t[1]})"),
            st.tuples(inner, inner, inner).map(lambda t: f"Piecewise(({t[0]}, {t[1]} >= 0), ({t[2]}, True))"))
    tree = st.recursive(leaf, grow, max_leaves=6)
    # a sum at the top: where two quantities meet, their dimensions and scales must agree
    return st.tuples(tree, tree).map(lambda t: f"{t[0]} + {t[1]}")


class _Mismatch(Exception):
    pass


@functools.lru_cache(maxsize=1)
def _pint():
    """pint's registry built the usual way (synth's starts with an empty cache of root units)."""
    import pint
    return pint.UnitRegistry(non_int_type=Fraction, cache_folder=None)


#: units engineers write, in every SI base dimension, with prefixes, powers, roots and products
ENGINEERING_UNITS = ["m", "mm", "km", "inch", "ft", "bar", "kPa", "MPa", "psi", "Pa", "N", "kN", "N*m", "J", "W",
                     "kW", "l/min", "cm^3", "m^3/s", "N s/m", "kg m^2", "rpm", "rad/s", "degree", "Hz", "g", "t",
                     "ohm", "V", "mA", "H", "F", "Wb", "T", "K", "mol", "cd", "min", "h", "ms", "us",
                     "m^3/(s sqrt(Pa))", "1/s", "s^-2", "percent", "ppm", "mm/s^2", "l", "gallon", "lbf"]


@pytest.mark.parametrize("text", ENGINEERING_UNITS)
def test_a_unit_is_what_pint_s_usual_registry_says(text):
    ureg = _pint()
    base = ureg.Quantity(Fraction(1), text.replace("^", "**").replace("sqrt(Pa)", "Pa**0.5")).to_base_units()
    names = {"meter": "m", "kilogram": "kg", "second": "s", "ampere": "A", "kelvin": "K", "mole": "mol",
             "candela": "cd"}
    dims = {names[n]: Fraction(e) for n, e in base.unit_items() if n in names}
    unit = parse_unit(text)
    assert unit.dims == tuple(dims.get(b, Fraction(0)) for b in BASE), text
    assert unit.scale == sympy.Rational(base.magnitude.numerator, base.magnitude.denominator), text


def _same_quantity(a, b) -> bool:
    """The same SI base units and scale: exactly where pint kept fractions, to 1e-12 where a root of a
    scale made it a float (sqrt(bar)); mm and m are 1000 apart either way."""
    if dict(a.unit_items()) != dict(b.unit_items()):
        return False
    if isinstance(a.magnitude, Fraction) and isinstance(b.magnitude, Fraction):
        return a.magnitude == b.magnitude
    return math.isclose(float(a.magnitude), float(b.magnitude), rel_tol=1e-12)


def _oracle(expr, units):
    """The expression's unit by pint (exact fractions, in SI root units), _Mismatch where two that
    must agree do not; None for a bare number (it adopts the unit of what it is added to)."""
    ureg = _pint()

    def q(u):
        if not isinstance(u, str):        # already a quantity (or None: a bare number)
            return u
        return ureg.Quantity(Fraction(1), u).to_base_units()

    def same(a, b):
        return a is None or b is None or _same_quantity(a, b)

    def dimensionless(a):
        if a is not None and not (_same_quantity(a.to_base_units(), q("dimensionless"))):
            raise _Mismatch
    one = q("dimensionless")

    def walk(e):
        if e.is_Symbol:
            return q(units[str(e)])
        if not e.free_symbols:           # a constant: 2, pi, exp(1)
            return None
        if e.is_Add:
            vals = [walk(a) for a in e.args]
            known = [v for v in vals if v is not None]
            for v in known[1:]:
                if not same(known[0], v):
                    raise _Mismatch
            return known[0] if known else None
        if e.is_Mul:
            out = one
            for a in e.args:
                v = walk(a)
                out = out * (one if v is None else v)
            return out
        if e.is_Pow:
            v = walk(e.base)
            return None if v is None else (v ** Fraction(int(e.exp.p), int(e.exp.q))).to_base_units()
        if isinstance(e, (sympy.exp, sympy.sin)):
            dimensionless(walk(e.args[0]))
            return one
        if isinstance(e, sympy.Abs):
            return walk(e.args[0])
        if isinstance(e, sympy.sign):
            walk(e.args[0])
            return one
        if isinstance(e, sympy.Piecewise):
            for _, c in e.args:
                if c not in (sympy.true, True):
                    if not same(walk(c.lhs), walk(c.rhs)):
                        raise _Mismatch
            vals = [walk(v) for v, _ in e.args]
            known = [v for v in vals if v is not None]
            for v in known[1:]:
                if not same(known[0], v):
                    raise _Mismatch
            return known[0] if known else None
        raise AssertionError(e)
    return walk(expr)


@fuzz_settings(100)
@given(units=st.lists(st.sampled_from(UNITS), min_size=4, max_size=4), trees=st.lists(_trees(), min_size=1, max_size=3))
def test_random_units_are_accepted_exactly_when_pint_finds_them_consistent(units, trees):
    unit_of = dict(zip(SYMBOLS, units))
    lines = ["name: r", "states: {x: {unit: m}}", "inputs: {u: {unit: m/s}}", "outputs: {y: x}", "parameters:"]
    lines += [f"  {s}: {{value: 1.5, unit: \"{unit_of[s]}\"}}" for s in SYMBOLS]
    lines.append("definitions:")
    first_line = len(lines) + 1
    lines += [f"  e{k}: \"{t}\"" for k, t in enumerate(trees)]
    lines += ["dynamics: {x: u}"]
    text = "\n".join(lines) + "\n"
    try:
        model = synth.load_model_text(text, "r.yaml")
    except UnitMismatch as exc:
        refused = exc
    except SynthError:
        assume(False)       # the expression itself was refused (not finite, ...): not a question of units
    else:
        refused = None
    from synth.model.expressions import parse_expression, symbol
    names = {s: symbol(s) for s in SYMBOLS + ["x", "u"]}
    expected = None
    for k, t in enumerate(trees):
        try:
            _oracle(parse_expression(t, names), {**unit_of, "x": "m", "u": "m/s"})
        except _Mismatch:
            expected = k
            break
    if expected is None:
        assert refused is None, (text, str(refused))
        assert model.units.checked
    else:
        assert refused is not None, text
        assert refused.key == f"definitions.e{expected}" and refused.line == first_line + expected, (text, str(refused))


def test_a_sweep_names_the_unit_of_an_output_that_is_not_a_state():
    from synth.sweeps.runs import units_of
    model = synth.load_model_text("name: r\nstates: {x: {unit: m}, v: {unit: m/s}}\ninputs: {u: {unit: m/s^2}}\n"
                                  "parameters: {k: {value: 2, unit: s}}\noutputs: {y: x + k*v}\n"
                                  "dynamics: {x: v, v: u}\n", "r.yaml")
    units = units_of(model)
    assert units["max_abs_error_y"] == "m" and units["k"] == "s"


def test_an_angle_in_degrees_inside_sin_is_refused_and_a_nominal_in_rpm_converted():
    text = ("name: r\nstates: {th: {unit: degree}, w: {unit: degree/s, nominal: \"10 rpm\"}}\n"
            "inputs: {u: {unit: degree/s^2}}\nparameters: {k: {value: 1, unit: degree/s^2}}\n"
            "outputs: {y: th}\ndynamics: {th: w, w: u - k*sin(th)}\n")
    with pytest.raises(UnitMismatch) as exc:
        synth.load_model_text(text, "r.yaml")
    assert exc.value.line == 6 and "argument of sin" in str(exc.value) and "factor 0.0174533" in str(exc.value)
    model = synth.load_model_text(text.replace("degree", "rad"), "r.yaml")
    w = next(s for s in model.states if s.name == "w")
    assert w.nominal == pytest.approx(2 * 3.141592653589793 * 10 / 60, rel=1e-15)


# --- random unit assignments to a consistent model: accepted exactly when consistent ---------------

#: what a unit of the example may be replaced by: the same, a scale apart, or another dimension
REPLACEMENTS = ["m", "mm", "m/s", "mm/s", "Pa", "bar", "kPa", "kg", "g", "N", "kN", "m^2", "cm^2", "m^3", "l",
                "N s/m", "m^3/(s sqrt(Pa))", "m^3/(s sqrt(bar))", "1", "-", "s", "1/s", "m/s^2"]
#: the same dimension in another scale: where the checker must see a factor, not only a dimension
SCALED = {"m": ["mm", "km", "m"], "m/s": ["mm/s", "m/min"], "Pa": ["bar", "kPa", "MPa"], "kg": ["g", "t"],
          "N": ["kN", "mN"], "m^2": ["cm^2", "mm^2"], "m^3": ["l", "cm^3"], "N s/m": ["kN s/m", "N s/mm"],
          "m^3/(s sqrt(Pa))": ["m^3/(s sqrt(bar))", "l/(min sqrt(bar))"], "-": ["percent", "1"], "1": ["percent"]}
#: the example with its valve command declared dimensionless (nothing left to infer), without its
#: scenarios (their signals carry no units, and checking them is most of a load)
DECLARED = TEXT.replace("  U: {description: normalized valve voltage",
                        "  U: {unit: \"1\", description: normalized valve voltage").split("\nscenarios:")[0] + "\n"


@functools.lru_cache(maxsize=1)
def _declared_model():
    return synth.load_model_text(DECLARED, "h.yaml")


def _section_line(text: str, section: str, name: str) -> int:
    lines = text.splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith(f"{section}:"))
    return next(i for i in range(start + 1, len(lines)) if lines[i].lstrip().startswith(f"{name}:")) + 1


@fuzz_settings(80)
@given(st.data())
def test_random_units_on_the_example_are_refused_at_the_first_equation_pint_finds_inconsistent(data):
    assert "unit: \"1\", description: normalized valve voltage" in DECLARED
    base = _declared_model()
    quantities = [(v.name, v.unit) for v in base.states + base.inputs + base.disturbances + base.parameters]
    picks = data.draw(st.lists(st.sampled_from(range(len(quantities))), min_size=1, max_size=3, unique=True))
    units = dict(quantities)
    text = DECLARED
    for k in picks:
        name, old = quantities[k]
        new = data.draw(st.one_of(st.sampled_from(SCALED.get(old, [old])), st.sampled_from(REPLACEMENTS)))
        units[name] = new
        line = _line_of(text, f"  {name}: ")       # the declaration (the first line naming it)
        lines = text.splitlines()
        lines[line - 1] = re.sub(r"unit: *(\"[^\"]*\"|[^,}]+)", f"unit: \"{new}\"", lines[line - 1], count=1)
        text = "\n".join(lines) + "\n"
    # the oracle: pint's arithmetic on each equation, in the order the checker reads them
    expected = None
    known = {n: _pint_unit(u) for n, u in units.items()}
    for d in base.definitions:
        try:
            value = _oracle(d.expr, known)
        except _Mismatch:
            expected = ("definitions", d.name)
            break
        known[d.name] = value
    if expected is None:
        for s, f in zip(base.states, base.dynamics):
            try:
                rate = _oracle(f, known)
            except _Mismatch:
                expected = ("dynamics", s.name)
                break
            state = (_pint().Quantity(Fraction(1), known[s.name]) / _pint().Quantity(Fraction(1), "s")).to_base_units()
            if rate is not None and not _same_quantity(rate, state):
                expected = ("dynamics", s.name)
                break
    if expected is None:
        for mm in base.measurements:
            value = _oracle(mm.expr, known)
            declared = _pint().Quantity(Fraction(1), _pint_unit(mm.unit)).to_base_units()
            if not _same_quantity(value, declared):
                expected = ("measurements", mm.name)
                break
    try:
        synth.load_model_text(text, "h.yaml")
    except UnitMismatch as exc:
        assert expected is not None, (picks, units, str(exc))
        assert exc.key == f"{expected[0]}.{expected[1]}", (units, str(exc))
        assert exc.line == _section_line(text, *expected), (units, str(exc))
    else:
        assert expected is None, (units, expected)


def _pint_unit(text: str) -> str:
    text = text.strip()
    if text in ("-", "1", ""):
        return "dimensionless"
    return re.sub(r"sqrt\((\w+)\)", r"(\1)**0.5", text).replace("^", "**")



def test_the_powers_of_a_unit_are_bounded_before_pint_computes_them():
    """Nested powers multiply (`(cm^3)^4` is cm^12, read; `((2^8)^8)^8 m` is 2^512 m, refused), a power
    of one half stays one; a refused power never reaches pint (which would compute it: a hang)."""
    from synth.model.units import UnitError, _largest_power, _pint_text
    assert _largest_power(_pint_text("(cm^3)^4")) == 12 and parse_unit("(cm^3)^4").dims[0] == 12
    assert _largest_power(_pint_text("kg^(1/2)/(m^(1/2)*s)")) == 1
    assert parse_unit("m^60").dims[0] == 60
    for text in ("m^61", "((2^8)^8)^8 m", "(m^1e30)^1e30", "cm^-1.0e+200"):
        with pytest.raises(UnitError, match="exponent beyond 60"):
            parse_unit(text)


@pytest.mark.parametrize("written,same_as", [
    ("Ohm", "ohm"), ("kOhm", "kiloohm"), ("mOhm", "milliohm"), ("V/Ohm", "A"), ("Ohm*s", "ohm*s"),
    ("p.u.", "1"), ("pu", "1"), ("p.u./s", "1/s"), ("%", "percent"),
])
def test_the_fields_spellings_read_as_what_they_mean(written, same_as):
    """Modelica's and FMI's `Ohm` (with SI prefixes) and the per-unit of power systems: `pu` is not
    pint's pico atomic mass unit."""
    assert parse_unit(written).same(parse_unit(same_as)), (written, parse_unit(written).si())
    assert str(parse_unit(written)) == written          # shown as the model writes it


def test_a_model_in_ohm_and_per_unit_analyzes(tmp_path, capsys):
    text = ("name: coil\nstates: {i: {unit: A}, w: {unit: p.u.}}\ninputs: {u: {unit: V, min: -10, max: 10}}\n"
            "outputs: {y: i}\nparameters:\n  R: {value: \"2 kOhm\", unit: Ohm}\n  L: {value: 0.1, unit: H}\n"
            "  k: {value: 1.0, unit: p.u./s}\n"
            "dynamics: {i: (u - R*i)/L, w: -k*w}\ncontroller: {poles: {y: [-5]}}\n")
    path = tmp_path / "coil.yaml"
    path.write_text(text)
    assert main(["analyze", str(path), "--no-robustness"]) == 0, capsys.readouterr().err
    model = synth.load_model(str(path))
    assert {p.name: p.value for p in model.parameters}["R"] == 2000.0


HEATER = """name: heater
states:
  T: {description: block temperature, unit: K, min: "0 degC", max: "200 degC"}
inputs:
  P: {description: heater power, unit: W, min: 0.0, max: 500.0}
outputs:
  y: T
parameters:
  C: {value: 2000.0, unit: J/K}
  G: {value: 5.0, unit: W/K}
  T_a: {value: "25 degC", unit: K, description: ambient}
dynamics:
  T: (P - G*(T - T_a))/C
controller:
  poles: {y: [-0.05]}
"""


def test_a_temperature_on_an_offset_scale_is_a_value_converted_to_kelvin(tmp_path):
    model = synth.load_model_text(HEATER, str(tmp_path / "heater.yaml"))
    assert {p.name: p.value for p in model.parameters}["T_a"] == 298.15
    assert (model.states[0].min, model.states[0].max) == (273.15, 473.15)
    assert float(quantity_value("-40 degF", parse_unit("K"))) == 233.15
    assert quantity_value("90 degC", parse_unit("K")) == Fraction(36315, 100)      # exactly


@pytest.mark.parametrize("old,new,key,message", [
    ('unit: K, description: ambient', 'unit: degC, description: ambient', "parameters.T_a", "offset unit"),
    ('value: "25 degC", unit: K', 'value: "25 degC", unit: m', "parameters.T_a", "is a temperature"),
])
def test_an_offset_unit_that_would_multiply_is_refused_with_its_line(old, new, key, message, tmp_path, capsys):
    path = tmp_path / "heater.yaml"
    path.write_text(HEATER.replace(old, new))
    assert main(["analyze", str(path), "--no-robustness"]) == 1
    err = capsys.readouterr().err.strip()
    assert f"heater.yaml:11: {key}" in err and message in err, err


def test_a_velocity_of_a_coordinate_in_rad_is_shown_in_rad_per_s(tmp_path):
    """A mechanical model's velocity without a unit of its own: its coordinate's per time (rad/s in
    the CSV header, the report, the manifest), where the inference alone would show 1/s."""
    from synth.model.quantities import QuantityUnits
    text = ("name: swing\nmechanics:\n  coordinates:\n    q: {unit: rad, min: -3.0, max: 3.0}\n"
            "  kinetic: 0.5*J*q_dot**2\n  potential: -m*g*l*cos(q)\n  forces: {q: tau - b*q_dot}\n"
            "inputs:\n  tau: {unit: N m, min: -5, max: 5}\noutputs: {y: q}\nparameters:\n"
            "  J: {value: 0.1, unit: kg m^2}\n  m: {value: 1.0, unit: kg}\n  g: {value: 9.81, unit: m/s^2}\n"
            "  l: {value: 0.3, unit: m}\n  b: {value: 0.05, unit: N m s}\ncontroller: {poles: {y: [-5, -6]}}\n")
    model = synth.load_model_text(text, str(tmp_path / "swing.yaml"))
    q = QuantityUnits(model)
    assert (q.of("q"), q.of("q_dot")) == ("rad", "rad/s")


def test_the_fmus_units_are_modelica_unit_strings():
    """Issue 38: the FMUs' variables and UnitDefinitions spell units as Modelica and FMI do (`m/s3`,
    `N.s/m`, `Ohm`): factors joined by dots, integer exponents after the symbol, one slash; only a
    unit with a fractional power (a process noise per sqrt(s)), which that syntax cannot write,
    keeps its own spelling. Every unit a variable uses is defined, under the same name."""
    from synth.emit.fmu.export import emit_controller_fmu, emit_plant_fmu
    from helpers import CYLINDER, law_of
    factor = r"[A-Za-z%]+(?:[-+]?\d+)?"
    grammar = re.compile(rf"^(?:1|{factor}(?:\.{factor})*)(?:/(?:{factor}|\({factor}(?:\.{factor})+\)))?$")
    law = law_of(str(CYLINDER))
    for xml in (emit_controller_fmu(law)["modelDescription.xml"], emit_plant_fmu(law.model)["modelDescription.xml"]):
        used = set(re.findall(r' unit="([^"]*)"', xml))
        defined = set(re.findall(r'<Unit name="([^"]*)"', xml))
        assert used and used <= defined, used - defined
        other = {u for u in used if not grammar.match(u)}
        assert all(re.search(r"\^\(\d+/\d+\)|sqrt", u) for u in other), other
    assert {"m/s3", "N/s", "1/s3", "m/s", "Pa", "N.s/m"} <= used | set(re.findall(
        r' unit="([^"]*)"', emit_controller_fmu(law)["modelDescription.xml"])), used
    ohm = "name: r\nstates:\n  i: {unit: A}\ninputs:\n  v: {unit: kV}\noutputs:\n  y: i\nparameters:\n" \
          "  R: {value: 2.0, unit: kOhm}\n  L: {value: 0.1, unit: kOhm*s}\ndynamics:\n  i: (v - R*i)/L\n" \
          "controller:\n  poles: {y: [-5]}\n"
    xml = emit_plant_fmu(synth.load_model_text(ohm, "r.yaml"))["modelDescription.xml"]
    assert 'unit="kOhm"' in xml and '<Unit name="kOhm">' in xml and 'unit="kOhm.s"' in xml, xml
