"""Fault injection on `<name>_step` (tests/fault_injection.py): seeded sequences of every event class
on the cylinder (EKF, estimated parameters) and on the cart (derivative filters, reference prefilter,
overlap), in double and float32, a plant integrated beside the step.  After every call: u finite
and inside its limits, only declared status bits, a finite state, the fallback while the tuning is
unsafe; twins bit-identical.  After every event: the estimate back within the model's tracking
accuracy within 1 s (no lock-up), and the tracking too except where the actuator bounds it (below).
`make bench` runs 100,000 sequences per build; here a few hundred, and a sanitized build."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import synth
from synth.emit.c.code import Interface
from fault_injection import EVENTS, FaultHarness, FaultResults
from synth.emit.c.estimator import STEP_STATUS
from helpers import CYLINDER, MODELS, ROOT
from synth.design.shipped import shipped_law

#: the cart moving back and forth between end stops (the zoo's scenario is a 2 s step, too short
#: for a sequence that settles, faults, and is watched for 1.5 s)
CART_MOVING = """  moving:
    duration: 8.0
    sample_time: 0.002
    reference: {y: "0.3*sin(2*t)"}
    disturbance: {d: "0.5*sin(3*t)"}
    initial_state: {x: 0.0, v: 0.6}
    plant:
      limits:
        x: {min: -1.0, max: 1.0, stop: v}
    sensors:
      pos: {resolution: 1.0e-5}
"""

#: where the tracking's return is bounded by the actuator, not by the step: a stuck or offset
#: sensor (the law moves the axis by the error while it lasts; the cart's filters cannot see a
#: stuck sensor at all), every sensor out (the axis coasts on the model or on the fallback), and on
#: the cart a dropout (its filters give the fallback while a sensor is gone)
#: (the cart's filters follow any plausible reading: readings of zero and multi-fault bursts of stuck,
#: offset or zero readings move its axis as a stuck or offset sensor does)
ACTUATOR_BOUND = {"cylinder": {"stuck", "offset", "all_out"},
                  "cart": {"stuck", "offset", "all_out", "dropout", "zero", "multi"}}
PER_EVENT = 24


def cart_model(directory: Path):
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / "measured_cart.yaml"
    path.write_text((MODELS / "measured_cart.yaml").read_text() + CART_MOVING)
    return synth.load_model(path)


def on_stops(name: str, duration: float, reference: str, disturbance: str, initial: str) -> str:
    """A scenario of the cylinder on what the testbed measures, on a plant with the testbed's end stops
    (and no pressure below zero): a fault that drives the valve open runs the piston into its stop."""
    return f"""  {name}:
    duration: {duration}
    sample_time: 0.004
    reference: {{y: "{reference}"}}
    disturbance: {{F_d: "{disturbance}"}}
    initial_state: {{{initial}}}
    sensors:
      s:   {{resolution: 1.0e-6}}
      p_A: {{noise: 5.0e+3}}
      p_B: {{noise: 5.0e+3}}
      F:   {{noise: 20.0}}
    plant:
      limits:
        x1: {{min: 0.0, max: 0.5, stop: x2}}
        x3: {{min: 0.0}}
        x4: {{min: 0.0}}
"""


#: bell_measured on the plant with end stops
CYLINDER_STOPS = on_stops("bell_measured_stops", 10.0, "0.05*sin(1.5*t) + 0.25", "20e3*exp(-(t - 3)**2/1.0)",
                          "x1: 0.25, x2: 0.075, x3: 25.3284e5, x4: 40.0e5")


def cylinder_model(directory: Path):
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / "hydraulic_cylinder.yaml"
    path.write_text(CYLINDER.read_text() + CYLINDER_STOPS)
    return synth.load_model(path)


#: the fallback the bench compares (issue 40 item 3): the valve centred while the encoder has had no
#: fused reading for 100 ms
CLOSE_ON_ENCODER = "{after: 100 ms, then: close, sensors: [s]}"


def _harness(case: str, real: str, directory: Path, **kw) -> FaultHarness:
    if case == "cylinder":
        # the shipped law (its design record is of the example as it is) on the copy's scenario
        law = shipped_law(synth.load_model(CYLINDER)).law
        return FaultHarness(cylinder_model(directory), "bell_measured_stops", real, directory, law=law, **kw)
    if case == "cylinder_close":
        # the same with CLOSE_ON_ENCODER (written into the text with the shipped poles)
        from helpers import shipped_cylinder_text, with_fallback
        text = with_fallback(shipped_cylinder_text(), CLOSE_ON_ENCODER)
        law = synth.derive_law(synth.analyze(synth.load_model_text(text, "hydraulic_cylinder.yaml")))
        return FaultHarness(cylinder_model(directory), "bell_measured_stops", real, directory, law=law, **kw)
    model = cart_model(directory)
    return FaultHarness(model, "moving", real, directory, **kw)


_BUILT: dict = {}


def _built(case: str, real: str, tmp_path_factory) -> FaultHarness:
    """One harness per build for the module (compiling and calibrating one takes seconds)."""
    if (case, real) not in _BUILT:
        _BUILT[case, real] = _harness(case, real, tmp_path_factory.mktemp(f"faults_{case}_{real}"))
    return _BUILT[case, real]


@pytest.fixture(params=[(c, r) for c in ("cylinder", "cart") for r in ("double", "float")],
                ids=lambda p: f"{p[0]}-{p[1]}")
def harness(request, tmp_path_factory):
    case, real = request.param
    return case, _built(case, real, tmp_path_factory)


def test_every_event_class_keeps_the_contract_and_recovers(harness):
    case, h = harness
    table = np.vstack([h.run(PER_EVENT, seed=11, event=e).table for e in EVENTS])
    summary = FaultResults(table, h.period).per_event()
    assert set(summary) == set(EVENTS)
    for event, row in summary.items():
        assert row["sequences"] == PER_EVENT
        assert row["violations"] == 0, (event, row)
        assert row["mismatches"] == 0, (event, row)
        assert row["lockups"] == 0, (event, row)            # the estimate back within 1 s
        if event not in ACTUATOR_BOUND[case]:
            assert row["tracking_slow"] == 0, (event, row)
    # the clean class never leaves the tolerance
    assert summary["none"]["estimate_max_s"] == 0.0 and summary["none"]["tracking_max_s"] == 0.0


@pytest.mark.parametrize("real", ["double", "float"])
def test_the_clean_runs_that_set_the_tolerances_track_within_5_mm(real, tmp_path_factory):
    """The tolerances come from clean runs on the nominal and every declared plant: they must be the
    machine's accuracy, not a failure's. (A step that held its state whenever an estimated parameter
    left its range by a correlated projection froze the EKF on a declared corner: the tracking
    tolerance became 300 mm, and every recovery criterion passed against it.)"""
    h = _built("cylinder", real, tmp_path_factory)
    assert h.tol_est <= 5e-3 and h.tol_track <= 5e-3, (h.tol_est, h.tol_track)


def test_the_harness_sees_a_step_without_gates(tmp_path_factory):
    """The criterion can fail: with the innovation gates opened (1e300 stds, as the firmware was
    before them) huge finite readings are fused: the estimate leaves the model's domain, and is held
    (the invariant's guard) or restarted, and is not back within a second, or the axis is kicked;
    with the gates, nothing shows."""
    h = _built("cylinder", "double", tmp_path_factory)
    defaults = h.defaults.copy()
    fields = [f[0] for f in Interface.of(h.runner.law).params]
    for name in fields:
        if name.startswith("gate_"):
            h.defaults[fields.index(name)] = 1e300
    broken = h.run(40, seed=3, event="huge").per_event()["huge"]
    h.defaults[:] = defaults
    healthy = h.run(40, seed=3, event="huge").per_event()["huge"]
    assert healthy["tracking_slow"] == 0 and healthy["lockups"] == 0
    assert broken["tracking_slow"] + broken["lockups"] > 0


def test_long_dropouts_of_every_sensor_while_moving_recover_within_a_second(harness):
    """Every sensor out for 1 to 2 s while the axis moves: the estimate back within 1 s."""
    case, h = harness
    table = h.run(60, seed=23, event="all_out").table
    long = table[table[:, 1] * h.period >= 1.0]
    assert len(long) >= 10
    assert (long[:, 3] == 1).all() and long[:, 2].sum() == 0
    assert (long[:, 4] * h.period).max() <= 1.0


SANITIZED = r"""
import sys
sys.path.insert(0, {tests!r})
from pathlib import Path
from test_fault_injection import _harness
h = _harness({case!r}, {real!r}, Path({directory!r}), flags=("-O1", "-g", "-fno-omit-frame-pointer",
             "-fsanitize=undefined,float-divide-by-zero,float-cast-overflow", "-fno-sanitize-recover=all"))
t = h.run({count}, seed=31).table
print(int(t[:, 2].sum()), int((t[:, 3] == 0).sum()))
"""


@pytest.mark.parametrize("case,real,count", [("cylinder", "double", 56), ("cart", "float", 280)])
def test_sanitized_firmware_runs_every_event_class_clean(case, real, count, tmp_path):
    """UBSan with the float division and float-cast checks, aborting on the first report: the step,
    the plant and the harness in one process per build (a report fails the run)."""
    code = SANITIZED.format(tests=str(ROOT / "tests"), case=case, real=real, directory=str(tmp_path), count=count)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    violations, lockups = (int(v) for v in proc.stdout.split())
    assert violations == 0 and lockups == 0


@pytest.mark.parametrize("real", ["float", "double"])
def test_an_estimate_that_leaves_physics_starts_over(real, tmp_path_factory):
    """make bench's sequence 35165 of seed 2026 (a p_A offset of -26.5 bar for 0.7 s): with the
    domain the declared range widened by its whole span, the float32 step's pressure estimates went
    to -143 and +346 bar after the reset, inside that domain, and the loop dithered for 1.7 s (a
    lock-up); with two fifths of the span the step starts over: the estimate back after 0.2 s."""
    h = _built("cylinder", real, tmp_path_factory)
    row, _ = h.trace(2026, 35165, event="offset")   # the event class given: the draws as with 14 classes
    assert row[0] == EVENTS.index("offset") and row[2] == 0
    assert row[3] == 1 and row[4] * h.period <= 0.3, row          # the estimate back
    assert row[7] == 1 and row[8] * h.period <= 0.7, row          # and the tracking


#: the piston held at 0.436 m, near the top end stop at 0.5 m, on the plant with end stops
CYLINDER_HOLD = on_stops("hold_measured_stops", 8.0, "0.436", "0", "x1: 0.436, x2: 0.0, x3: 25.3284e5, x4: 40.0e5")


@pytest.mark.parametrize("real", ["double", "float"])
def test_a_stuck_encoder_on_a_resting_axis_never_drives_it_into_its_end_stop(real, tmp_path):
    """Issue 40's sequence: the encoder sticks at a tiny value (2.2e-308, 0.436 m below the piston) for
    1.5 s while the piston rests at 0.436 m, 64 mm below its end stop; pressures and force read true.
    The rule "reset to a sensor whose innovation is steady" reset the position to 0 after 0.1 s, the
    law opened the valve fully and the piston ran into the stop at 0.5 m, and the returning readings
    were refused for more than a second.  The reset is one the machine could not have made (the
    encoder's reach, from the prediction's uncertainty, is millimetres): it is refused
    (UNREACHABLE), the estimate stays with the piston, and the returning readings are fused."""
    directory = tmp_path / "hold"
    directory.mkdir()
    (directory / "hydraulic_cylinder.yaml").write_text(CYLINDER.read_text() + CYLINDER_HOLD)
    law = shipped_law(synth.load_model(CYLINDER)).law
    h = FaultHarness(synth.load_model(directory / "hydraulic_cylinder.yaml"), "hold_measured_stops", real,
                     directory, law=law, calibrate=False)
    k0, duration = 125, int(round(1.5 / h.period))
    row, trace = h.scripted(start=250, k0=k0, duration=duration, sensor=0, event="zero", value=2.2e-308)
    status = trace[:, 2].astype(int)
    bits = {name: bit for name, bit, _ in STEP_STATUS}
    assert row[2] == 0                                          # the contract held
    during = status[k0 + 1:k0 + duration]
    assert (during & bits["UNREACHABLE"]).any()                 # the reset was refused, and said so
    assert not (during & bits["RESET"]).any()
    assert trace[:, 4].max() < 0.45                             # the piston never neared its stop
    assert row[10] < 1e-3                                       # the estimate within 1 mm throughout
    assert row[11] < 5e-3 and row[12] < 5e-3                    # the tracking within 5 mm throughout


def test_an_input_fallback_closes_the_valve_while_the_encoder_is_not_fused(tmp_path):
    """Issue 40 item 3: `inputs.U.fallback: {after: 100 ms, then: close, sensors: [s]}` on the plant
    with end stops.  The encoder reads 0 for 1.5 s while the piston rests at 0.436 m (refused:
    UNREACHABLE); from 0.1 s after its last fused reading the command is 0 with STATUS_TIMEOUT, and
    never before; when the encoder reads true again and is fused, the law's command is back and
    TIMEOUT gone (hold and rate: test_estimator, on the step alone)."""
    from helpers import shipped_cylinder_text, with_fallback
    from synth.emit.c.estimator import TIMEOUT_STATUS, state_layout
    from synth.symbolic.estimator import estimator_of
    text = with_fallback(shipped_cylinder_text(), CLOSE_ON_ENCODER)
    law = synth.derive_law(synth.analyze(synth.load_model_text(text, "fallback.yaml")))
    directory = tmp_path / "hold"
    directory.mkdir()
    (directory / "hydraulic_cylinder.yaml").write_text(CYLINDER.read_text() + CYLINDER_HOLD)
    h = FaultHarness(synth.load_model(directory / "hydraulic_cylinder.yaml"), "hold_measured_stops", "double",
                     directory, law=law, calibrate=False)
    k0, duration = 125, int(round(1.5 / h.period))
    row, trace = h.scripted(start=250, k0=k0, duration=duration, sensor=0, event="zero", value=0.0)
    status = trace[:, 2].astype(int)
    timeout = TIMEOUT_STATUS[1]
    layout = state_layout(estimator_of(law))
    offset = sum(size for member, size, _ in layout[:[m for m, *_ in layout].index("u")])
    u = trace[:, 4 + 4 + 4 + offset]                                  # the command, as the model sees it
    late = k0 + int(round(0.1 / h.period))                            # 0.1 s after the last fused reading
    assert row[2] == 0                                                # the contract held
    assert not (status[:late - 1] & timeout).any()
    assert (status[late + 1:k0 + duration] & timeout).all()
    assert np.all(u[late + 1:k0 + duration] == 0.0)
    back = k0 + duration + int(round(0.3 / h.period))                 # the encoder fused again
    assert not (status[back:] & timeout).any()
    assert trace[:, 4].max() < 0.45 and row[11] < 5e-3                # the piston held, the tracking within 5 mm
