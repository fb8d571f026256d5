"""Declared parameter ranges and parameters estimated online: bad input, the C step against CasADi,
the projection onto the range, the scenario's excitation, and the jumps taken in expectation."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import synth
from synth.cli import main
from synth.emit.c.code import Interface
from synth.emit.casadi.function import estimator_function, step_function
from synth.sim.simulate import ScenarioRunner

from estimator_helpers import CStep
from helpers import CYLINDER, paper_law, paper_model, random_inputs
from test_emit_c import casadi_eval, unlimited

CART = """
name: cart
states:
  x: {min: -1, max: 1}
  v: {min: -2, max: 2}
inputs:
  u: {min: -20, max: 20}
disturbances:
  d: {}
outputs:
  y: x
parameters:
  m: {value: 2.0, min: 1.5, max: 3.0}
  c: 0.5
dynamics:
  x: v
  v: (u - c*v + d)/m
controller:
  poles: {y: [-8, -10]}
  sample_time: 0.01
measurements:
  pos: {expr: x, noise: 1.0e-5}
  force: {expr: d, noise: 0.01}
estimator:
  type: ekf
  initial_std: {x: 0.1, v: 0.5, d: 1.0}
  parameters: [m]
scenarios:
  sine:
    duration: 4.0
    sample_time: 0.01
    reference: {y: "0.3*sin(3*t)"}
    initial_state: {x: 0.0, v: 0.0}
    sensors: {pos: {noise: 1.0e-5}, force: {noise: 0.01}}
  rest:
    duration: 4.0
    sample_time: 0.01
    reference: {y: "0"}
    initial_state: {x: 0.0, v: 0.0}
    sensors: {pos: {noise: 1.0e-5}, force: {noise: 0.01}}
"""

#: (replace this, by this) -> (key, message fragment)
BAD = {
    "value_outside": (("m: {value: 2.0, min: 1.5, max: 3.0}", "m: {value: 5.0, min: 1.5, max: 3.0}"),
                      ("parameters.m.value", "does not contain the value 5")),
    "min_above_max": (("m: {value: 2.0, min: 1.5, max: 3.0}", "m: {value: 2.0, min: 3.0, max: 1.5}"),
                      ("parameters.m.min", "must be below max")),
    "one_bound": (("m: {value: 2.0, min: 1.5, max: 3.0}", "m: {value: 2.0, min: 1.5}"),
                  ("parameters.m.min", "a range needs both min and max")),
    "bound_not_finite": (("m: {value: 2.0, min: 1.5, max: 3.0}", "m: {value: 2.0, min: 1.5, max: .inf}"),
                         ("parameters.m.max", "not a finite number")),
    "no_range": (("parameters: [m]", "parameters: [c]"), ("estimator.parameters.0", "has no declared range")),
    "unknown": (("parameters: [m]", "parameters: [mass]"), ("estimator.parameters.0", "is not a parameter")),
    "unused": (("  c: 0.5\n", "  c: 0.5\n  k: {value: 1.0, min: 0.5, max: 2.0}\n"),
               ("estimator.parameters.0", "no equation uses 'k'")),
    "twice": (("parameters: [m]", "parameters: [m, m]"), ("estimator.parameters.1", "listed twice")),
    "not_a_list": (("parameters: [m]", "parameters: m"), ("estimator.parameters", "a list of parameter names")),
    "noise_negative": (("initial_std: {x: 0.1, v: 0.5, d: 1.0}", "initial_std: {x: 0.1, v: 0.5, d: 1.0}\n"
                        "  process_noise: {m: -1.0}"), ("estimator.process_noise.m", "must be positive")),
    "noise_not_finite": (("initial_std: {x: 0.1, v: 0.5, d: 1.0}", "initial_std: {x: 0.1, v: 0.5, d: 1.0, m: .nan}"),
                         ("estimator.initial_std.m", "not a finite number")),
    "jumps": (("  parameters: [m]", "  parameters: [m]\n  jumps: maybe"), ("estimator.jumps", "'expected' or 'plain'")),
}


def _unused_key(text):
    return text.replace("parameters: [m]", "parameters: [k]")


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_uncertainty_and_estimation_input_is_one_located_line(case, tmp_path, capsys):
    (old, new), (key, fragment) = BAD[case]
    text = CART.replace(old, new)
    if case == "unused":
        text = _unused_key(text)
    path = tmp_path / f"{case}.yaml"
    path.write_text(text)
    code = main([str(path), "-o", str(tmp_path / "out"), "--no-compile-check"])
    err = capsys.readouterr().err
    assert code == 1, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith(f"{path}:") and f": {key}: " in err and fragment in err, err
    assert not (tmp_path / "out").exists()


def cart(text: str = CART):
    return synth.load_model_text(text, "cart.yaml")


def test_the_estimate_converges_where_the_scenario_excites_it_and_a_scenario_that_does_not_is_named():
    model = cart()
    law = synth.derive_law(synth.analyze(model))
    result = ScenarioRunner(model, "sine", law).run(plant={"m": 2.8})
    report = result.metrics["parameter_estimation"]["m"]
    assert report["true"] == 2.8 and report["relative_error_final"] < 0.02
    assert report["within_5_percent_from_s"] is not None and report["within_5_percent_from_s"] < 2.0
    assert report["std_ratio"] < 0.5 and not result.metrics["warnings"]
    z = result.step_state[:, [0]]      # x first
    estimates = result.estimates["m"][0]
    assert np.all((estimates >= 1.5) & (estimates <= 3.0))
    resting = ScenarioRunner(model, "rest", law).run(plant={"m": 2.8})
    assert resting.metrics["parameter_estimation"]["m"]["std_ratio"] > 0.5
    assert any("hardly excites m" in w for w in resting.metrics["warnings"])
    assert z.shape[1] == 1


def test_an_estimate_never_leaves_its_range_and_a_nonfinite_update_never_enters(tmp_path):
    """Measurements that pull m far outside [1.5, 3] (the plant's true m is 10): the estimate sits on
    the bound; NaN and huge readings are skipped and the state stays finite."""
    model = cart()
    law = synth.derive_law(synth.analyze(model))
    for real in ("double", "float"):
        c = CStep(law, tmp_path / real, real)
        i = [name for name, *_ in c.design.parameters_estimated].index("m")
        index = c.design.parameters_estimated[i][1]
        assert c.init(np.array([0.0, 0.0])) == 0
        x, v, m_true = 0.0, 0.0, 10.0
        for k in range(400):
            meas = np.array([x, 0.0])
            if k % 50 == 7:
                meas[0] = np.nan
            if k % 50 == 21:
                meas[0] = 1e300 if real == "double" else 1e30
            status, u = c.step(meas, np.array([0.3 * np.sin(3 * k * 0.01), 0.9 * np.cos(3 * k * 0.01),
                                               -2.7 * np.sin(3 * k * 0.01)]))
            assert np.isfinite(c.state).all() and np.isfinite(u).all() and abs(u[0]) <= 20.0
            z = c.member("z")
            assert 1.5 <= z[index] <= 3.0, z[index]
            for _ in range(10):    # the plant with m = 10
                v += 0.001 * (u[0] - 0.5 * v) / m_true
                x += 0.001 * v
        assert c.member("z")[index] > 2.95          # held at (about) the bound it is pulled against


def test_step_with_estimated_parameters_equals_the_casadi_estimator(tmp_path):
    model = cart()
    law = synth.derive_law(synth.analyze(model))
    c = CStep(law, tmp_path)
    f = estimator_function(law)
    p = c.params[:f.size1_in(4)]
    scale = np.array(c.design.z_scale)
    rng = np.random.default_rng(2)
    c.init(np.array([0.0, 0.0]))      # the first reading as the run starts (a jump would be rejected)
    worst = 0.0
    for k in range(200):
        t = k * 0.01
        meas = np.array([0.3 * np.sin(3 * t) + rng.normal(0, 1e-4), 0.1 * np.sin(t)])
        ref = np.array([0.3 * np.sin(3 * t), 0.9 * np.cos(3 * t), -2.7 * np.sin(3 * t)])
        z0, p0 = c.member("z").copy(), c.member("P").copy()
        status, u = c.step(meas, ref)
        assert status & 0x3C0 == 0       # no fault handling: nothing the CasADi function leaves out
        z_post, _, z_next, p_next = (np.asarray(v).ravel() for v in f(z0, p0, meas, c.member("u"), p))
        worst = max(worst, np.max(np.abs(z_next - c.member("z")) / scale),
                    np.max(np.abs(p_next - c.member("P")) / np.maximum(1.0, np.abs(p_next))))
        g = step_function(law)
        u_ca, _ = (np.asarray(v).ravel() for v in g(z0, p0, meas, ref, p))
        assert u_ca == pytest.approx(u, rel=1e-9, abs=1e-12)
    assert worst < 1e-9, worst


def test_the_law_on_the_estimates_recomputes_the_derived_terms_of_the_estimated_parameters(tmp_path):
    """_step's law with m estimated at 2.8 equals _control with the params updated to m = 2.8."""
    model = cart()
    law = synth.derive_law(synth.analyze(model))
    c = CStep(law, tmp_path)
    assert "cart_derived_estimated(&law_p)" in (tmp_path / "cart.c").read_text()
    index = c.design.parameters_estimated[0][1]
    c.init(np.array([0.1, 0.0]))
    c.member("z")[index] = 2.8
    c.member("P")[:] = 0.0          # no correction: the update keeps z (innovation variance R only)
    status, u = c.step(np.array([c.member("z")[0], c.member("z")[2]]), np.array([0.2, 0.0, 0.0]))
    fields = [f[0] for f in Interface.of(law).params]
    values = [f[1] for f in Interface.of(law).params]
    values[fields.index("m")] = 2.8
    u_ref, _ = synth.LawEvaluator(law)(c.member("x")[None], c.member("ref")[None], c.member("dist")[None], values)
    assert u[0] == pytest.approx(u_ref[0, 0], rel=1e-12)


# --- jumps in an estimated state taken in expectation ---------------------------------------------

def expected_cylinder():
    """The paper's cylinder (no jump_side, which `jumps: expected` excludes) with jumps in expectation."""
    model = paper_model()
    return replace(model, estimator=replace(model.estimator, jumps="expected"))


def test_expected_jumps_reduce_to_the_plain_law_at_sigma_zero_and_agree_in_c_casadi_numpy(tmp_path):
    from helpers import CController
    law = unlimited(synth.derive_law(synth.analyze(expected_cylinder())))
    plain = unlimited(paper_law())
    assert [str(f.sym) for f in law.jump_fields] == ["sigma_x2"] and not plain.jump_fields
    x, ref, dist = random_inputs(law, 400, seed=4)
    x[:, 1] = np.random.default_rng(5).normal(0, 0.01, len(x))     # velocities around the jump
    fields = [f[0] for f in Interface.of(law).params]
    base = [f[1] for f in Interface.of(law).params]
    plain_fields = [f[0] for f in Interface.of(plain).params]
    plain_values = [base[fields.index(f)] for f in plain_fields]
    u0, s0 = synth.LawEvaluator(law)(x, ref, dist, base)
    u_plain, s_plain = synth.LawEvaluator(plain)(x, ref, dist, plain_values)
    np.testing.assert_array_equal(s0, s_plain)
    np.testing.assert_array_equal(u0, u_plain)               # bit for bit at sigma = 0
    c = CController(law, "double", tmp_path)
    for sigma in (0.0, 1e-3, 4e-3, 0.05):
        values = list(base)
        values[fields.index("sigma_x2")] = sigma
        u_c, st_c = c(x, ref, dist, values)
        u_np, st_np = synth.LawEvaluator(law)(x, ref, dist, values)
        ok = st_np == 0
        assert ok.mean() > 0.9
        np.testing.assert_array_equal(st_c, st_np)
        np.testing.assert_allclose(u_c[ok], u_np[ok], rtol=1e-9, atol=1e-12)
        u_ca = casadi_eval(synth.control_function(law), x, ref, dist, values)
        np.testing.assert_allclose(u_c[ok], u_ca[ok], rtol=1e-8, atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(m=st.floats(-0.05, 0.05), sigma=st.floats(1e-4, 0.05))
def test_the_expectation_of_the_friction_is_the_gaussian_integral(m, sigma):
    """E[F_f(x2)] for x2 ~ N(m, sigma^2): the law's rewritten definition against numerical quadrature
    (to first order: exact for the affine pieces, the Stribeck exponential evaluated at each side's
    conditional mean)."""
    import sympy
    from scipy import integrate, stats
    from synth.symbolic.jumps import expected_model
    model = expected_cylinder()
    em, fields = expected_model(model)
    defs = {d.sym: d.expr for d in em.definitions}
    values = dict(model.parameter_values)
    values[fields[0].sym] = sigma
    f_sym = sympy.Symbol("F_f", real=True)
    inline = synth.model.model.inline_definitions(em.definitions)
    x2 = sympy.Symbol("x2", real=True)
    fn = sympy.lambdify(x2, inline[f_sym].xreplace(values), modules=[{"erfc_": lambda v: __import__("scipy").special.erfc(v)}, "numpy"])
    p = {k.name: v for k, v in model.parameter_values.items()}

    def friction(v):
        return p["f_vi"] * v + np.sign(v) * (p["F_c"] + p["F_s"] * np.exp(-abs(v) / p["c_s"])) if v != 0 else p["F_c"] + p["F_s"]
    exact, _ = integrate.quad(lambda v: friction(v) * stats.norm.pdf(v, m, sigma), m - 10 * sigma, m + 10 * sigma,
                              points=[0.0] if abs(m) < 10 * sigma else None, limit=200)
    # the affine part is exact; the Stribeck term at the conditional means is within its own size
    assert float(fn(m)) == pytest.approx(exact, abs=0.25 * p["F_s"] + 1e-6 * abs(exact))
    plain = p["f_vi"] * m + (1 if m >= 0 else -1) * (p["F_c"] + p["F_s"] * np.exp(-abs(m) / p["c_s"]))
    if abs(m) < 0.3 * sigma:    # near the jump the expectation is far closer than the plain value
        assert abs(float(fn(m)) - exact) < 0.5 * abs(plain - exact)
