"""A plant that is not the controller's model: parameter deviations and limits that act (issue 11, part 1)."""
from __future__ import annotations

import numpy as np
import pytest

import synth
from synth.sim import simulate

from helpers import CYLINDER, paper_law, paper_model
from test_front_end import run


@pytest.fixture(scope="module")
def cylinder():
    """The paper's model and law (the example without jump_side: Fig. 4 is the paper's finding)."""
    return paper_model(), paper_law()


def with_plant(model, name, plant_text, tmp_path):
    """The example with one more scenario: `name` as a copy of damped with a plant section."""
    text = CYLINDER.read_text().replace("  bell_estimated:", f"""  {name}:
    duration: 3.0
    sample_time: 0.004
    reference: {{y: "0.05*sin(1.5*t) + 0.25"}}
    disturbance:
      F_d: "sqrt(20e3**2 + (0.1*3.25*20e3)**2/3.2337**2)*exp(-0.1*3.25*t)*cos(3.2337*t - 0.1002)"
    initial_state: {{x1: 0.25, x2: 0.075, x3: 71.5688e5, x4: 10.0e5}}
    plant:
{plant_text}
  bell_estimated:""")
    path = tmp_path / "cyl.yaml"
    path.write_text(text)
    return path


def test_damped_physical_has_its_error_peak_in_the_first_reversal(cylinder):
    """The paper's Fig. 4 finding: with a pressure floor the tracking error peaks in the first
    reversal, where chamber A's pressure would otherwise go below zero."""
    model, law = cylinder
    ideal = simulate.run_scenario(model, "damped", law=law)
    physical = simulate.run_scenario(model, "damped_physical", law=law)
    assert ideal.x[:, 2].min() < 0 <= physical.x[:, 2].min()
    e = np.abs(physical.y_ref[:, 0] - physical.y[:, 0])
    t_peak = physical.t[int(np.argmax(e))]
    assert 0.6 < t_peak < 1.2 and e.max() > 2 * ideal.metrics["max_abs_error"]["y"]
    assert physical.metrics["limit_contacts"][0]["state"] == "x3"
    assert physical.metrics["state_violations"] == []


def test_parameter_deviation_acts_on_the_plant_only(cylinder, tmp_path):
    model, law = cylinder
    path = with_plant(model, "heavier", "      parameters: {m_ta: {factor: 1.5}, E_oil: 1.0e9}", tmp_path)
    varied = synth.load_model(path)
    sc = {s.name: s for s in varied.scenarios}["heavier"]
    assert sc.plant.parameters == {"m_ta": 150.0, "E_oil": 1.0e9}
    r = simulate.run_scenario(varied, "heavier", law=law)
    same = simulate.run_scenario(varied, "damped", law=law)
    assert not np.allclose(r.x, same.x[:len(r.x)])          # the plant is different ...
    assert r.metrics["plant_parameters"] == {"m_ta": 150.0, "E_oil": 1.0e9}
    # ... and the controller is not: the first u (same state, reference, disturbance) is equal
    assert r.u[0] == pytest.approx(same.u[0], rel=1e-15)


def test_end_stop_holds_the_piston_and_stops_it(cylinder, tmp_path):
    model, law = cylinder
    path = with_plant(model, "short", "      limits: {x1: {min: 0.0, max: 0.27, stop: x2}}", tmp_path)
    r = simulate.run_scenario(synth.load_model(path), "short", law=law)
    assert r.x[:, 0].max() <= 0.27
    at_stop = r.x[:, 0] >= 0.27
    assert at_stop.any() and np.all(r.x[at_stop, 1] <= 0)


@pytest.mark.parametrize("plant, fragment", [
    ("      parameters: {mass: 1.0}", "'mass' is not a parameter of the model"),
    ("      parameters: {m_ta: {factor: 1.1, value: 3}}", "give one of 'factor' or 'value'"),
    ("      parameters: {m_ta: {gain: 2}}", "unknown key 'gain'"),
    ("      limits: {x9: {min: 0}}", "'x9' is not a state of the model"),
    ("      limits: {x3: {min: 5, max: 1}}", "min (5) must be below max (1)"),
    ("      limits: {x3: {}}", "must not be empty"),
    ("      limits: {x3: {stop: x2}}", "a limit needs 'min' or 'max'"),
    ("      limits: {x1: {min: 0, stop: x1}}", "must be another state"),
    ("      valves: 2", "unknown key 'valves'"),
    ("      actuators: {V: {delay: 1}}", "'V' is not an input of the model"),
    ("      actuators: {U: {delay: 1.5}}", "whole number of samples"),
    ("      actuators: {U: {lag: -1}}", "lag must not be negative"),
    ("      actuators: {U: {rate_limit: 0}}", "rate_limit must be positive"),
    ("      actuators: {U: {overlap: 2}}", "outside the input's range"),
    ("      actuators: {U: {spool: 1}}", "unknown key 'spool'"),
])
def test_bad_plant_sections_are_located(plant, fragment, cylinder, tmp_path, capsys):
    model, _ = cylinder
    path = with_plant(model, "bad", plant, tmp_path)
    code, out, err = run(capsys, "analyze", str(path))
    assert code == 1 and out == "" and err.count("\n") == 1 and fragment in err, err
    section = plant.split(":", 1)[0].strip()     # the key is located inside its own section
    assert err.startswith(f"{path}:") and f"scenarios.bad.plant.{section}" in err, err


SPOOL = CYLINDER.parent.parent / "tests" / "models" / "plants" / "cylinder_spool.yaml"


def test_another_plant_model_with_more_states(cylinder):
    """The law designed on the cylinder runs on a plant with a valve spool lag (one more state)."""
    model, law = cylinder
    plant = synth.load_model(SPOOL)
    r = simulate.run_scenario(model, "bell", law=law, plant=plant)
    ideal = simulate.run_scenario(model, "bell", law=law)
    assert r.plant_x.shape[1] == 5 and r.x.shape[1] == 4
    np.testing.assert_array_equal(r.x, r.plant_x[:, :4])       # the controller sees its own states
    assert ideal.metrics["max_abs_error"]["y"] < r.metrics["max_abs_error"]["y"] < 5e-3
    # the spool follows the command
    assert np.corrcoef(r.plant_x[1:, 4], r.u[:-1, 0])[0, 1] > 0.9


def test_plant_that_does_not_fit_the_controller(cylinder, tmp_path, capsys):
    text = SPOOL.read_text()
    wrong_input = tmp_path / "p1.yaml"
    wrong_input.write_text(text.replace("  U: {", "  V: {").replace("(U - s)", "(V - s)"))
    no_state = tmp_path / "p2.yaml"
    no_state.write_text(text.replace("x4", "x5"))
    for path, fragment in ((wrong_input, "the plant's inputs (V) are not the controller's (U)"),
                           (no_state, "the plant has no state x4")):
        code, _, err = run(capsys, "simulate", str(CYLINDER), "--scenario", "bell", "--plant", str(path),
                           "-o", str(tmp_path / "o"))
        assert code == 1 and err.count("\n") == 1 and fragment in err, err


def test_actuators_delay_lag_rate_limit_and_overlap(cylinder, tmp_path):
    model, law = cylinder
    path = with_plant(model, "act", "      actuators: {U: {delay: 2, lag: 0.002, rate_limit: 20, overlap: 0.02}}",
                      tmp_path)
    r = simulate.run_scenario(synth.load_model(path), "act", law=law)
    plain = with_plant(model, "plain", "      actuators: {U: {delay: 2}}", tmp_path)
    d = simulate.run_scenario(synth.load_model(plain), "plain", law=law)
    np.testing.assert_array_equal(d.u_applied[2:, 0], d.u[:-2, 0])          # a pure delay of 2 samples
    assert np.all(d.u_applied[:2] == 0)
    a = r.u_applied[:, 0]
    assert np.max(np.abs(np.diff(a))) <= 20 * 0.004 + 1e-12                  # the rate limit
    assert np.all(np.abs(a) <= np.abs(r.u).max())
    ideal = simulate.run_scenario(model, "damped", law=law)
    assert r.metrics["max_abs_error"]["y"] > ideal.metrics["max_abs_error"]["y"]
