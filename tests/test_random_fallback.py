"""An input's fallback on random plants (issue 40, tests beyond the zoo).

Each plant is an axis x1' = x2, x2' = F(x) + k (2 + sin(G(x))) u with random expression trees F
and G, its position read by one sensor, an EKF step and `inputs.u.fallback: {after: 50 ms, then:
hold | close | rate}`.  The compiled `<name>_step` runs in closed loop with the plant integrated
here (NumPy RK4, the command held over each sample) while the position reading goes missing for
0.3 s.  What the fallback promises is checked sample by sample from the C's own output: every
command finite and inside the input's limits; STATUS_TIMEOUT at every sample from the time-out
after the last reading until the reading is back; while it is set, the command held (hold), 0
(close) or moved by at most rate x T (rate); and once the reading is back on a plant still inside its
declared box, the time-out ends within 0.25 s (issue 40 item 2's goal).
"""
from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np
import sympy
from hypothesis import given
from hypothesis import strategies as st

import synth
from synth.emit.c.estimator import TIMEOUT_STATUS
from synth.errors import SynthError

from estimator_helpers import CStep
from helpers import fuzz_settings, random_axis_text, rk4
from test_random_plants import ALLOWED_REFUSALS
from trees import expressions

T = 0.01
AFTER = 0.05
RATE = 20.0
LIMIT = 50.0
OUT = (30, 60)             # the samples without a position reading
SAMPLES = 100


def plant_text(f: str, g: str, then: str) -> str:
    rate = f", rate: {RATE}" if then == "rate" else ""
    return random_axis_text("fallback_axis", f, g, x1_range=2, duration=1.0, reference="0.3*sin(2*t)",
                            sample_time=T, inputs=f"{{min: {-LIMIT}, max: {LIMIT}, fallback: {{after: {AFTER}, "
                                                  f"then: {then}{rate}}}}}")


def closed_loop(step: CStep, f: str, g: str, substeps: int = 10):
    """(status, command, true state) per sample of the step in closed loop with the plant."""
    x1, x2, u = sympy.symbols("x1 x2 u")
    # the trees' names are the model's: parsed by synth's own whitelist parser, then lambdified
    model = step.law.model
    defs = {d.sym: d.expr for d in model.definitions}
    accel = model.dynamics[1].xreplace(defs).xreplace(defs).xreplace({p.sym: p.value for p in model.parameters})
    names = {s.sym: sym for s, sym in zip(model.states, (x1, x2))}
    names[model.inputs[0].sym] = u
    rhs = sympy.lambdify((x1, x2, u), accel.xreplace(names), "math")

    def deriv(z, a):
        try:
            value = rhs(float(z[0]), float(z[1]), a)
        except (OverflowError, ValueError, ZeroDivisionError):
            value = math.nan
        # where the tree leaves the real numbers (x2**1.5 at x2 < 0) the plant is undefined: NaN
        return np.array([z[1], value if isinstance(value, (int, float)) else math.nan])
    z = np.zeros(2)
    step.init(np.array([0.0]))
    out = []
    for k in range(SAMPLES):
        t = k * T
        reading = math.nan if OUT[0] <= k < OUT[1] or not math.isfinite(z[0]) else z[0]
        ref = np.array([0.3 * math.sin(2 * t), 0.6 * math.cos(2 * t), -1.2 * math.sin(2 * t)])
        status, command = step.step(np.array([reading]), ref)
        a = float(command[0])
        out.append((status, a, z.copy()))
        z = rk4(lambda v: deriv(v, a), z, T / substeps, substeps)
    return (np.array([s for s, _, _ in out]), np.array([a for _, a, _ in out]),
            np.array([x for _, _, x in out]))


@fuzz_settings(5)
@given(expressions(("x1", "x2"), max_leaves=6), expressions(("x1", "x2"), max_leaves=5),
       st.sampled_from(("hold", "close", "rate")))
def test_a_random_plant_with_a_fallback_does_what_it_declares_while_its_sensor_is_missing(f, g, then):
    text = plant_text(f, g, then)
    try:
        law = synth.derive_law(synth.analyze(synth.load_model_text(text, "fallback_axis.yaml")))
    except SynthError as exc:
        assert str(exc).startswith("fallback_axis.yaml") and any(w in str(exc) for w in ALLOWED_REFUSALS), str(exc)
        return
    with tempfile.TemporaryDirectory(prefix="synth-fallback-") as tmp:
        status, u, x = closed_loop(CStep(law, Path(tmp)), f, g)
    assert np.all(np.isfinite(u)) and np.all(np.abs(u) <= LIMIT), (f, g, then, u)
    late = (status & TIMEOUT_STATUS[1]) != 0
    first = OUT[0] + round(AFTER / T) - 1          # the time-out after the last reading (sample OUT[0] - 1)
    assert late[first:OUT[1]].all(), (f, g, then, late.astype(int))
    for k in np.flatnonzero(late):
        if then == "hold":
            assert u[k] == u[k - 1], (f, g, k, u[k - 1:k + 1])
        elif then == "close":
            assert u[k] == 0.0, (f, g, k, u[k])
        else:
            assert abs(u[k] - u[k - 1]) <= RATE * T * (1 + 1e-9), (f, g, k, u[k - 1:k + 1])
    inside = np.all(np.abs(x[OUT[1]:, 0]) < 2) and np.all(np.abs(x[OUT[1]:, 1]) < 4)
    if inside:                                      # the reading is back and plausible: fused again
        back = OUT[1] + round(0.25 / T)
        assert not late[back:].any(), (f, g, then, late[OUT[1]:].astype(int), x[OUT[1]:back + 5])
