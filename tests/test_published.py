"""Plants from the literature, each file citing its source: synth must find the published results.

Their laws are also in LAW_MODELS, so the compile, C = reference = CasADi and
error-ODE tests of test_emit_c.py and test_law.py run on every one of them.
"""
from __future__ import annotations

import math

import pytest
import sympy

import synth
from synth.errors import AnalysisError, ModelError
from synth.emit.summary import analysis_data

from helpers import PUBLISHED, published_models

CASES = published_models()


def test_there_are_at_least_ten_published_plants():
    assert len(CASES) >= 10
    for path, _ in CASES:
        text = path.read_text()
        assert "# Source" in text and "# published_relative_degree:" in text, path


@pytest.mark.parametrize("path, published", CASES, ids=[p.stem for p, _ in CASES])
def test_published_relative_degree(path, published):
    model = synth.load_model(path)
    if published is None:
        with pytest.raises(AnalysisError) as info:
            synth.analyze(model)
        assert "singular identically" in str(info.value)
        assert str(info.value).startswith(f"{path}:")
        return
    assert list(synth.analyze(model).relative_degrees) == published


def test_zero_dynamics_of_published_plants():
    """Johansson's adjustable zero, the PVTOL's non-minimum phase and the cart-pole's pendulum."""
    def zd(name):
        a = synth.analyze(synth.load_model(PUBLISHED / f"{name}.yaml"))
        return a, analysis_data(a)["zero_dynamics"]

    a, d = zd("quadruple_tank_min_phase")
    assert d["coordinates"] == ["h3", "h4"] and d["stable"] is True and not a.warnings
    a, d = zd("quadruple_tank_nonmin_phase")
    eig = sorted(e["re"] for e in d["equilibria"][0]["eigenvalues"])
    assert d["stable"] is False and eig[1] > 0          # gamma1 + gamma2 < 1: a zero in the RHP
    assert any("non-minimum phase" in w for w in a.warnings)
    a, d = zd("pvtol")
    eig = sorted(e["re"] for e in d["equilibria"][0]["eigenvalues"])
    assert eig == pytest.approx([-1 / math.sqrt(0.1), 1 / math.sqrt(0.1)])   # eps theta'' = sin(theta)
    assert any("non-minimum phase" in w for w in a.warnings)
    _, d = zd("cartpole")
    eig = sorted(e["im"] for e in d["equilibria"][0]["eigenvalues"])
    assert eig == pytest.approx([-math.sqrt(9.81), math.sqrt(9.81)])          # the hanging pendulum
    assert d["stable"] == "unknown"


def test_inputs_cancel_in_the_reaction_wheel_output():
    """y = d11 q1 + d12 q2: tau appears in y' and y'' with coefficients that cancel exactly."""
    a = synth.analyze(synth.load_model(PUBLISHED / "inertia_wheel_pendulum.yaml"))
    assert a.relative_degrees == (4,) and a.internal_dynamics_dim == 0
    assert a.blocks[0].branches[0].singular_where == "cos(q1) = 0"


def test_load_torque_cancels_in_the_flux_of_the_induction_motor():
    """omega enters psia' and psib' but cancels in (psia^2 + psib^2)': r_d = 3 > r = 2."""
    a = synth.analyze(synth.load_model(PUBLISHED / "induction_motor.yaml"))
    assert [o.disturbance_relative_degree for o in a.outputs] == [1, 3]
    assert a.blocks[0].branches[0].singular_where == "psia**2 + psib**2 = 0"


S = synth.symbol


def test_lagrangian_cartpole_equals_the_published_closed_form():
    """ackrep's cartpole right-hand side, written out there by hand."""
    model = synth.load_model(PUBLISHED / "cartpole.yaml")
    assert [s.name for s in model.states] == ["s", "theta", "v", "omega"]
    th, om, F, m, M, l, g = (S(n) for n in ("theta", "omega", "F", "m", "M", "l", "g"))
    dx3 = (F + g * m * sympy.sin(2 * th) / 2 + l * m * om**2 * sympy.sin(th)) / (M + m * sympy.sin(th)**2)
    dx4 = -(g * (M + m) * sympy.sin(th) + (F + l * m * om**2 * sympy.sin(th)) * sympy.cos(th)) / (
        l * (M + m * sympy.sin(th)**2))
    assert model.dynamics[:2] == (S("v"), om)
    assert sympy.simplify(model.dynamics[2] - dx3) == 0 and sympy.simplify(model.dynamics[3] - dx4) == 0


def test_manipulator_form_equals_the_lagrangian_of_the_same_arm():
    arm = synth.load_model(PUBLISHED / "two_link_arm.yaml")
    text = (PUBLISHED / "two_link_arm.yaml").read_text()
    lagrangian = text.split("  mass_matrix:")[0] + """\
  kinetic: (m1*lc1**2 + I1)*w1**2/2 + m2*((l1*w1)**2 + lc2**2*(w1 + w2)**2 + 2*l1*lc2*w1*(w1 + w2)*cos(q2))/2 + I2*(w1 + w2)**2/2
  potential: (m1*lc1 + m2*l1)*g*sin(q1) + m2*lc2*g*sin(q1 + q2)
  forces: {q1: tau1, q2: tau2}
controller:
  poles: {y1: [-5, -6], y2: [-5, -6]}
"""
    other = synth.load_model_text(lagrangian, "arm_lagrangian.yaml")
    values = {p.sym: p.value for p in arm.parameters}
    for a, b in zip(arm.dynamics, other.dynamics):
        inline = {d.sym: d.expr for d in arm.definitions}
        diff = (a.xreplace(inline).xreplace(inline) - b).xreplace(values)
        for q1, q2, w1, w2 in ((0.3, -1.1, 0.7, 2.0), (2.0, 0.4, -1.5, 0.1)):
            point = {S("q1"): q1, S("q2"): q2, S("w1"): w1, S("w2"): w2, S("tau1"): 1.5, S("tau2"): -0.5}
            assert abs(float(diff.xreplace(point))) < 1e-12


@pytest.mark.parametrize("old, new, message", [
    ("kinetic: (M + m)*v**2/2", "kinetic: (M + m)*v**4/2", "quadratic in the velocities"),
    ("potential: -m*g*l*cos(theta)", "potential: -m*g*l*cos(theta)*v", "may not depend on the velocities"),
    ("  forces: {s: F}", "  forces: {s: F}\n  mass_matrix: [[1, 0], [0, 1]]", "exactly one of"),
    ("  forces: {s: F}", "  forces: {x: F}", "unknown key 'x'"),
    ("    theta: {name: omega, unit: rad/s, min: -5.0, max: 5.0}", "    theta: {name: v}", "declared twice"),
], ids=["not quadratic", "velocity in V", "both forms", "unknown force", "velocity clash"])
def test_bad_mechanics_sections_are_located(old, new, message):
    text = (PUBLISHED / "cartpole.yaml").read_text()
    assert old in text
    with pytest.raises(ModelError) as info:
        synth.load_model_text(text.replace(old, new), "cart.yaml")
    assert message in str(info.value) and str(info.value).startswith("cart.yaml:")


def test_a_condition_as_a_definition_of_a_mechanics_model_is_located_without_a_warning():
    """The fuzzer's case: a definition that is a condition, written into another before the model's
    check (a mechanics section inlines its definitions) made SymPy warn on stderr."""
    import warnings
    text = (PUBLISHED / "cartpole.yaml").read_text()
    text = text.replace("potential: -m*g*l*cos(theta)", "potential: -m*g*l*cos(theta)*c0")
    text += "definitions:\n  c1: 2 > 3\n  c0: c1 + 1\n"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ModelError) as info:
            synth.load_model_text(text, "cart.yaml")
    assert "got a condition" in str(info.value) and info.value.key == "definitions.c1"
    assert info.value.line == len(text.splitlines()) - 1


@pytest.mark.parametrize("old, new, message", [
    ("kinetic: (M + m)*v**2/2", "kinetic: -(M + m)*v**2/2", "is not positive definite at"),
], ids=["negative mass"])
def test_a_mass_matrix_that_is_not_positive_definite_is_refused(old, new, message):
    text = (PUBLISHED / "cartpole.yaml").read_text()
    assert old in text
    with pytest.raises(ModelError) as info:
        synth.load_model_text(text.replace(old, new), "cart.yaml")
    line = text.splitlines().index(next(l for l in text.splitlines() if "kinetic:" in l)) + 1
    assert message in str(info.value) and str(info.value).startswith(f"cart.yaml:{line}: mechanics.kinetic:")


def test_manipulator_mass_matrices_are_checked_symmetric_and_positive_definite():
    text = (PUBLISHED / "two_link_arm.yaml").read_text()
    model = synth.load_model_text(text, "arm.yaml")       # the published arm passes
    assert model.states
    from synth.model.mechanics import check_mass_matrix
    q = S("q")
    with pytest.raises(ModelError, match="not positive definite"):
        check_mass_matrix(sympy.Matrix([[1, 0], [0, sympy.cos(q)]]), [{q: 2.0}], {}, {})
    with pytest.raises(ModelError, match="not symmetric"):
        check_mass_matrix(sympy.Matrix([[1, q], [2 * q, 3]]), (), {}, {})     # exactly, without samples
    check_mass_matrix(sympy.Matrix([[2 + sympy.cos(q), 1], [1, 1]]), [{q: 0.3}, {q: 3.0}], {}, {})


def test_the_singular_set_is_factored_and_what_cannot_vanish_is_dropped():
    """TORA: det A's numerator carries the square of a positive mass term beside cos(theta); with
    unit masses det A is a 1,500-character ratio in th, w and x whose zeros are cos(th) = 0."""
    br = synth.analyze(synth.load_model(PUBLISHED / "tora.yaml")).blocks[0].branches[0]
    assert br.singular_where == "cos(theta) = 0"
    assert br.singular_variables == ("theta",) and br.singular_inside_ranges
    br = synth.analyze(synth.load_model("tests/models/tora_unit_masses.yaml")).blocks[0].branches[0]
    assert br.singular_where == "cos(th) = 0"
    assert br.singular_variables == ("th",) and not br.singular_inside_ranges   # |th| <= 1 < pi/2
    br = synth.analyze(synth.load_model("examples/hydraulic_cylinder.yaml")).blocks[0].branches[0]
    assert br.singular_variables == ("x1", "x3", "x4")


def test_interval_bounds_decide_which_factors_can_vanish():
    from synth.symbolic.singular_set import never_zero
    th, a, k = S("th"), S("a"), S("k")
    assert never_zero(1 - a * sympy.cos(th), {a: 0.2}, {})                  # |a| < 1: never
    assert not never_zero(1 - a * sympy.cos(th), {a: 2.0}, {})              # |a| > 1: it can
    assert never_zero(k * (1 + sympy.sin(th) ** 2) ** 2, {k: 3.0}, {})
    assert not never_zero(sympy.cos(th), {}, {})
    assert never_zero(sympy.cos(th), {}, {th: (-1.0, 1.0)})
