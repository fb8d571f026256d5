"""The readings the firmware refused, counted per sensor by `synth simulate`, on random plants (issue
40, beyond the zoo: the count was tested on the cylinder's damped_measured only).

Each plant is an axis x1' = x2, x2' = F(x) + k (2 + sin(G(x))) u with random expression trees F and G,
its position read by one sensor, an EKF step, and a declared position range [-0.2, 0.2] the
reference (0.3 sin 2t) leaves: the true plant goes where the model says it cannot, and the firmware
must refuse those readings as implausible.  Checked from simulate's own files: every reading outside
the declared range widened by the gate (gate x noise) has REJECTED in its sample's status and is
counted; the count is at most the samples with REJECTED and at least those where the setpoint was
inside the output's range (REJECTED is also the firmware's refusal of a setpoint outside it, which
is no reading: found by this test, the first draft's sample-for-sample equality failed there);
the run's line says the count where there is one.
"""
from __future__ import annotations

import contextlib
import io
import json
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import given

import synth
from synth.cli import main
from synth.errors import SynthError
from synth.symbolic.estimator import estimator_of

from helpers import RANDOM_AXIS_NOISE, fuzz_settings, random_axis_text, simulated_columns
from test_random_plants import ALLOWED_REFUSALS
from trees import expressions

T = 0.01
NOISE = RANDOM_AXIS_NOISE
RANGE = 0.2
#: the status bit of a refused reading (`<NAME>_STATUS_REJECTED`)
REJECTED = 256


def plant_text(f: str, g: str) -> str:
    return random_axis_text("refusing_axis", f, g, x1_range=RANGE, inputs="{min: -50, max: 50}", duration=2.0,
                            reference="0.3*sin(2*t)", sample_time=T,
                            scenario_extra=f"    sensors:\n      pos: {{noise: {NOISE}}}\n")


@fuzz_settings(3)
@given(expressions(("x1", "x2"), max_leaves=4), expressions(("x1", "x2"), max_leaves=4))
def test_readings_outside_what_the_model_allows_are_refused_and_counted_on_random_plants(f, g):
    text = plant_text(f, g)
    try:
        law = synth.derive_law(synth.analyze(synth.load_model_text(text, "refusing_axis.yaml")))
    except SynthError as exc:
        assert any(w in str(exc) for w in ALLOWED_REFUSALS), str(exc)
        return
    with tempfile.TemporaryDirectory(prefix="synth-refusals-") as tmp:
        model = Path(tmp) / "refusing_axis.yaml"
        model.write_text(text)
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(["simulate", str(model), "--scenario", "track", "-o", str(Path(tmp) / "sim"),
                         "--no-robustness"])
        if code == 1:       # a random tree the build refuses (a located line, as every user error)
            assert len(err.getvalue().strip().splitlines()) >= 1 and "Traceback" not in err.getvalue()
            return
        assert code == 0, err.getvalue()
        metrics = json.loads((Path(tmp) / "sim" / "track.json").read_text())
        columns = simulated_columns(Path(tmp) / "sim" / "track.csv")
    status = columns["status"].astype(np.int64)
    reading = columns["pos"]
    refused = metrics["refused_readings"]["pos"]
    rejected = (status & REJECTED) != 0
    gate = estimator_of(law).gates[0][1]          # the sensor's gate, in noise stds
    outside = np.isfinite(reading) & (np.abs(reading) > RANGE + gate * NOISE)
    assert np.all(rejected[outside]), (f, g, np.flatnonzero(outside & ~rejected)[:10])
    setpoint_out = np.abs(columns["y_ref"]) > RANGE
    counted = outside | (rejected & ~setpoint_out)
    assert int(np.count_nonzero(counted)) <= refused <= int(np.count_nonzero(rejected)), \
        (f, g, refused, int(np.count_nonzero(counted)), int(np.count_nonzero(rejected)))
    line = next((s for s in out.getvalue().splitlines() if s.startswith("track: ")), "")
    if refused:
        assert f"pos {refused} samples" in line, line
