"""The true sampled loop, margins and the robust design, against closed forms and the simulated loop.

The double integrator with an uncertain input gain k under a zero-order hold (its model file
says why) has a known sampled loop: with T = 0.1 s and c0 = 6, c1 = 5 the characteristic polynomial
is z^2 + (g (c0 T^2/2 + c1 T) - 2) z + 1 - g (c1 T - c0 T^2/2), g = k / k_model, stable for
0 < g < 4.  The analysis must find that, the simulated loop must grow or decay at the rate it
reports, its Jacobian must be the derivative of the simulated loop (finite differences of the
compiled controller and plant) on random plants that do not come from the zoo, and the growth the
compiled driver accumulates must be the one NumPy computes from those Jacobians.
"""
from __future__ import annotations

import functools
import json
import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import synth
from synth.emit.c.code import params_struct
from synth.model.model import Parameter
from synth.sim.sampled_loop import LoopRuns, MARGIN_RESOLUTION, robustness
from synth.sim.simulate import ScenarioRunner
from synth.design.poles import with_poles
from synth.design.search import robust_design
from synth.symbolic.gains import coefficients_from_poles

from helpers import CYLINDER, MODELS, analyze_error, simulated_sample

DI = MODELS / "uncertain_double_integrator.yaml"
T = 0.1


def closed_form_radius(g: float, c0: float = 6.0, c1: float = 5.0) -> float:
    a1 = g * (c0 * T ** 2 / 2 + c1 * T) - 2
    a0 = 1 - g * (c1 * T - c0 * T ** 2 / 2)
    return float(max(abs(np.roots([1.0, a1, a0]))))


def law_of(model):
    return synth.derive_law(synth.analyze(model))


def with_range(model, lo: float, hi: float):
    return replace(model, parameters=(Parameter("k", 1.0, min=lo, max=hi),))


def test_double_integrator_radius_and_margin_are_the_closed_form():
    r = robustness(law_of(synth.load_model(DI)))
    radius = {c.label: c.worst for c in r.cases}
    assert radius["nominal"] == pytest.approx(closed_form_radius(1.0), rel=1e-9)
    assert radius["k = min"] == pytest.approx(closed_form_radius(0.5), rel=1e-9)
    assert radius["k = max"] == pytest.approx(closed_form_radius(1.5), rel=1e-9)
    margin = r.margins[0]
    # stable for 0 < k < 4: the upper end to the search's resolution, the lower one past the search
    assert abs(margin.stable[1] - 4.0) <= MARGIN_RESOLUTION * 1.0 and margin.stable[1] < 4.0
    assert margin.stable[0] is None and margin.covered
    assert not r.warnings


def test_an_unstable_declared_plant_is_a_warning_and_its_margin_is_not_covered(capsys):
    model = with_range(synth.load_model(DI), 0.5, 6.0)
    r = robustness(law_of(model))
    worst = max(r.cases, key=lambda c: c.worst)
    assert worst.label == "k = max" and worst.worst == pytest.approx(closed_form_radius(6.0), rel=1e-9)
    assert worst.worst > 1 and not worst.stable
    assert not r.margins[0].covered and r.warnings and "unstable on declared plants" in r.warnings[0]


@pytest.mark.parametrize("k", [0.3, 2.0, 4.4])
def test_the_simulated_loop_grows_and_decays_at_the_rate_the_analysis_reports(k):
    """A small initial deviation of the simulated loop (compiled C controller and plant, RK4) on the
    plant with gain k shrinks or grows by rho per sample, as the linearization says."""
    model = synth.load_model(DI)
    law = law_of(model)
    runs = LoopRuns(law)
    rho = runs.radii([{"k": k}])["rest"][0]
    assert rho == pytest.approx(closed_form_radius(k), rel=1e-9)
    runner = ScenarioRunner(model, "rest", law)
    runner.initial = np.array([1e-6, 0.0])
    x = runner.run(plant={"k": k}).x
    size = np.linalg.norm(x, axis=1)
    a, b = 20, 60                     # past the start, before any growth reaches rounding or saturation
    measured = (size[b] / size[a]) ** (1.0 / (b - a))
    assert measured == pytest.approx(rho, rel=0.02)


def test_robust_design_keeps_poles_that_are_already_robust():
    design = robust_design(law_of(synth.load_model(DI)))
    assert not design.changed and design.poles == design.given
    assert all(c.stable for c in design.cases)


def test_robust_design_replaces_poles_unstable_on_a_declared_plant():
    """k up to 6 with poles -2, -3: unstable at k = 6 (g c1 T = 3 > 2); the design must ship poles
    whose sampled loop is stable on every declared k, in closed form."""
    model = with_range(synth.load_model(DI), 0.5, 6.0)
    law = law_of(model)
    design = robust_design(law)
    assert design.changed and "unstable on" in design.reason
    shipped = with_poles(law, design.poles)
    c0, c1 = (g.value for g in shipped.gains)
    assert (c0, c1) == pytest.approx(coefficients_from_poles(design.poles["y"]))
    for k in (0.5, 1.0, 6.0):
        assert closed_form_radius(k, c0, c1) < 1.0, (k, design.poles)
    assert shipped.analysis.gains.poles[0] == tuple(design.poles["y"])
    # deterministic: the same model gives the same poles
    assert robust_design(law).poles == design.poles


def test_without_declared_uncertainty_the_design_verifies_the_nominal_plant():
    model = replace(synth.load_model(DI), parameters=(Parameter("k", 1.0),))
    design = robust_design(law_of(model))
    assert not design.changed and [c.label for c in design.cases] == ["nominal"]


def test_analyze_reports_the_sampled_loop_cases_margins_and_warnings(capsys, tmp_path):
    from synth.cli import main
    text = DI.read_text().replace("min: 0.5, max: 1.5", "min: 0.5, max: 6.0")
    path = tmp_path / "di.yaml"
    path.write_text(text)
    assert main(["analyze", str(path), "--json"]) == 0
    out, err = capsys.readouterr()
    data = json.loads(out)
    r = data["robustness"]
    assert [c["label"] for c in r["cases"]] == ["nominal", "k = min", "k = max"]
    assert r["cases"][2]["stable"] is False and r["stable_on_declared"] is False
    assert r["cases"][2]["verdict"] == "unstable" and r["verdict"] == "unstable"
    assert r["margins"][0]["parameter"] == "k" and r["margins"][0]["covered"] is False
    assert any(w.startswith("the sampled loop") for w in data["warnings"])
    assert data["design"]["source"] == "given" and "the model's own" in data["design"]["poles"]
    # standard error holds the progress (one line, since it is not a terminal), then each warning of
    # the report with its file, as every warning of synth
    lines = err.splitlines()
    assert lines[0].startswith("sampled loop: ")
    assert lines[1:] == [f"{path}: warning: {w}" for w in data["warnings"]]
    assert data["controller"]["discrete_eigenvalue_magnitudes"]     # the ideal-model figure stays
    assert main(["analyze", str(path)]) == 0
    text_out = capsys.readouterr().out
    assert "on the ideal model (a chain of integrators)" in text_out
    assert "The sampled loop as it runs" in text_out and "UNSTABLE" in text_out and "NOT covered" in text_out
    assert "warning: the sampled loop (T = 0.1 s) is unstable on declared plants" in text_out


def test_the_build_refuses_unstable_poles_and_ships_the_recorded_design(capsys, tmp_path):
    """Unstable on a declared plant and nothing recorded: exit 1 naming `synth design`, nothing written;
    `synth design` records stable poles beside the model; the build ships exactly those (the C's
    gains, manifest, report), the same bytes again; a changed model makes the record stale."""
    from synth.cli import main
    from synth.design.record import read_record
    text = DI.read_text().replace("min: 0.5, max: 1.5", "min: 0.5, max: 6.0")
    path = tmp_path / "di.yaml"
    path.write_text(text)
    out = tmp_path / "out"
    assert main([str(path), "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert f"{path}:" in err and "controller.poles: the sampled loop of the model's poles is unstable on 1 of 3" in err
    assert f"synth design {path}" in err and not out.exists()
    # simulate runs them, and says in one line that the build would not ship them (issue 38)
    def refusals(*extra):
        assert main(["simulate", str(path), "--scenario", "all", "-o", str(tmp_path / "sim"), *extra]) == 0
        return [ln for ln in capsys.readouterr().err.splitlines() if "the build would refuse these poles" in ln]
    said = refusals()
    assert len(said) == 1 and said[0].startswith(f"{path}: note: ") and "unstable on 1 of 3 declared plants" in said[0]
    assert f"`synth design {path}`" in said[0] and refusals("--no-robustness") == []
    assert main(["design", str(path)]) == 0
    record_path = tmp_path / "di.design.yaml"
    assert capsys.readouterr().out.strip() == str(record_path)
    record = read_record(record_path)
    assert record.changed and all(c.verdict == "stable" for c in record.cases)
    c0, c1 = coefficients_from_poles(record.poles["y"])
    for k in (0.5, 1.0, 6.0):
        assert closed_form_radius(k, c0, c1) < 1.0, (k, record.poles)
    assert main([str(path), "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert "note: the sampled loop of the shipped poles y: [" in err and "recorded by `synth design`" in err
    assert refusals() == []
    manifest = json.loads((out / "manifest.json").read_text())
    design = manifest["design"]
    assert design["source"] == "recorded" and design["file"] == "di.design.yaml"
    assert design["model_digest"] == record.model_digest and design["verified"][2]["verdict"] == "stable"
    gains = {p["name"]: p["value"] for p in manifest["params"] if p["role"] == "gain"}
    assert [gains["c0_y"], gains["c1_y"]] == [c0, c1]       # exact: the same doubles
    header = (out / "uncertain_double_integrator.c").read_text()
    assert f"{c0!r}" in header and f"{c1!r}" in header
    report = (out / "report.md").read_text()
    assert "## Design" in report and "recorded in `di.design.yaml`" in report
    first = {f.name: f.read_bytes() for f in out.iterdir()}
    assert main([str(path), "-o", str(tmp_path / "again")]) == 0
    assert {f.name: f.read_bytes() for f in (tmp_path / "again").iterdir()} == first
    # the model changes: the record no longer applies, located in the design file
    path.write_text(text.replace("duration: 10.0", "duration: 9.0"))
    capsys.readouterr()
    assert main([str(path), "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"{record_path}:") and "model_digest: this design was made for another version" in err
    assert err.count("\n") == 1
    # analyze sets the stale record aside and says so
    assert main(["analyze", str(path), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["design"]["source"] == "given" and data["design"]["stale"]
    assert any("the design file is set aside" in w for w in data["warnings"])


# --- the linearization against finite differences of the simulated loop, on random plants ---------

def _random_plant(a: float, b: float, w: float, k: float) -> str:
    return f"""
name: rplant
states: {{x1: {{min: -2, max: 2}}, x2: {{min: -2, max: 2}}, x3: {{min: -2, max: 2}}}}
inputs: {{u: {{}}}}
outputs: {{y: x1}}
parameters:
  a: {{value: {a}, min: {a / 2}, max: {a * 2}}}
  k: {{value: {k}, min: {k / 2}, max: {k * 2}}}
dynamics:
  x1: x2
  x2: -a*sin(x1) - {b}*x2*Abs(x2) + k*(2 + cos(x3))*u
  x3: -x3 + tanh({w}*x1 - x2)
controller:
  poles: {{y: [-3, -4]}}
  sample_time: 0.05
scenarios:
  move:
    duration: 1.0
    sample_time: 0.05
    reference: {{y: "0.3*sin(2*t)"}}
    initial_state: {{x1: 0.1, x2: 0.0, x3: 0.2}}
"""


@settings(max_examples=6, deadline=None)
@given(a=st.floats(0.5, 3.0), b=st.floats(0.0, 2.0), w=st.floats(-2.0, 2.0), k=st.floats(0.5, 2.0),
       factor=st.floats(0.6, 1.8))
def test_loop_jacobian_is_the_derivative_of_the_simulated_loop(a, b, w, k, factor):
    """J_k of the analysis = central differences of one sample of the simulation (the generated C
    controller, the compiled plant and its RK4 with the input held), at points of the nominal run,
    for a plant whose parameters differ from the controller's."""
    model = synth.load_model_text(_random_plant(a, b, w, k), "rplant.yaml")
    law = law_of(model)
    runs = LoopRuns(law)
    name, runner, loop, traj = runs.runs[0]
    plant = {"a": a * factor, "k": k / factor}
    vec = np.array([dict(runner.plant_values, **plant)[p.name] for p in model.parameters])
    params = params_struct(runner.compiled.dll, law, runner.field_values)

    def step(x, k_sample):
        return simulated_sample(runner, params, vec, x, k_sample)
    for sample in (3, 9, 15):
        jac = traj.jacobian(sample, vec)
        x0 = traj.states[sample]
        fd = np.zeros((3, 3))
        for j in range(3):
            eps = 1e-6 * max(1.0, abs(x0[j]))
            e = np.zeros(3)
            e[j] = eps
            fd[:, j] = (step(x0 + e, sample) - step(x0 - e, sample)) / (2 * eps)
        np.testing.assert_allclose(jac, fd, rtol=1e-5, atol=1e-6)


def _numpy_growth(jacobians, scale, counted, keep, start, along=None, part="loop") -> float:
    """The growth rate of a deviation along a sequence of Jacobians, in NumPy (the reference of the
    compiled driver): scaled coordinates, the held rows and columns dropped, normalized every sample,
    logs summed where counted.  `along`: a fixed direction of the internal dynamics (actual units),
    removed from every product (part "loop") or the only one kept ("internal")."""
    d = scale[keep]
    q = None
    if along is not None:
        q = along[keep] / d
        q /= np.linalg.norm(q)

    def project(x):
        if q is None:
            return x
        kept = q * (q @ x)
        return kept if part == "internal" else x - kept
    v = project(start[keep].copy())
    v /= np.linalg.norm(v)
    total = 0.0
    for jac, count in zip(jacobians, counted):
        j = jac[np.ix_(keep, keep)] * d[None, :] / d[:, None]
        v = project(j @ v)
        norm = np.linalg.norm(v)
        if not math.isfinite(norm):
            return math.inf     # as the driver: a product that overflows is unbounded growth (status 1)
        if count:
            total += math.log(max(norm, 1e-300))
        v /= norm
    return math.exp(total / int(np.sum(counted)))


@settings(max_examples=4, deadline=None)
@given(a=st.floats(0.5, 3.0), b=st.floats(0.0, 2.0), w=st.floats(-2.0, 2.0), k=st.floats(0.5, 2.0),
       factor=st.floats(0.6, 1.8))
def test_compiled_growth_is_the_numpy_product_of_its_jacobians(a, b, w, k, factor):
    """rho of the compiled driver (one C call along the run) = the growth NumPy computes from the
    loop's Jacobians at every sample, on random plants whose parameters differ from the model's:
    the loop's on the quotient by the internal dynamics (x3: y = x1 and y' = x2 do not depend on
    it, so its direction is e3 everywhere, written here, not found by synth) and the internal
    dynamics' own."""
    model = synth.load_model_text(_random_plant(a, b, w, k), "rplant.yaml")
    runs = LoopRuns(law_of(model))
    _, runner, _, traj = runs.runs[0]
    vec = np.array([dict(runner.plant_values, a=a * factor, k=k / factor)[p.name] for p in model.parameters])
    jacobians = [traj.jacobian(i, vec) for i in range(traj.n)]
    e3 = np.array([0.0, 0.0, 1.0])     # the loop state is the plant's
    for part in ("loop", "internal"):
        expected = _numpy_growth(jacobians, traj.scale, traj.counted, traj.keep, traj.start, e3, part)
        assert traj.rho(vec, part=part) == pytest.approx(expected, rel=1e-10)


def _internal_plant(a: float, b: float, c0: float, c1: float, period: float) -> str:
    """A double integrator y = x1 with an internal state x3' = -a x3 + b x1 that does not act back:
    its internal dynamics are x3 alone (eigenvalue -a), and the loop the poles set is the sampled
    double integrator under u = -c0 x1 - c1 x2."""
    return f"""
name: internal
states: {{x1: {{min: -2, max: 2}}, x2: {{min: -2, max: 2}}, x3: {{min: -2, max: 2}}}}
inputs: {{u: {{}}}}
outputs: {{y: x1}}
parameters: {{a: {a}, b: {b}}}
dynamics:
  x1: x2
  x2: u
  x3: -a*x3 + b*x1
controller:
  coefficients: {{y: [{c0}, {c1}]}}
  sample_time: {period}
scenarios:
  rest:
    duration: 1.0
    sample_time: {period}
    reference: {{y: "0"}}
    initial_state: {{x1: 0.0, x2: 0.0, x3: 0.0}}
"""


@settings(max_examples=4, deadline=None)
@given(a=st.floats(-1.0, 5.0), b=st.floats(-2.0, 2.0), c0=st.floats(1.0, 30.0), c1=st.floats(1.0, 10.0),
       period=st.floats(0.01, 0.1))
def test_the_loop_and_its_internal_dynamics_at_rest_are_the_exact_sampled_maps(a, b, c0, c1, period):
    """At rest the loop's rho is the spectral radius of the exact zero-order-hold map of the double
    integrator under its law (SciPy's matrix exponential, not synth's loop), and the internal
    dynamics' rho is exp(-a T), whether they decay or grow: the two are judged apart."""
    from scipy.linalg import expm
    model = synth.load_model_text(_internal_plant(a, b, c0, c1, period), "internal.yaml")
    runs = LoopRuns(law_of(model))
    _, runner, _, traj = runs.runs[0]
    assert traj.at_rest
    pp = traj.loop.plant_vector(runner.plant_values, {})
    aug = np.zeros((3, 3))
    aug[0, 1], aug[1, 2] = 1.0, 1.0
    zoh = expm(aug * period)
    sampled = zoh[:2, :2] - zoh[:2, 2:] @ np.array([[c0, c1]])
    assert traj.rho(pp) == pytest.approx(max(abs(np.linalg.eigvals(sampled))), rel=1e-8)
    assert traj.rho(pp, part="internal") == pytest.approx(math.exp(-a * period), rel=1e-8)


def test_growth_skips_the_samples_at_a_jump_and_holds_estimated_parameters():
    """On the cylinder's measured scenario (E_oil, m_ta and F_c estimated, so held; the friction's
    jump at x2 = 0 masks the samples around each reversal) the compiled growth is NumPy's."""
    law = law_of(synth.load_model(CYLINDER))
    runs = LoopRuns(law)
    by_name = {name: (runner, traj) for name, runner, _, traj in runs.runs}
    runner, traj = by_name["bell_measured"]
    assert len(traj.held) == 3 and 0 < int(np.sum(traj.counted)) < traj.n
    vec = np.array([dict(runner.plant_values, E_oil=1.5e9, m_ta=90.0)[p.name] for p in law.model.parameters])
    jacobians = [traj.jacobian(i, vec) for i in range(traj.n)]
    # the internal dynamics: the pressure level, dx3 = dx4 / phi leaves y'' unchanged; the EKF's
    # estimates of x3, x4 (rows 6, 7) move with the pressures
    phi = dict(runner.plant_values)["phi"]
    along = np.zeros(len(traj.scale))
    along[[2, 3]] = along[[6, 7]] = (1.0, phi)
    for part in ("loop", "internal"):
        expected = _numpy_growth(jacobians, traj.scale, traj.counted, traj.keep, traj.start, along, part)
        assert traj.rho(vec, part=part) == pytest.approx(expected, rel=1e-9)


# -- a declared actuator lag (`inputs: u: {lag: ...}`) ----------------------------------------------

def _double_integrator(actuator: str = "", reference: str = "0") -> str:
    """The uncertain double integrator's text with `actuator` (", lag: {max: 0.1}") added to its input
    and its scenario's reference set to `reference`."""
    line = "  u: {description: force per unit mass, unit: m/s^2}"
    text = DI.read_text()
    assert line in text and 'reference: {y: "0"}' in text
    text = text.replace(line, line[:-1] + actuator + "}")
    return text.replace('reference: {y: "0"}', f'reference: {{y: "{reference}"}}')


def _lagged_double_integrator(lag: str = "{max: 0.1}", reference: str = "0") -> str:
    return _double_integrator(f", lag: {lag}", reference)


def _lag_loop_matrices(k: float, tau: float, c0: float = 6.0, c1: float = 5.0, period: float = 0.1):
    """The exact discretization (scipy's expm, nothing of synth) of the double integrator behind a
    continuous first-order lag: state (x, v, a), the command c = -c0 x - c1 v held over the sample."""
    from scipy.linalg import expm
    a = np.zeros((4, 4))
    a[0, 1], a[1, 2] = 1.0, k
    if tau > 0:
        a[2, 2], a[2, 3] = -1.0 / tau, 1.0 / tau
    e = expm(a * period)
    ad, bd = e[:3, :3], e[:3, 3]
    if tau == 0:     # no lag: the plant takes the command itself
        ad, bd = expm(a[:2, :2] * period), np.array([period ** 2 / 2 * k, period * k])
        return ad + np.outer(bd, [-c0, -c1])
    return ad + np.outer(bd, [-c0, -c1, 0.0])


def test_a_declared_lag_joins_the_sampled_loop_as_its_exact_discretization_says():
    """rho of every declared plant (k and the lag at their bounds, the corners) is the spectral
    radius of scipy's exact discretization; the lag's margin starts at 0, never below."""
    model = synth.load_model_text(_lagged_double_integrator(), "lagged.yaml")
    assert model.inputs[0].lag == synth.model.model.DeclaredRange(0.0, 0.0, 0.1)
    r = robustness(synth.derive_law(synth.analyze(model)))
    labels = [c.label for c in r.cases]
    assert "u.lag = max" in labels and "corner k = max, u.lag = max" in labels and len(labels) == 9
    for case in r.cases:
        k, tau = case.parameters.get("k", 1.0), case.parameters.get("u.lag", 0.0)
        expected = max(abs(np.linalg.eigvals(_lag_loop_matrices(k, tau))))
        assert case.radius["rest"] == pytest.approx(expected, rel=2e-4), case.label
    lag_margin = next(mg for mg in r.margins if mg.parameter == "u.lag")
    assert lag_margin.text().startswith("0 .. ") and lag_margin.covered


@settings(max_examples=12, deadline=None, derandomize=True)
@given(k=st.floats(0.3, 3.0), tau=st.one_of(st.just(0.0), st.floats(1e-4, 0.5)))
def test_the_loop_behind_any_lag_is_scipys_exact_discretization(k, tau):
    """Random plants (gain k, lag tau, beyond the declared ranges) through the loop's plant changes:
    rho is the spectral radius of expm's discretization, written independently of synth (expm
    cannot take a lag far below the substep; there synth's is the plant without a lag)."""
    runs = _lag_runs()
    rho, tiny, none = runs.pair_radii([("rest", {"k": k, "u.lag": tau}), ("rest", {"k": k, "u.lag": 1e-100}),
                                       ("rest", {"k": k, "u.lag": 0.0})])
    assert rho == pytest.approx(max(abs(np.linalg.eigvals(_lag_loop_matrices(k, tau)))), rel=2e-4)
    assert tiny == pytest.approx(none, rel=1e-12)


@functools.lru_cache(maxsize=None)
def _lag_runs():
    return LoopRuns(synth.derive_law(synth.analyze(synth.load_model_text(_lagged_double_integrator(), "lagged.yaml"))))


def test_a_declared_lag_is_what_the_simulated_plant_receives():
    """A step of the reference through the loop with a 50 ms lag: the simulated states are the
    exact discretization's (the law of the double integrator written out: u = 6 (r - x) - 5 v)."""
    from scipy.linalg import expm
    model = synth.load_model_text(_lagged_double_integrator("{max: 0.1, value: 0.05}", "1"), "lagged.yaml")
    law = synth.derive_law(synth.analyze(model))
    result = ScenarioRunner(model, "rest", law).run()
    tau, period = 0.05, 0.1
    a = np.zeros((4, 4))
    a[0, 1], a[1, 2], a[2, 2], a[2, 3] = 1.0, 1.0, -1.0 / tau, 1.0 / tau
    e = expm(a * period)
    z = np.zeros(3)
    for k in range(len(result.t)):
        assert result.x[k] == pytest.approx(z[:2], abs=2e-5), k
        assert result.u_lag[k, 0] == pytest.approx(z[2], abs=2e-5), k
        u = 6.0 * (1.0 - z[0]) - 5.0 * z[1]
        assert result.u[k, 0] == pytest.approx(u, abs=1e-9 + 1e-4 * abs(u)), k
        z = e[:3, :3] @ z + e[:3, 3] * u
    # and no lag at all is the plant without one, byte for byte
    plain = synth.load_model_text(_double_integrator(reference="1"), "plain.yaml")
    unlagged = ScenarioRunner(plain, "rest").run()
    lagged = ScenarioRunner(model, "rest", law).run(plant={"u.lag": 0.0})
    assert np.array_equal(unlagged.x, lagged.x) and np.array_equal(unlagged.u, lagged.u)
    assert not np.array_equal(unlagged.x, result.x)


@pytest.mark.parametrize("lag,message", [
    ("{max: -0.1}", "must not be negative"),
    ("{min: 0.02, max: 0.01}", "must lie in [min, max]"),
    ("{min: 0.01}", "needs its max"),
    ("{max: 0.1, value: 0.2}", "must lie in [min, max]"),
    ("{max: 0.1, typ: 0.05}", "unknown key 'typ'"),
    ("{max: '5 kg'}", "kg"),
    ("fast", "not a number"),
])
def test_a_bad_lag_is_a_located_error(lag, message, tmp_path, capsys):
    _, err = analyze_error(_lagged_double_integrator(lag), tmp_path, capsys)
    assert ":10: inputs.u.lag" in err and message in err, err


# -- a declared command delay (`inputs: u: {delay: ...}`, whole samples) -----------------------------

def _delayed_double_integrator(delay: str = "{max: 2}", reference: str = "0") -> str:
    return _double_integrator(f", delay: {delay}", reference)


def _delay_radius(k: float, delay: int, dmax: int = 2, c0: float = 6.0, c1: float = 5.0, period: float = 0.1) -> float:
    """The spectral radius of the sampled double integrator whose input is the command of `delay`
    samples ago (state: x, v and the last dmax commands), written out with NumPy."""
    n = 2 + dmax
    a = np.array([[1.0, period], [0.0, 1.0]])
    b = np.array([period ** 2 / 2 * k, period * k])
    command = np.zeros(n)
    command[:2] = [-c0, -c1]
    applied = command if delay == 0 else np.eye(n)[1 + delay]
    jac = np.zeros((n, n))
    jac[:2, :2] = a
    jac[:2] += np.outer(b, applied)
    jac[2] = command
    for i in range(3, n):
        jac[i, i - 1] = 1.0
    return float(max(abs(np.linalg.eigvals(jac))))


def test_a_declared_delay_joins_the_sampled_loop_at_every_whole_value():
    model = synth.load_model_text(_delayed_double_integrator(), "delayed.yaml")
    assert model.inputs[0].delay == synth.model.model.DeclaredRange(0, 0, 2)
    r = robustness(synth.derive_law(synth.analyze(model)))
    labels = [c.label for c in r.cases]
    assert {"u.delay = max", "u.delay = 1", "corner k = max, u.delay = max"} <= set(labels)
    for case in r.cases:
        k, delay = case.parameters.get("k", 1.0), int(case.parameters.get("u.delay", 0))
        assert case.radius["rest"] == pytest.approx(_delay_radius(k, delay), rel=1e-6), case.label
    worst = max(r.cases, key=lambda c: c.worst)
    assert worst.label == "corner k = max, u.delay = max" and not worst.stable and r.warnings
    assert [mg.parameter for mg in r.margins] == ["k"]      # a delay's cases are its margin


@settings(max_examples=12, deadline=None, derandomize=True)
@given(k=st.floats(0.2, 2.5), delay=st.integers(0, 2))
def test_the_loop_behind_any_delay_is_the_delayed_matrix(k, delay):
    runs = _delay_runs()
    rho, = runs.pair_radii([("rest", {"k": k, "u.delay": delay})])
    assert rho == pytest.approx(_delay_radius(k, delay), rel=1e-6)


@functools.lru_cache(maxsize=None)
def _delay_runs():
    return LoopRuns(synth.derive_law(synth.analyze(synth.load_model_text(_delayed_double_integrator(), "delayed.yaml"))))


def test_a_declared_delay_is_the_command_of_that_many_samples_ago():
    model = synth.load_model_text(_delayed_double_integrator("{max: 2, value: 1}", "1"), "delayed.yaml")
    runner = ScenarioRunner(model, "rest")
    one = runner.run()
    assert one.u_applied[0, 0] == 0.0 and np.array_equal(one.u_applied[1:, 0], one.u[:-1, 0])
    two = runner.run(plant={"u.delay": 2})
    assert np.array_equal(two.u_applied[2:, 0], two.u[:-2, 0]) and not np.array_equal(one.x, two.x)
    none = runner.run(plant={"u.delay": 0})
    plain = synth.load_model_text(_double_integrator(reference="1"), "plain.yaml")
    assert np.array_equal(none.x, ScenarioRunner(plain, "rest").run().x)


@pytest.mark.parametrize("delay,message", [
    ("{max: 1.5}", "whole number of samples"),
    ("-1", "whole number of samples"),
    ("{min: 2, max: 1}", "must lie in [min, max]"),
    ("{min: 1}", "needs its max"),
    ("{max: 2, every: 1}", "unknown key 'every'"),
])
def test_a_bad_delay_is_a_located_error(delay, message, tmp_path, capsys):
    _, err = analyze_error(_delayed_double_integrator(delay), tmp_path, capsys)
    assert ":10: inputs.u.delay" in err and message in err, err


def test_the_plant_fmu_refuses_a_delay_it_cannot_know(tmp_path, capsys):
    from synth.cli import main
    path = tmp_path / "m.yaml"
    path.write_text(_delayed_double_integrator("{max: 1, value: 1}"))     # stable on both delays
    assert main([str(path), "-o", str(tmp_path / "out"), "--fmu-plant"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "inputs.u.delay" in err and "plant FMU" in err, err
    assert not (tmp_path / "out").exists()


# -- the example as it ships: its accuracy on the plants it declares ---------------------------------

@pytest.mark.parametrize("scenario, nominal_mm, declared_mm", [
    ("bell", 0.8, None), ("damped_physical", 1.3, None), ("bell_measured", 1.0, 1.5)])
def test_the_shipped_example_tracks_within_its_goals_on_every_declared_plant(scenario, nominal_mm, declared_mm):
    """Issue 27's goals on the example's own scenarios with the law a build ships (jump_side and the
    recorded poles): the ideal model's bell within 0.8 mm and damped_physical's peak within 1.3 mm;
    bell_measured within 1.0 mm nominally and 1.5 mm on every declared plant (the corners of E_oil,
    m_ta, F_c and the valve's lag)."""
    from synth.design.shipped import shipped_law
    from synth.sim.sampled_loop import declared_plants
    model = synth.load_model(CYLINDER)
    runner = ScenarioRunner(model, scenario, shipped_law(model).law)
    metrics = runner.run().metrics
    assert max(metrics["max_abs_error"].values()) <= nominal_mm * 1e-3, metrics["max_abs_error"]
    assert not metrics["diverged"] and metrics["fallback_fraction"] == 0.0
    if declared_mm is not None:
        worst = max((max(runner.run(plant=changes).metrics["max_abs_error"].values()), label)
                    for label, changes in declared_plants(model))
        assert worst[0] <= declared_mm * 1e-3, worst
