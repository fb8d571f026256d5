"""Random expression trees over synth's whole expression whitelist (hypothesis strategies).

The trees are model-file text, so they go through the parser like a user's
expression: nested sums and products, quotients 1/(sum), powers with negative,
half-integer, large and symbolic exponents, Piecewise with compound
conditions, n-ary Min/Max, Abs/abs/sign and every whitelisted function.
Nothing here knows the shapes of the model zoo.
"""
from __future__ import annotations

from hypothesis import strategies as st

VARIABLES = ("x", "y", "z", "k")
FUNCTIONS1 = ("exp", "sin", "cos", "tan", "atan", "sinh", "cosh", "tanh", "Abs", "abs", "sign")
EXPONENTS = ("2", "3", "4", "7", "9", "12", "-1", "-2", "-3", "-9", "0.5", "-0.5", "1.5", "-1.5",
             "2.5", "-3.5", "(1/2)", "(3/2)", "(-5/2)", "0.3", "-1.7", "(1/3)")
NUMBERS = st.sampled_from(("0", "1", "2", "3", "0.5", "0.25", "1.5", "2.75", "10", "0.001", "123.4",
                           "1e-3", "2e3", "7", "0.1", "pi"))


def _wrap(text: str) -> str:
    return f"({text})"


def _positive(text: str) -> str:
    """An argument that is positive wherever `text` is finite (for sqrt, log, real powers)."""
    return f"(abs({text}) + 0.25)"


def _extend(children):
    c = children.map(_wrap)
    pair = st.tuples(c, c)
    comparison = st.tuples(c, st.sampled_from(("<", "<=", ">", ">=")), c).map(lambda t: f"({' '.join(t)})")
    condition = st.one_of(
        comparison,
        st.tuples(comparison, st.sampled_from(("&", "|")), comparison).map(lambda t: f"({' '.join(t)})"))
    return st.one_of(
        st.tuples(c, st.sampled_from(("+", "-", "*", "/")), c).map(lambda t: " ".join(t)),
        st.tuples(c, st.sampled_from(EXPONENTS)).map(lambda t: f"{t[0]}**{t[1]}"),
        pair.map(lambda t: f"{_positive(t[0])}**{t[1]}"),
        pair.map(lambda t: f"1/({t[0]} + {t[1]})"),
        pair.map(lambda t: f"{t[0]}/({t[1]} - 2)**2"),
        c.map(lambda a: f"-{a}"),
        st.tuples(st.sampled_from(FUNCTIONS1), c).map(lambda t: f"{t[0]}({t[1]})"),
        st.tuples(st.sampled_from(("sqrt", "log")), c, st.booleans()).map(
            lambda t: f"{t[0]}({_positive(t[1]) if t[2] else t[1]})"),
        pair.map(lambda t: f"atan2({t[0]}, {t[1]})"),
        st.tuples(st.sampled_from(("Min", "Max")), st.lists(c, min_size=2, max_size=4)).map(
            lambda t: f"{t[0]}({', '.join(t[1])})"),
        st.tuples(st.lists(st.tuples(c, condition), min_size=1, max_size=3), c).map(
            lambda t: "Piecewise(" + ", ".join(f"({v}, {cond})" for v, cond in t[0]) + f", ({t[1]}, True))"),
    )


def expressions(variables=VARIABLES, max_leaves: int = 14):
    """Expressions over `variables` as model-file text."""
    return st.recursive(st.one_of(st.sampled_from(tuple(variables)), NUMBERS), _extend, max_leaves=max_leaves)


#: one expression as model-file text
trees = expressions()
