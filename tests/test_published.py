"""Plants from the literature, each file citing its source: synth must find the published results.

Their laws are also in LAW_MODELS, so the compile, C = reference = CasADi and
error-ODE tests of test_emit_c.py and test_law.py run on every one of them.
"""
from __future__ import annotations

import math
from pathlib import Path

import pytest
import sympy

import synth
from synth.errors import AnalysisError, ModelError
from synth.emit.analysis.summary import analysis_data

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


# --- non-minimum phase plants: the cause said, the law shipped where the user accepts it ----------

def _upright_cartpole(text: str) -> str:
    """The cart-pole of cartpole.yaml balancing upright (theta = pi from hanging), its angle's range
    widened to hold it."""
    text = text.replace("theta: {description: pole angle from hanging down, unit: rad, min: -3.0, max: 3.0}",
                        "theta: {description: pole angle from hanging down, unit: rad, min: 2.0, max: 4.3}")
    text = text.replace("initial_state: {s: 0.0, theta: 0.0, v: 0.0, omega: 0.0}",
                        "initial_state: {s: 0.0, theta: 3.1416, v: 0.0, omega: 0.0}")
    return text.replace("  hanging:", "  upright_hold:").replace('reference: {y: "0.5*sin(t)"}', 'reference: {y: "0"}')


#: (published model, how its text is changed, the scenario whose equilibrium is unstable)
NON_MINIMUM_PHASE = {
    "cartpole": (_upright_cartpole, "upright_hold"),
    "acrobot": (lambda text: text, "upright_hold"),
    "pvtol": (lambda text: text, "hover"),
    "boost_converter": (lambda text: text, "regulate"),
}


def _cli(argv):
    import contextlib
    import io
    from synth.cli import main
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


@pytest.mark.parametrize("name", sorted(NON_MINIMUM_PHASE))
def test_a_non_minimum_phase_plant_is_refused_with_its_cause_and_ships_where_accepted(name, tmp_path):
    """Cart-pole upright, acrobot upright, PVTOL, boost converter (its output voltage): the build and
    `synth design` stop with one located line that names the zero dynamics and says no poles, sample
    time or observer tuning can change them (never "slower poles", never the estimator); with
    `controller: {internal_dynamics: accepted}` the build ships the law, and its stderr (in one line),
    manifest and report say where the loop is unstable."""
    change, scenario = NON_MINIMUM_PHASE[name]
    text = change((PUBLISHED / f"{name}.yaml").read_text())
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    commands = [[str(path), "-o", str(tmp_path / "out")]]
    if "sample_time" in text.split("controller:", 1)[1].split("scenarios:", 1)[0]:
        commands.append(["design", str(path), "-o", str(tmp_path / f"{name}.design.yaml")])
    for argv in commands:
        code, out, err = _cli(argv)
        lines = err.strip().splitlines()
        assert code == 1 and len(lines) == 1, (argv, err)
        assert lines[0].startswith(f"{path}:") and ": controller: the zero dynamics (" in lines[0], lines[0]
        assert f"unstable at the equilibrium of scenario '{scenario}'" in lines[0]
        assert "no poles, sample time or observer tuning can change them" in lines[0]
        assert "internal_dynamics: accepted" in lines[0]
        assert "slower poles" not in lines[0] and "estimator" not in lines[0] and "process noise" not in lines[0]
        assert not (tmp_path / "out").exists()
    # analyze (exit 0: it refuses nothing) says the cause, that no tuning changes it, and what can
    code, out, err = _cli(["analyze", str(path), "--no-robustness"])
    said = [ln for ln in err.splitlines() if ": warning: the zero dynamics (" in ln]
    assert code == 0 and len(said) == 1 and f"scenario '{scenario}'" in said[0], err
    assert "no poles, sample time or observer tuning can change them; what can: another " in said[0]
    assert "internal_dynamics: accepted" in said[0] and said[0].split(": warning: ", 1)[1] in out
    path.write_text(text.replace("controller:\n", "controller:\n  internal_dynamics: accepted\n", 1))
    code, out, err = _cli([str(path), "-o", str(tmp_path / "out")])
    assert code == 0, err
    assert any(": warning: the zero dynamics (" in ln and "accepted (controller.internal_dynamics)" in ln
               for ln in err.splitlines()), err
    # said once: not again as the analysis' equilibrium warning or the loop's growth warning (issue 38)
    said = [ln for ln in err.splitlines() if " dynamics (" in ln]
    assert len(said) == 1, err
    import json
    accepted = json.loads((tmp_path / "out" / "manifest.json").read_text())["analysis"]["zero_dynamics"]["accepted"]
    assert accepted["unstable_at_equilibrium"] == [scenario]
    assert accepted["text"] in (tmp_path / "out" / "report.md").read_text()


def test_a_divisor_the_box_shows_nonzero_only_expanded_is_written_expanded():
    """The acrobot's mass-matrix determinant d11 d22 - d12^2: each entry a function of cos(q2), the
    plain form's interval holds 0, the expanded form e (a - e) - b^2 cos(q2)^2 does not (Eva follows
    the square: `_control` proves without alarm, test_proof); the law writes it expanded, the same
    value at random points of the box (NumPy)."""
    import numpy as np
    from synth.symbolic.sign_facts import _box, interval
    model = synth.load_model(PUBLISHED / "acrobot.yaml")
    law = synth.derive_law(synth.analyze(model))
    given = dict(law.analysis.definitions)
    written = dict(law.law_definitions)
    det = next(s for s in given if str(s) == "det")
    env = _box(model)
    for sym, expr in law.analysis.definitions:
        env[sym] = interval(expr, env)
    assert env[det][0] <= 0 <= env[det][1]                        # the plain form cannot tell
    lo, _ = interval(written[det], env)
    assert lo > 0.7                                                # 1.773 - 1: e (a - e) - b^2
    from synth.model.model import inline_definitions
    plain = inline_definitions(list(law.analysis.definitions))[det]
    values = {p.sym: p.value for p in model.parameters}
    rng = np.random.default_rng(3)
    for q2 in rng.uniform(-3.0, 3.0, 20):
        point = {**values, model.states[1].sym: q2}
        assert float(written[det].subs(point)) == pytest.approx(float(plain.subs(point)), rel=1e-12)


def test_every_warning_is_on_stderr_with_its_file(tmp_path):
    """Each kind of warning, from the command that prints it: the analysis' (a non-minimum-phase
    plant: analyze, build, simulate; a start on the singular set; the error ODE's integrator chain;
    a stale design file), the sampled loop's (unstable, the internal dynamics' growth), the accepted
    internal dynamics with their growth (build, one line), a scenario's (simulate: a parameter it
    hardly excites), a record's (identify: a disturbance without its column, correlated residuals);
    the estimator's (build) in test_estimator.  Every one is a
    line `FILE: warning: ...` on standard error; the standard output of a build, a simulation and an
    identification carries none (analyze's is the analysis report, which lists them as report.md
    does)."""
    acrobot = tmp_path / "acrobot.yaml"
    acrobot.write_text((PUBLISHED / "acrobot.yaml").read_text().replace(
        "controller:\n", "controller:\n  internal_dynamics: accepted\n", 1))
    emps = Path(__file__).parent / "records" / "emps"
    record = tmp_path / "short.csv"
    record.write_text("\n".join((emps / "estimation.csv").read_text().splitlines()[:801]) + "\n")
    model = tmp_path / "emps.yaml"
    model.write_text((emps / "emps.yaml").read_text())
    pvtol = str(PUBLISHED / "pvtol.yaml")
    from helpers import CYLINDER, MODELS
    from test_uncertainty import CART
    files = {"cart": CART, "di": (MODELS / "uncertain_double_integrator.yaml").read_text().replace(
        "min: 0.5, max: 1.5", "min: 0.5, max: 7.0"),   # not 6.0: test_robustness wants its own progress line
        "soft": CYLINDER.read_text().replace('  poles: {y: [-300, "-50+50j", "-50-50j"]}',
                                             '  poles: {y: [-42.7, "-81+255j", "-81-255j"]}\n'
                                             '  step_poles: {y: [-68, "-39+265j", "-39-265j"]}'),
        "stale": CYLINDER.read_text().replace("f_vi:    {value: 2000.0,", "f_vi:    {value: 2100.0,")}
    for name, text in files.items():
        (tmp_path / f"{name}.yaml").write_text(text)
    (tmp_path / "stale.design.yaml").write_text(CYLINDER.with_suffix(".design.yaml").read_text())
    cart, di, soft, stale = (str(tmp_path / f"{name}.yaml") for name in files)
    motor = str(MODELS / "series_dc_start.yaml")
    runs = [
        (["analyze", pvtol], pvtol, "non-minimum phase"),
        (["analyze", str(acrobot), "--json"], str(acrobot), "non-minimum phase"),
        (["analyze", str(acrobot)], str(acrobot), "the internal dynamics (q1, w1) grow along the runs"),
        # the build says the accepted zero dynamics and their growth in one line
        ([str(acrobot), "-o", str(tmp_path / "out")], str(acrobot), "accepted (controller.internal_dynamics)"),
        ([str(acrobot), "-o", str(tmp_path / "out")], str(acrobot), "growing along the runs of upright_hold"),
        (["analyze", motor, "--no-robustness"], motor, "lies on (or next to) the singular set"),
        (["analyze", soft, "--no-robustness"], soft, "of <name>_step (step_poles)"),
        (["analyze", di], di, "the sampled loop (T = 0.1 s) is unstable on declared plants"),
        (["analyze", stale, "--no-robustness"], stale, "the design file is set aside"),
        (["simulate", cart, "--scenario", "rest", "-o", str(tmp_path / "cart")], cart, "hardly excites m"),
        (["simulate", str(acrobot), "--scenario", "upright_hold", "-o", str(tmp_path / "sim")], str(acrobot),
         "non-minimum phase"),
        (["identify", str(model), "--data", str(record), "--estimate", "M,F_v,F_c,OF", "-o",
          str(tmp_path / "id.yaml")], str(model), "identify: "),
    ]
    for argv, source, kind in runs:
        code, out, err = _cli(argv)
        assert code == 0, (argv, err)
        assert argv[0] == "analyze" or "warning:" not in out, (argv, out)
        warned = [ln for ln in err.splitlines() if "warning:" in ln]
        assert warned and all(ln.startswith(f"{source}: warning: ") for ln in warned), (argv, warned)
        assert any(kind in ln for ln in warned), (argv, kind, warned)
