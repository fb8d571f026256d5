"""`synth tune`: poles optimized against closed-loop runs over scenarios and plant variations."""
from __future__ import annotations

import pytest

import synth
from synth.cli import main
from synth.sweeps.tune import controller_section, poles_of, tune

from helpers import CYLINDER, paper_model
from test_front_end import run


def test_tuned_poles_are_no_worse_and_make_a_valid_controller_section(tmp_path):
    model = paper_model()       # the paper's law and poles: their start saturates nowhere, so costs 1
    poles, report = tune(model, ["damped_physical"], [{"m_ta": 110.0}], max_runs=60)
    assert report["cost"] <= report["nominal_cost"] == 1.0
    assert len(poles["y"]) == 3 and all(p.real < 0 for p in poles["y"])
    # the printed section is a controller the model accepts (stable sampled loop, conjugate pairs)
    text = CYLINDER.read_text()
    head, _, tail = text.partition("controller:")
    rest = tail.split("\n\n", 1)[1]    # the section ends at the first blank line
    path = tmp_path / "tuned.yaml"
    path.write_text(head + controller_section(poles, model.controller.sample_time) + "\n" + rest)
    analysis = synth.analyze(synth.load_model(path))
    assert max(analysis.gains.sampled_magnitudes[0]) < 1.0


def test_pole_parametrization_keeps_pairs_conjugate():
    p = poles_of([300.0, 70.0, 0.8], 3)
    assert p[0] == -300 and p[1] == p[2].conjugate() and p[1].real < 0
    assert len(poles_of([10.0, 1.0, 20.0, 0.5], 4)) == 4


def test_cli_tune_prints_a_controller_section(capsys):
    code = main(["tune", str(CYLINDER), "--scenario", "bell", "--runs", "12"])
    out = capsys.readouterr().out
    assert code == 0 and "controller:\n  poles:\n    y: [" in out and "sample_time: 0.004" in out


@pytest.mark.parametrize("argv, fragment", [
    (["--scenario", "bell", "--plant", "mass=1,2"], "'mass' is not a parameter"),
    (["--scenario", "bell", "--plant", "m_ta=heavy"], "write NAME=V1,V2"),
    (["--scenario", "nope"], "no scenario 'nope'"),
    (["--scenario", "bell", "--runs", "0"], "--runs must be at least 1"),
])
def test_bad_tune_input(argv, fragment, capsys):
    code, _, err = run(capsys, "tune", str(CYLINDER), *argv)
    assert code == 1 and err.count("\n") == 1 and fragment in err, err
