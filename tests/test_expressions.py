"""The safe expression parser: whitelist, declared names as plain symbols, almost-everywhere forms."""
from __future__ import annotations

import pytest
import sympy

from synth.errors import ExpressionError
from synth.model.expressions import parse_expression, symbol

NAMES = {n: symbol(n) for n in ["x", "y", "u", "E", "I", "N", "S", "Q", "O", "gamma", "beta", "zeta"]}


def parse(text):
    return parse_expression(text, NAMES)


def test_arithmetic_and_functions():
    x, y = NAMES["x"], NAMES["y"]
    assert parse("2*x**2 - y/3") == 2 * x**2 - y / 3
    assert parse("sqrt(x) + exp(y) + log(x) + atan2(y, x) + tanh(x)") == (
        sympy.sqrt(x) + sympy.exp(y) + sympy.log(x) + sympy.atan2(y, x) + sympy.tanh(x))
    assert parse("abs(x) + Abs(y) + sign(x)") == abs(x) + abs(y) + sympy.sign(x)
    assert parse("pi*x") == sympy.pi * x
    assert parse("1e3*x") == 1000 * x and parse("0.5*x") == x / 2


def test_declared_names_stay_plain_symbols():
    for name in ["E", "I", "N", "S", "Q", "O", "gamma", "beta", "zeta"]:
        value = parse(name)
        assert isinstance(value, sympy.Symbol) and value.is_real and str(value) == name


def test_min_max_become_piecewise():
    x, y = NAMES["x"], NAMES["y"]
    assert parse("Max(x, y)") == sympy.Piecewise((x, x >= y), (y, True))
    assert parse("Min(x, y, 0)").has(sympy.Piecewise)
    assert not parse("Max(x, y)").diff(x).has(sympy.Heaviside)


def test_piecewise_and_conditions():
    x, u = NAMES["x"], NAMES["u"]
    e = parse("Piecewise((x, (u >= 0) & (x > 1)), (-x, (u < 0) | (x < 1)), (0, True))")
    assert isinstance(e, sympy.Piecewise) and len(e.args) == 3
    assert e.args[0][1] == sympy.And(u >= 0, x > 1) and e.args[1][1] == sympy.Or(u < 0, x < 1)
    assert parse("Piecewise((x, 0 < x < 1), (1, True))").args[0][1] == sympy.And(x > 0, x < 1)
    # the last piece is the default: the pieces are taken to cover the domain
    assert parse("Piecewise((x, u >= 0), (-x, u < 0))").args[-1][1] == sympy.true


def test_sign_and_abs_of_an_input_become_branches():
    from synth.symbolic.branches import explicit_switches
    u, x = NAMES["u"], NAMES["x"]
    assert explicit_switches(parse("Abs(u)"), {u}) == sympy.Piecewise((u, u >= 0), (-u, True))
    assert explicit_switches(parse("sign(u)*x + Abs(x)"), {u}).has(sympy.Piecewise)
    assert explicit_switches(parse("Abs(x)"), {u}) == abs(x)


@pytest.mark.parametrize("text, fragment", [
    ("__import__('os').system('true')", "only plain function names"),
    ("x.real", "attribute access"),
    ("x[0]", "subscript"),
    ("(lambda: x)()", "lambda"),
    ("lambda: x", "lambda"),
    ("[x]", "list"),
    ("{1: x}", "dict"),
    ("x if y else 1", "conditional"),
    ("x and y", "'and'/'or'"),
    ("not x", "'not'"),
    ("x == y", "equality has measure zero"),
    ("x != y", "comparison"),
    ("'text'", "literal"),
    ("x ^ 2", "use ** for powers"),
    ("x // 2", "operator"),
    ("x % 2", "operator"),
    ("eval('1')", "function 'eval' is not allowed"),
    ("sqrt", "used without arguments"),
    ("sqrt(x, y)", "takes 1 argument"),
    ("sqrt(x=1)", "keyword"),
    ("sqrt(*x)", "starred"),
    ("xx + 1", "unknown symbol 'xx' (did you mean 'x'?)"),
    ("(x := 1)", "assignment"),
    ("x +", "invalid expression syntax"),
    ("Piecewise(x)", "pairs"),
    ("Piecewise((x, y))", "condition must be a comparison"),
    ("(x > 1) + 1", "'+' takes numbers, not a condition"),
    ("1e999", "not finite"),
    ("9**9**9", "too large"),
    ("x**(10**6)", "too large"),
    ("(" * 500 + "x" + ")" * 500, "nested"),
])
def test_rejected(text, fragment):
    with pytest.raises(ExpressionError) as info:
        parse(text)
    assert fragment in str(info.value)


def test_numbers_from_yaml():
    assert parse(3) == 3 and parse(2.5) == sympy.Rational(5, 2)
    with pytest.raises(ExpressionError):
        parse(True)
