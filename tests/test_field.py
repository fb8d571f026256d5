"""Plants of the field written as a new user would (tests/models/field/): a pneumatic cylinder
behind a proportional 5/3 valve (choked and subsonic orifice flow, a declared 2 ms spool lag), a
valve-controlled hydraulic rotary actuator (3 ms lag) and a magnetic levitation (its magnet's
constant uncertain).  Each goes the way the cylinder does: its recorded design is current and
verified by the build, the build compiles in double and float32, `--prove` shows 0 alarms in every
run, and every scenario tracks within its goal on the nominal plant.  (`synth design` itself, which
takes 30-180 s per plant, runs in `make bench`: its figures are printed there.)"""
from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import pytest

from synth.build import build_files
from synth.cli import main
from synth.design.record import design_path, read_record
from synth.design.shipped import check_record, shipped_law
from synth.model.loader import load_model
from synth.proof import frama_c, prove, proven
from synth.sim.simulate import run_scenario

from helpers import MODELS

FIELD = MODELS / "field"
#: model -> (output, the largest max|e| of any scenario on the nominal plant, in the output's unit)
GOALS = {
    "pneumatic_cylinder": ("y", 2e-3),
    "rotary_actuator": ("y", 20e-3),
    "maglev": ("y", 1e-3),
}
needs_frama_c = pytest.mark.skipif(frama_c() is None, reason="frama-c not installed (Debian: frama-c-base; "
                                                              "`make tools` installs it)")


def field_model(name: str):
    return load_model(str(FIELD / f"{name}.yaml"))


@pytest.mark.parametrize("name", sorted(GOALS))
def test_the_recorded_design_is_current_and_verified_every_declared_plant(name):
    model = field_model(name)
    path = design_path(model.source)
    assert path.is_file(), f"{path.name}: run `synth design` on the model"
    record = read_record(path)
    check_record(record, model)          # raises DesignError where the model changed since
    assert record.cases and all(c.verdict == "stable" for c in record.cases), \
        [(c.label, c.verdict) for c in record.cases if c.verdict != "stable"]
    assert record.changed == (record.poles != record.given)


@pytest.mark.parametrize("name", sorted(GOALS))
def test_every_scenario_tracks_within_its_goal_on_the_nominal_plant(name):
    model = field_model(name)
    law = shipped_law(model).law
    output, goal = GOALS[name]
    worst = {}
    for scenario in model.scenarios:
        result = run_scenario(model, scenario.name, law=law)
        worst[scenario.name] = result.metrics["max_abs_error"][output]
        assert result.metrics["fallback_fraction"] == 0, (scenario.name, result.metrics["status_counts"])
    assert max(worst.values()) <= goal, worst


@pytest.mark.parametrize("name", sorted(GOALS))
def test_the_build_ships_the_recorded_poles(name, tmp_path):
    """`synth MODEL --float32`: the record verified on every declared plant, the float32 C compiled
    under the strict flags (the double C of the same law is built and proven below)."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert main(["build", str(FIELD / f"{name}.yaml"), "-o", str(tmp_path / "out"), "--float32"]) == 0, \
            err.getvalue()
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert manifest["design"]["source"] == "recorded", manifest["design"]
    assert "recorded by `synth design`" in err.getvalue()


@needs_frama_c
@pytest.mark.parametrize("name,real", [(n, r) for n in sorted(GOALS) for r in ("double", "float")])
def test_every_proof_run_has_no_alarm(name, real):
    law = shipped_law(field_model(name)).law
    proof = prove(build_files(law, real), law, real)
    failed = [(e["entry"], e["alarms"][:3]) for e in proof["entries"] if e["alarms"] or not proven(e)]
    assert failed == []
    assert len(proof["entries"]) >= 2
