"""The true sampled loop, margins and the robust design, against closed forms and the simulated loop.

The double integrator with an uncertain input gain k under a zero-order hold (its model file
says why) has a known sampled loop: with T = 0.1 s and c0 = 6, c1 = 5 the characteristic polynomial
is z^2 + (g (c0 T^2/2 + c1 T) - 2) z + 1 - g (c1 T - c0 T^2/2), g = k / k_model, stable for
0 < g < 4.  The analysis must find that, the simulated loop must grow or decay at the rate it
reports, and its Jacobian must be the derivative of the simulated loop (finite differences of the
compiled controller and plant) on random plants that do not come from the zoo.
"""
from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import synth
from synth.emit.c_code import params_struct
from synth.model.model import Parameter
from synth.sim.sampled_loop import LoopRuns, MARGIN_RESOLUTION, declared_cases, robustness
from synth.sim.simulate import ScenarioRunner
from synth.sweeps.robust_design import robust_design, with_poles
from synth.symbolic.gains import coefficients_from_poles

from helpers import MODELS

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


def test_no_robust_design_without_declared_uncertainty():
    model = replace(synth.load_model(DI), parameters=(Parameter("k", 1.0),))
    assert robust_design(law_of(model)) is None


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
    assert r["margins"][0]["parameter"] == "k" and r["margins"][0]["covered"] is False
    assert any(w.startswith("the sampled loop") for w in data["warnings"]) and not err
    assert data["controller"]["discrete_eigenvalue_magnitudes"]     # the ideal-model figure stays
    assert main(["analyze", str(path)]) == 0
    text_out = capsys.readouterr().out
    assert "on the ideal model (a chain of integrators)" in text_out
    assert "The sampled loop as it runs" in text_out and "UNSTABLE" in text_out and "NOT covered" in text_out
    assert "warning: the sampled loop (T = 0.1 s) is unstable on declared plants" in text_out


def test_build_ships_the_robust_poles_and_says_so(capsys, tmp_path, monkeypatch):
    from synth.cli import main
    monkeypatch.setenv("SYNTH_CACHE", str(tmp_path / "cache"))
    text = DI.read_text().replace("min: 0.5, max: 1.5", "min: 0.5, max: 6.0")
    path = tmp_path / "di.yaml"
    path.write_text(text)
    assert main([str(path), "-o", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    assert "note: robust design: y: [-2, -3] ->" in err
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    design = manifest["robust_design"]
    assert design["changed"] and all(all(v <= c["limit"][n] for n, v in c["radius"].items())
                                     for c in design["cases"])
    gains = {p["name"]: p["value"] for p in manifest["params"] if p["role"] == "gain"}
    poles = [complex(re, im) for re, im in design["poles"]["y"]]
    assert [gains["c0_y"], gains["c1_y"]] == pytest.approx(coefficients_from_poles(poles))
    assert "## Robust design" in (tmp_path / "out" / "report.md").read_text()
    # a second build reads the design back (the cache) and writes the same files
    first = (tmp_path / "out" / "uncertain_double_integrator.c").read_text()
    assert main([str(path), "-o", str(tmp_path / "again")]) == 0
    assert (tmp_path / "again" / "uncertain_double_integrator.c").read_text() == first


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
    name, runner, loop, args = runs.runs[0]
    plant = {"a": a * factor, "k": k / factor}
    vec = np.array([dict(runner.plant_values, **plant)[p.name] for p in model.parameters])
    jac = loop._mapped(args[0].shape[1])(*[args[0], args[1], args[2], args[3],
                                            np.tile(vec[:, None], (1, args[0].shape[1])), args[5]]).full()
    jac = jac.reshape(3, -1, 3).transpose(1, 0, 2)
    compiled = runner.compiled
    params = params_struct(compiled.dll, law, runner.field_values)
    pp = np.ascontiguousarray(vec)
    h = runner.scenario.sample_time / runner.substeps

    def step(x, k_sample):
        x = np.ascontiguousarray(x, dtype=float)
        u = np.zeros(1)
        ref = np.ascontiguousarray(runner.ref[k_sample])
        dist = np.zeros(1)
        compiled.control(params.ctypes.data, x.ctypes.data, ref.ctypes.data, dist.ctypes.data, u.ctypes.data)
        out, lo, hi = np.zeros(3), np.zeros(3), np.zeros(3)
        grid = np.ascontiguousarray(runner.dgrid[k_sample])
        compiled.advance(pp.ctypes.data, x.ctypes.data, out.ctypes.data, u.ctypes.data, grid.ctypes.data,
                         runner.substeps, h, lo.ctypes.data, hi.ctypes.data)
        return out
    for sample in (3, 9, 15):
        x0 = args[0][:, sample]
        fd = np.zeros((3, 3))
        for j in range(3):
            eps = 1e-6 * max(1.0, abs(x0[j]))
            e = np.zeros(3)
            e[j] = eps
            fd[:, j] = (step(x0 + e, sample) - step(x0 - e, sample)) / (2 * eps)
        np.testing.assert_allclose(jac[sample], fd, rtol=1e-5, atol=1e-6)


def test_growth_rate_of_a_rotating_sequence_is_its_exponent():
    """rho of J_k = s R(theta k) (a rotation scaled by s, never the same matrix twice) is s."""
    from synth.sim.sampled_loop import _growth
    n, s = 400, 0.97
    jac = np.array([[[s * math.cos(0.3 * i), -s * math.sin(0.3 * i)], [s * math.sin(0.3 * i), s * math.cos(0.3 * i)]]
                    for i in range(n)])
    assert _growth(jac[None])[0] == pytest.approx(s, rel=1e-9)
    away = np.ones(n, dtype=bool)
    away[100:150] = False
    jac2 = jac.copy()
    jac2[100:150] *= 5.0          # growth inside the masked samples does not count
    assert _growth(jac2[None], away)[0] == pytest.approx(s, rel=1e-9)
