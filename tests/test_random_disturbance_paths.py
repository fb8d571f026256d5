"""Differential test of the structural r_d search beyond r (issue 9) on random plants, not the zoo.

Random plants: an input chain x1..xm (y = x1, r = m) and hidden states z1..zk that the input
never reaches, one of them driven by the disturbance, coupled into the chain at random places
through random nonlinearities; sometimes two "twin" paths whose contributions cancel exactly
(z' = d twice, coupled as z - z'), which only the full search can see. The layered Jacobian
product must give the same disturbance relative degree as the Lie derivatives taken in full.
"""
from __future__ import annotations

import sympy
from hypothesis import given
from hypothesis import strategies as st

import synth
from synth.model.expressions import symbol
from synth.symbolic import analysis as analysis_module

from helpers import fuzz_settings

NONLINEAR = [lambda v: sympy.sin(v), lambda v: v**3 / 10, lambda v: sympy.tanh(v), lambda v: v, lambda v: 0]


@st.composite
def plants(draw):
    m, k = draw(st.integers(1, 3)), draw(st.integers(1, 3))
    x = [symbol(f"x{i + 1}") for i in range(m)]
    z = [symbol(f"z{j + 1}") for j in range(k)]
    u, d = symbol("u"), symbol("d")
    f = lambda: NONLINEAR[draw(st.integers(0, len(NONLINEAR) - 1))]  # noqa: E731
    dyn = {}
    for i in range(m - 1):
        dyn[x[i]] = x[i + 1] + sympy.Rational(draw(st.integers(-3, 3)), 4) * f()(x[i])
    dyn[x[m - 1]] = u + f()(x[0])
    for j in range(k - 1):
        dyn[z[j]] = draw(st.sampled_from([1, 2, -1])) * z[j + 1] + f()(z[j]) - z[j]
    dyn[z[k - 1]] = d - z[k - 1]
    twin = draw(st.booleans())
    if twin:   # a second state driven exactly like the last z: coupled as their difference
        w = symbol("w")
        dyn[w] = d - w
    a, b = draw(st.integers(0, m - 1)), draw(st.integers(0, k - 1))
    g = f()
    coupling = g(z[b]) if g(z[b]) != 0 else z[b]
    if twin and b == k - 1:
        coupling = z[b] - symbol("w")
    dyn[x[a]] = dyn[x[a]] + sympy.Rational(draw(st.integers(1, 4)), 2) * coupling
    states = {str(s): e for s, e in dyn.items()}
    return synth.Model.build("random_paths", states=states, inputs=["u"], disturbances=["d"],
                             outputs={"y": x[0]}, parameters={}, controller={"poles": {"y": [-1.0] * m}})


def degrees(model, full: bool):
    if not full:
        return [o.disturbance_relative_degrees for o in synth.analyze(model).outputs]
    original = analysis_module._Analyzer.disturbances_beyond
    analysis_module._Analyzer.disturbances_beyond = \
        lambda self, top, r, n, seen: self._disturbances_by_lie_derivatives(top, r, n, seen)
    try:
        return [o.disturbance_relative_degrees for o in synth.analyze(model).outputs]
    finally:
        analysis_module._Analyzer.disturbances_beyond = original


@fuzz_settings(40)
@given(plants())
def test_structural_r_d_equals_the_full_search_on_random_plants(model):
    assert degrees(model, full=False) == degrees(model, full=True)
