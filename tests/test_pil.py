"""Processor in the loop: the float32 firmware on QEMU's Cortex-M4F against the host's plant,
compared with the host's float32 build of the same C (software in the loop)."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

import synth
from synth.cli import main
from synth.sim import pil
from synth.sim.simulate import run_scenario
from synth.design.shipped import shipped_law

from helpers import CYLINDER, MODELS, RANDOM_AXIS_NOISE_TEXT, random_axis_text

LACKING = pil.missing_tools()
needs_tools = pytest.mark.skipif(bool(LACKING), reason=f"processor in the loop needs {', '.join(LACKING)} "
                                 "(Debian: gcc-arm-none-eabi, libnewlib-arm-none-eabi, qemu-system-arm)")


def _both(path, scenario):
    model = synth.load_model(path)
    law = shipped_law(model).law
    return (run_scenario(model, scenario, law, firmware="float"),
            run_scenario(model, scenario, law, firmware="pil"))


@needs_tools
def test_pil_is_bit_identical_to_sil_where_the_libraries_agree():
    """The cart with derivative filters, a prefilter and valve-overlap compensation: its step calls
    no libm function whose newlib and glibc results differ on its values, so the M4F's single
    precision computes exactly what the host's float32 build computes, at every sample."""
    sil, target = _both(MODELS / "measured_cart.yaml", "step")
    assert np.array_equal(sil.u, target.u) and np.array_equal(sil.status, target.status)
    assert np.array_equal(sil.step_state, target.step_state)
    fw = target.metrics["firmware"]
    assert fw["kind"] == "pil" and fw["real"] == "float" and "mps2-an386" in fw["runs_on"]
    assert fw["instructions"]["step"]["calls"] == len(target.t) == fw["instructions"]["control"]["calls"]
    assert 0 < fw["instructions"]["control"]["max"] <= fw["instructions"]["step"]["max"]
    assert fw["firmware_object_bytes"]["text"] > 0 and fw["firmware_object_bytes"]["data"] == 0
    assert fw["stack_bytes_painted"]["step"] >= fw["stack_bytes_gcc_static"]["step"] > 0


@needs_tools
def test_pil_runs_a_model_without_disturbances_as_sil_does(tmp_path):
    """A random axis with no disturbance on its sensor (helpers.random_axis_text with F = G = x1): its
    _step's state has no dist member, and the PIL target took the law's dist from it (an internal
    error before; the host's float32 build ran).  It tracks as the float32 build does (its sin is
    newlib's on the target, glibc's on the host: ulps apart, not bit for bit)."""
    path = tmp_path / "axis.yaml"
    path.write_text(random_axis_text("axis", "x1", "x1", x1_range=2, inputs="{min: -50, max: 50}", duration=1.0,
                                     reference="0.3*sin(2*t)", sample_time=0.01,
                                     scenario_extra=f"    sensors:\n      pos: {{noise: {RANDOM_AXIS_NOISE_TEXT}}}\n"))
    model = synth.load_model(str(path))
    assert not model.disturbances
    law = synth.derive_law(synth.analyze(model))
    sil, target = (run_scenario(model, "track", law, firmware=f) for f in ("float", "pil"))
    assert len(target.t) == 100 and target.metrics["firmware"]["kind"] == "pil"
    assert np.max(np.abs(sil.u - target.u)) < 1e-3 and np.mean(sil.status == target.status) > 0.99
    assert abs(target.metrics["max_abs_error"]["y"] - sil.metrics["max_abs_error"]["y"]) < 1e-4


@needs_tools
def test_pil_of_the_cylinder_tracks_as_sil_does():
    """bell_measured: identical until newlib's expf first rounds a friction term one ulp away from
    glibc's (about one argument in ten: when depends on the values, so on the design, sample 2 with
    the recorded poles of 2026-12), then the EKF's trajectories part slowly; tracking is the same."""
    sil, target = _both(CYLINDER, "bell_measured")
    assert np.array_equal(sil.u[:2], target.u[:2])          # the EKF state parts in the first prediction
    assert np.max(np.abs(sil.u[:125] - target.u[:125])) < 1e-5          # the first 0.5 s: ulps, amplified
    assert np.mean(sil.status == target.status) > 0.99
    e_sil, e_pil = sil.metrics["max_abs_error"]["y"], target.metrics["max_abs_error"]["y"]
    assert abs(e_pil - e_sil) <= 0.02 * e_sil
    assert target.metrics["state_violations"] == sil.metrics["state_violations"]
    steps = target.metrics["firmware"]["instructions"]["step"]
    assert steps["calls"] == 2500 and 20_000 < steps["mean"] < 80_000


@needs_tools
def test_cli_pil_writes_what_simulate_writes_marked_pil(tmp_path, capsys):
    code = main(["simulate", str(MODELS / "measured_cart.yaml"), "--scenario", "step", "--pil",
                 "-o", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 0 and "[PIL: float32 on qemu-system-arm -M mps2-an386" in out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["step.csv", "step.json", "step.png"]
    data = json.loads((tmp_path / "step.json").read_text())
    assert data["firmware"]["kind"] == "pil" and data["firmware"]["instructions"]["step"]["calls"] == 1000


def test_pil_without_its_tools_is_one_located_line(monkeypatch, capsys, tmp_path):
    real_which = shutil.which
    monkeypatch.setattr(shutil, "which", lambda tool, *a, **k: None if tool == pil.EMULATOR else real_which(tool))
    path = str(MODELS / "measured_cart.yaml")
    code = main(["simulate", path, "--scenario", "step", "--pil", "-o", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1
    assert err.startswith(f"{path}:1: pil: --pil needs qemu-system-arm on PATH")
    assert not (tmp_path / "o").exists()
