"""Closed-loop simulation of the paper's experiments with the generated C in the loop."""
from __future__ import annotations

import json

import numpy as np
import pytest

import synth
from synth.sim import simulate
from synth.cli import main
from synth.errors import ModelError, ScenarioError
from synth.sim.signals import estimate_derivatives, filter_corner

from helpers import CYLINDER, paper_law, paper_model, simulated_columns


@pytest.fixture(scope="module")
def cylinder():
    """The paper's experiments with the paper's law and poles (the example without jump_side)."""
    return paper_model(), paper_law()


@pytest.fixture(scope="module")
def results(cylinder):
    model, law = cylinder
    return {s.name: simulate.run_scenario(model, s.name, law) for s in model.scenarios}


def test_bell_tracks_within_1_5_mm_without_saturation(results):
    m = results["bell"].metrics
    assert m["max_abs_error"]["y"] < 1.5e-3
    assert m["saturated_fraction"] == 0.0 and m["saturation_intervals"] == []
    assert m["state_violations"] == []
    assert m["steps"] == 2500 and not m["diverged"]
    assert m["status_counts"]["OK"] == 2500


def test_damped_reports_chamber_a_below_zero_near_first_reversal(results):
    m = results["damped"].metrics
    hits = [v for v in m["state_violations"] if v["state"] == "x3" and v["bound"] == "min"]
    assert hits, m["state_violations"]
    first = hits[0]
    assert first["t_start"] < 1.0 < first["t_end"] and first["extreme"] < 0.0
    r = results["damped"]
    k = int(round(1.0 / 0.004))
    assert r.dist[k, 0] == pytest.approx(-14.5e3, rel=0.02)


def test_estimated_derivatives_still_track_within_3_mm(results):
    m = results["bell_estimated"].metrics
    assert m["disturbance_derivatives"] == "estimated"
    assert m["max_abs_error"]["y"] < 3e-3
    exact = results["bell"].dist[:, 1]
    estimated = results["bell_estimated"].dist[:, 1]
    assert np.max(np.abs(estimated - exact)) < 0.1 * np.max(np.abs(exact))
    np.testing.assert_array_equal(results["bell_estimated"].dist[:, 0], results["bell"].dist[:, 0])


def test_simulated_states_match_the_casadi_plant(results, cylinder):
    """The compiled plant and the CasADi plant agree on x-dot along the simulated trajectory."""
    model, _ = cylinder
    r = results["bell"]
    f = synth.plant_function(model)
    p = [q.value for q in model.parameters]
    k = 1000
    xdot = np.asarray(f(r.x[k], r.u[k], r.dist[k, :1], p)).ravel()
    approx = (r.x[k + 1] - r.x[k]) / 0.004
    assert np.allclose(xdot[:2], approx[:2], rtol=0.2, atol=1e-3)


def test_estimator_follows_a_ramp_and_a_sine():
    T = 0.004
    t = np.arange(2000) * T
    ramp = estimate_derivatives(5.0 * t, T, 1)
    assert ramp[-1, 1] == pytest.approx(5.0, rel=1e-6)
    sine = estimate_derivatives(np.sin(2 * t), T, 2)
    w = filter_corner(T)
    assert w == pytest.approx(np.pi / T / 5)
    # a second-order lag of corner w delays by ~ 3/w at low frequency
    assert np.max(np.abs(sine[500:, 1] - 2 * np.cos(2 * (t[500:] - 3 / w)))) < 0.02
    np.testing.assert_array_equal(sine[:, 0], np.sin(2 * t))


def test_cli_writes_csv_png_json(tmp_path, capsys):
    assert main(["simulate", str(CYLINDER), "--scenario", "bell", "-o", str(tmp_path)]) == 0
    assert "bell: 2500 samples" in capsys.readouterr().out
    header = (tmp_path / "bell.csv").read_text().splitlines()
    # every column with its unit (U's inferred by the dimensional check)
    assert header[0] == "t [s],x1 [m],x2 [m/s],x3 [Pa],x4 [Pa],y_ref [m],U [1],F_d [N],F_d__1 [N/s],e_y [m],status"
    assert len(header) == 2501
    metrics = json.loads((tmp_path / "bell.json").read_text())
    for key in ("max_abs_error", "rms_error", "saturated_fraction", "saturation_intervals",
                "state_violations", "status_counts", "steps", "wall_time_s"):
        assert key in metrics
    png = (tmp_path / "bell.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 20000


def test_plots_have_one_dimension_per_panel_in_a_unit_chosen_from_the_data():
    """Issue 38: the velocity on an axis of its own (mm/s, its +-1 m/s bounds not squashing it), the
    pressures in bar, every estimate in its display unit; a mechanical velocity declared in rad/s
    is shown in rad/s (the series DC motor's speed, its output)."""
    import re
    from synth.sim.plotting import result_figure
    import dataclasses
    model = synth.load_model(CYLINDER)
    short = tuple(dataclasses.replace(sc, duration=2.5) for sc in model.scenarios)
    r = simulate.run_scenario(dataclasses.replace(model, scenarios=short), "bell_measured")
    fig = result_figure(r)
    labels = [a.get_ylabel().split("\n")[0] for a in fig.axes]
    assert all(len(re.findall(r"\[", label)) <= 1 for label in labels), labels
    assert labels[:6] == ["y [mm]", "tracking error [\u00b5m]", "F_d [kN]", "U", "x2 [mm/s]", "states [bar]"], labels
    assert {"x3 [bar]", "x4 [bar]", "E_oil [GPa]", "m_ta [kg]", "F_c [N]", "F_d_1 [kN/s]"} <= set(labels), labels
    velocity = fig.axes[labels.index("x2 [mm/s]")]
    lo, hi = velocity.get_ylim()
    assert 70 < hi < 120 and -120 < lo < -70, (lo, hi)           # the data (+-75 mm/s), not +-1000
    pressures = fig.axes[labels.index("states [bar]")]
    assert pressures.get_ylim()[0] < 0 < pressures.get_ylim()[1] < 120   # 0 bar shown, 250 bar not
    assert [ln.get_label() for ln in pressures.get_lines() if not ln.get_label().startswith("_")] == \
        ["pressure in chamber A (p_A)", "pressure in chamber B (p_B)"]
    motor = synth.load_model("tests/models/series_dc_start.yaml")
    r = simulate.run_scenario(motor, motor.scenarios[0].name)
    labels = [a.get_ylabel().split("\n")[0] for a in result_figure(r).axes]
    assert labels[:2] == ["y [rad/s]", "tracking error [mrad/s]"] and "i [A]" in labels, labels   # y: omega
    import matplotlib.pyplot as plt
    plt.close("all")


def test_unknown_scenario_and_model_without_scenarios(tmp_path, capsys, cylinder):
    assert main(["simulate", str(CYLINDER), "--scenario", "nope", "-o", str(tmp_path)]) == 1
    assert ("no scenario 'nope' (the model has: bell, damped, damped_physical, bell_estimated, "
            "bell_measured, damped_measured, bell_no_force_sensor)") in capsys.readouterr().err
    with pytest.raises(ScenarioError):
        simulate.run_scenarios(synth.load_model("tests/models/pendulum.yaml"), "all", tmp_path)


@pytest.mark.parametrize("patch", [
    ("duration: 10.0", "duration: -1", "need 0 < sample_time <= duration"),
    ("disturbance_derivatives: exact", "disturbance_derivatives: guessed", "must be 'exact' or 'estimated'"),
    ("initial_state: {x1: 0.25, x2: 0.075, x3: 25.3284e5, x4: 40.0e5}",
     "initial_state: {x1: 0.25, x2: 0.075, x3: 25.3284e5}", "missing initial value for state 'x4'"),
    ('reference: {y: "0.05*sin(1.5*t) + 0.25"}', 'reference: {y: "0.05*sin(1.5*tt)"}', "unknown symbol 'tt'"),
    ("sample_time: 0.004\n    reference", "sample_time: 0.004\n    speed: 2\n    reference",
     "unknown key 'speed'"),
    # the fuzzer's case: a start far outside x3's declared range made the build blame the poles (rho inf)
    ("initial_state: {x1: 0.25, x2: 0.075, x3: 25.3284e5, x4: 40.0e5}",
     "initial_state: {x1: 0.25, x2: 0.075, x3: -1.0e+200, x4: 40.0e5}",
     "initial_state.x3: -1e+200 is outside the range declared for x3 [0, 2.5e+07]"),
], ids=["duration", "mode", "initial", "symbol", "key", "initial_outside_range"])
def test_bad_scenarios_are_model_errors(patch):
    old, new, fragment = patch
    text = CYLINDER.read_text().replace(old, new, 1)
    with pytest.raises(ModelError) as info:
        synth.load_model_text(text, "m.yaml")
    assert fragment in str(info.value) and str(info.value).startswith("m.yaml:")


def test_the_rms_of_huge_errors_is_finite_and_exact_where_it_always_was():
    """An error of 1e200 (a plant that ran away) has its rms, not inf with a NumPy warning."""
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert simulate.rms(np.array([1e200, -1e200])) == 1e200
        assert simulate.rms(np.array([3.0, 4.0])) == float(np.sqrt(np.mean(np.array([3.0, 4.0]) ** 2)))
    assert simulate.rms(np.array([np.inf, 1.0])) == np.inf and simulate.rms(np.zeros(3)) == 0.0


def test_coupled_block_without_disturbance_simulates(tmp_path):
    model = synth.load_model("tests/models/mimo_valves.yaml")
    result = simulate.run_scenario(model, "steps")
    m = result.metrics
    assert m["steps"] == 1500 and not m["diverged"] and m["state_violations"] == []
    # starts 0.1 off the reference, converges; saturates only on the steep part of y1's step
    assert abs(result.y_ref[-1, 0] - result.y[-1, 0]) < 1e-3 and m["max_abs_error"]["y2"] < 0.02
    assert m["status_counts"]["FALLBACK"] == 0 and 0 < m["saturated_fraction"] < 0.2
    paths = simulate.write_result(result, tmp_path)
    assert (tmp_path / "steps.csv").read_text().splitlines()[0] == \
        "t [1],p1 [-],p2 [-],y1_ref [-],y2_ref [-],v1 [-],v2 [-],e_y1 [-],e_y2 [-],status"
    assert [p.name for p in paths] == ["steps.csv", "steps.json", "steps.png"]


def test_a_scenario_that_always_falls_back_fails_loudly(tmp_path, capsys):
    """Ball and beam from rest: every sample is singular; the analysis warns, simulate exits 1."""
    path = "tests/models/published/ball_beam.yaml"
    analysis = synth.analyze(synth.load_model(path))
    assert any("from_rest" in w and "singular set" in w for w in analysis.warnings)
    code = main(["simulate", path, "--scenario", "from_rest", "-o", str(tmp_path)])
    out, err = capsys.readouterr()
    assert code == 1
    assert "FELL BACK in 100.0% of samples (SINGULAR 200)" in out
    lines = [line for line in err.splitlines() if "warning" not in line]
    assert len(lines) == 1 and lines[0].startswith(f"{path}:") and "scenarios.from_rest:" in lines[0]
    assert "fell back to the safe input in 100%" in lines[0]
    metrics = json.loads((tmp_path / "from_rest.json").read_text())
    assert metrics["fallback_fraction"] == 1.0
    assert metrics["fallback_intervals"] == [[0.0, 2.0, ["SINGULAR"]]]
    assert (tmp_path / "from_rest.png").exists() and (tmp_path / "from_rest.csv").exists()


def test_readings_the_firmware_refused_are_counted_per_sensor_and_said(tmp_path, capsys):
    """The example's damped_measured: its plant (the paper's equations: no cavitation) drives p_A below
    x3's declared min 0 in the first swing, and the firmware refuses those readings (REJECTED, the
    gate or the physical range); the run counts them per sensor from the step's own counters and
    says which sensor, beside the state violation that explains them (it looked like a gate refusing
    healthy readings)."""
    assert main(["simulate", str(CYLINDER), "--scenario", "damped_measured", "-o", str(tmp_path)]) == 0
    line = next(s for s in capsys.readouterr().out.splitlines() if s.startswith("damped_measured: "))
    metrics = json.loads((tmp_path / "damped_measured.json").read_text())
    refused = metrics["refused_readings"]
    assert refused["p_A"] > 50 and refused["s"] == refused["p_B"] == refused["F"] == 0, refused
    assert f"readings refused (outside the gate or the declared range of what they read): p_A {refused['p_A']} " \
           "samples" in line and "state violations: x3 min bound left" in line, line
    columns = simulated_columns(tmp_path / "damped_measured.csv")
    rejected = (columns["status"].astype(np.int64) & 256) != 0
    assert int(np.count_nonzero(rejected)) == refused["p_A"]     # the status bit, sample for sample
    assert np.all(columns["p_A"][rejected] < 0.0)                 # each refused reading is of a pressure below 0


def test_the_runs_of_a_mask_are_those_a_walk_over_it_finds():
    """`_intervals` (from the mask's edges) against a walk over every sample, on random masks
    (hypothesis: empty, all True, all False, runs at both ends)."""
    from hypothesis import given, settings, strategies as st

    def walked(mask):
        runs, start = [], None
        for k, flag in enumerate(mask):
            if flag and start is None:
                start = k
            if not flag and start is not None:
                runs.append((start, k - 1))
                start = None
        return runs + ([(start, len(mask) - 1)] if start is not None else [])

    @settings(max_examples=200, deadline=None)
    @given(st.lists(st.booleans(), max_size=60))
    def check(flags):
        mask = np.array(flags, dtype=bool)
        found = simulate._intervals(mask)
        assert found == walked(flags)
        assert all(type(a) is int and type(b) is int for a, b in found)
    check()


def _both_loops(runner, **changes):
    """One run in C (`synth_run`) and one in the Python loop it replaces, the same arrays."""
    results = []
    for in_c in (True, False):
        runner.c_loop = in_c
        results.append(runner.run(**changes))
    return results


def _same_bytes(a, b) -> None:
    for field in ("t", "x", "u", "status", "x_lo", "x_hi", "plant_x", "u_applied", "u_lag"):
        assert np.asarray(getattr(a, field)).tobytes() == np.asarray(getattr(b, field)).tobytes(), field
    assert {k: v for k, v in a.metrics.items() if k != "wall_time_s"} == \
        {k: v for k, v in b.metrics.items() if k != "wall_time_s"}


def test_a_full_state_run_in_c_is_the_python_loop_byte_for_byte():
    """Each full-state scenario of the cylinder, on its nominal plant and behind a 5 ms spool with
    E_oil at its declared min (the lag's state and the plant changes through `synth_run`)."""
    model = synth.load_model(str(CYLINDER))
    law = paper_law()
    full = [s.name for s in model.scenarios if not s.sensors]
    assert len(full) >= 3
    for name in full:
        runner = simulate.ScenarioRunner(model, name, law=law)
        for changes in ({}, {"plant": {"U.lag": 0.005, "E_oil": 8e8}}):
            _same_bytes(*_both_loops(runner, **changes))


def test_a_full_state_run_in_c_is_the_python_loop_on_random_plants():
    """The same on random axes x2' = F + k (2 + sin G) u (random trees F, G: tests/trees.py, beyond
    the zoo), also where the run leaves the finite numbers (the C stops at the same sample)."""
    from hypothesis import given
    from helpers import fuzz_settings, random_axis_text
    from synth.errors import SynthError
    from trees import expressions

    @fuzz_settings(4)
    @given(expressions(("x1", "x2"), max_leaves=4), expressions(("x1", "x2"), max_leaves=4))
    def check(f, g):
        text = random_axis_text("c_loop_axis", f, g, x1_range=1.0, inputs="{min: -50, max: 50}", duration=0.5,
                                reference="0.3*sin(2*t)", sample_time=0.01)
        try:
            model = synth.load_model_text(text, "c_loop_axis.yaml")
            runner = simulate.ScenarioRunner(model, "track")
        except SynthError:
            return          # a tree the loader or the analysis refuses (test_random_plants says which may be)
        _same_bytes(*_both_loops(runner))
    check()
