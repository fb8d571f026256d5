"""Gains scheduled on the estimates (issue 27): `controller.schedule` gives `<name>_step` poles at
the corners of the box of parameters it estimates and mixes the corners' gains multilinearly at
the estimates.

Checked against independent evaluations: the C `_step` with a schedule is, bit for bit, the C
`_step` with step_poles whose gain fields are set before each step to the mixture NumPy computes
from the estimate the step ran on (the cart, one and two scheduled parameters, and random plants
beyond the zoo, hypothesis); the CasADi step function equals the C; the exact analysis checks
every corner and the gains between them; the design record carries the corners and ships them;
every bad schedule is a located error.
"""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import synth
from synth.design.record import DesignError, read_record_text, record_text
from synth.design.search import design_record, robust_design
from synth.design.shipped import check_record, shipped_law
from synth.emit.casadi.function import step_function
from synth.errors import SynthError
from synth.symbolic.gains import sampled_loop_stable, schedule_mixture, schedule_weights

from estimator_helpers import CStep, random_walk_readings
from helpers import analyze_error, fuzz_settings
from test_random_plants import ALLOWED_REFUSALS, STATES
from test_uncertainty import CART
from trees import expressions

POLES_LINE = "  poles: {y: [-8, -10]}\n"
#: corner poles: faster at the light cart (m min), slower at the heavy one
SCHEDULE = """  schedule:
    over: [m]
    step_poles:
      - {at: {m: min}, y: [-12, -15]}
      - {at: {m: max}, y: [-6, -9]}
"""


def cart_text(schedule: str = SCHEDULE, extra: str = "") -> str:
    assert CART.count(POLES_LINE) == 1
    return CART.replace(POLES_LINE, POLES_LINE + schedule).replace("  c: 0.5\n", "  c: 0.5\n" + extra)


def law_of(text: str):
    return synth.derive_law(synth.analyze(synth.load_model_text(text, "cart.yaml")))


def test_the_law_has_a_gain_field_per_corner():
    law = law_of(cart_text())
    assert [[str(g.sym) for g in c] for c in law.schedule_gains] == [["c0_y_step0", "c1_y_step0"],
                                                                     ["c0_y_step1", "c1_y_step1"]]
    assert [[g.value for g in c] for c in law.schedule_gains] == [[180.0, 27.0], [54.0, 15.0]]
    assert law.schedule_corner == {"c0_y_step0": "m min", "c1_y_step0": "m min",
                                   "c0_y_step1": "m max", "c1_y_step1": "m max"}
    assert not law.step_gains and not law.step_overrides
    roles = [(name, role) for name, _, role, *_ in synth.symbolic.interface.Interface.of(law).params
             if role == "scheduled_gain"]
    assert [n for n, _ in roles] == ["c0_y_step0", "c1_y_step0", "c0_y_step1", "c1_y_step1"]


def test_a_schedule_without_corner_poles_is_flat_at_the_poles():
    law = law_of(cart_text("  schedule: {over: m}\n"))
    assert [[g.value for g in c] for c in law.schedule_gains] == [[80.0, 18.0], [80.0, 18.0]]


def test_the_weights_are_those_of_multilinear_interpolation():
    assert schedule_weights([0.0]) == [1, 0] and schedule_weights([1.0]) == [0, 1]
    w = schedule_weights([0.25, 0.5])
    assert [float(x) for x in w] == [0.375, 0.125, 0.375, 0.125] and sum(w) == 1
    assert schedule_mixture([(180.0, 27.0), (54.0, 15.0)], [0.5]) == (117, 21)


def _position(z, lo: float, hi: float):
    """Where the estimate z is in [lo, hi], clamped to [0, 1], as the C computes it (in NumPy)."""
    t = (np.float64(z) - np.float64(lo)) / np.float64(hi - lo)
    return np.float64(0.0) if not t > 0 else min(t, np.float64(1.0))


def _mixture(law, ts) -> dict[str, float]:
    """The step_poles fields (c<j>_<output>_step) of the gains the schedule gives at positions `ts`,
    as the C computes them (in NumPy, the same order of operations): corner k weighs the product of
    t_i where bit i of k is set, else 1 - t_i."""
    out = {}
    for j, gain in enumerate(law.gains):
        total = None
        for k, corner in enumerate(law.schedule_gains):
            w = None
            for i, t in enumerate(ts):
                f = t if k >> i & 1 else np.float64(1.0) - t
                w = f if w is None else w * f
            term = w * np.float64(corner[j].value)
            total = term if total is None else total + term
        out[f"{gain.sym}_step"] = total
    return out


class _Cart:
    """The true cart (m_true, k_true x if given) in closed loop with a step, readings with noise."""

    def __init__(self, seed: int, m_true: float = 2.4, k_true: float = 0.0):
        self.rng, self.m, self.k = np.random.default_rng(seed), m_true, k_true
        self.x = np.zeros(2)
        self.t = 0.0

    def reading(self):
        d = 0.2 * np.sin(2.0 * self.t)
        return np.array([self.x[0] + self.rng.normal(0, 1e-5), d + self.rng.normal(0, 0.01)])

    def reference(self):
        w = 3.0
        return np.array([0.3 * np.sin(w * self.t), 0.3 * w * np.cos(w * self.t), -0.3 * w * w * np.sin(w * self.t)])

    def advance(self, u: float, period: float = 0.01, substeps: int = 20):
        h = period / substeps
        for _ in range(substeps):
            d = 0.2 * np.sin(2.0 * self.t)
            acc = (u - 0.5 * self.x[1] - self.k * self.x[0] + d) / self.m
            self.x = self.x + h * np.array([self.x[1], acc])
            self.t += h


def test_step_mixes_the_corners_gains_at_the_estimate_bit_for_bit(tmp_path):
    """_step with the schedule = _step with step_poles whose c<j>_y_step are set, before each step,
    to the mixture at the estimate of m that step runs on (read back from the state it leaves:
    the prediction holds a parameter); the CasADi step function = the C."""
    sched = law_of(cart_text())
    fixed = law_of(cart_text("  step_poles: {y: [-12, -15]}\n"))
    a, b = CStep(sched, tmp_path / "sched"), CStep(fixed, tmp_path / "fixed")
    cart = _Cart(3)
    assert a.init(cart.reading()) == b.init(cart.reading())
    iface = synth.symbolic.interface.Interface.of(fixed)
    names, defaults = [n for n, *_ in iface.params], [v for _, v, *_ in iface.params]
    m_index = _z_index(sched, "m")
    g = step_function(sched)
    p = a.params[:g.size1_in(4)]
    seen, compared = set(), 0
    for k in range(300):
        meas, ref = cart.reading(), cart.reference()
        z0, p0 = a.member("z").copy(), a.member("P").copy()
        # the CasADi function has no fault handling: the C's parameters learn only after a quiet spell
        learning = a.member("quiet")[0] * 0.01 >= 0.25
        sa, ua = a.step(meas, ref)
        z_m = a.member("z")[m_index]
        seen.add(round(float(z_m), 3))
        values = dict(zip(names, defaults))
        values.update(_mixture(sched, [_position(z_m, 1.5, 3.0)]))
        b.set_params([values[n] for n in names])
        b.state[:] = a.before
        sb, ub = b.step(meas, ref)
        assert sa == sb and ua.tobytes() == ub.tobytes(), k
        cart.advance(float(ua[0]))
        if sa & 0x3C0 == 0 and learning:
            u_ca, _ = (np.asarray(v).ravel() for v in g(z0, p0, meas, ref, p))
            assert u_ca == pytest.approx(ua, rel=1e-9, abs=1e-12)
            compared += 1
    assert len(seen) > 20 and compared > 100        # the estimate moved, so the gains did


def _z_index(law, name: str) -> int:
    from synth.symbolic.estimator import estimator_of
    return next(i for n, i, _, _ in estimator_of(law).parameters_estimated if n == name)


@pytest.fixture(autouse=True)
def _keep_state_before(monkeypatch):
    """CStep.step records the whole state it starts from (`before`), for `_replay`."""
    original = CStep.step

    def step(self, meas, ref):
        self.before = self.state.copy()
        return original(self, meas, ref)
    monkeypatch.setattr(CStep, "step", step)


def test_two_parameters_mix_four_corners_in_the_c_as_in_numpy(tmp_path):
    """Over (m, k): the C mixes four corners with weights prod t_i / (1 - t_i), equal bit for bit to
    the same formula in NumPy, at every step of a run where both estimates move."""
    text = cart_text("""  schedule:
    over: [m, k]
    step_poles:
      - {at: {m: min, k: min}, y: [-12, -15]}
      - {at: {m: max, k: min}, y: [-6, -9]}
      - {at: {m: min, k: max}, y: [-10, -11]}
      - {at: {m: max, k: max}, y: [-7, -8]}
""", "  k: {value: 0.5, min: 0.2, max: 1.0}\n").replace("(u - c*v + d)/m", "(u - c*v - k*x + d)/m") \
        .replace("  parameters: [m]", "  parameters: [m, k]")
    sched = law_of(text)
    assert len(sched.schedule_gains) == 4
    fixed = law_of(text.replace(text[text.index("  schedule:"):text.index("  sample_time")],
                                "  step_poles: {y: [-12, -15]}\n"))
    a, b = CStep(sched, tmp_path / "sched"), CStep(fixed, tmp_path / "fixed")
    cart = _Cart(5, 2.4, 0.7)
    a.init(cart.reading())
    b.init(cart.reading())
    iface = synth.symbolic.interface.Interface.of(fixed)
    names, defaults = [n for n, *_ in iface.params], [v for _, v, *_ in iface.params]
    index = [_z_index(sched, "m"), _z_index(sched, "k")]
    ts_seen = set()
    for k in range(300):
        meas, ref = cart.reading(), cart.reference()
        sa, ua = a.step(meas, ref)
        z = a.member("z")
        ts = [_position(z[i], lo, hi) for i, (lo, hi) in zip(index, ((1.5, 3.0), (0.2, 1.0)))]
        ts_seen.add(tuple(round(float(t), 2) for t in ts))
        values = dict(zip(names, defaults))
        values.update(_mixture(sched, ts))
        b.set_params([values[n] for n in names])
        b.state[:] = a.before
        sb, ub = b.step(meas, ref)
        assert sa == sb and ua.tobytes() == ub.tobytes(), k
        cart.advance(float(ua[0]))
    assert len(ts_seen) > 10


def test_the_float32_build_compiles_strict_with_a_schedule(tmp_path):
    CStep(law_of(cart_text()), tmp_path / "f32", "float")


def test_the_analysis_checks_the_corners_and_between_them():
    # each corner stable, the mixture too
    a = synth.analyze(synth.load_model_text(cart_text(), "cart.yaml"))
    assert a.gains.schedule_coefficients == (((180.0, 27.0),), ((54.0, 15.0),))
    assert not [w for w in a.warnings if "schedule" in w]
    # a corner unstable in the sampled loop: warned of, by corner
    fast = cart_text(SCHEDULE.replace("[-12, -15]", "[-120, -150]"))
    warnings = synth.analyze(synth.load_model_text(fast, "cart.yaml")).warnings
    assert any("corner m min" in w and "not stable" in w for w in warnings)


def test_between_stable_corners_the_mixture_can_be_unstable_and_the_analysis_says_so():
    """s^3 + c2 s^2 + c1 s + c0 is stable iff c2 c1 > c0 (all positive): along the line between two
    stable corners whose c1 and c2 grow together, c2 c1 - c0 is convex in t and dips below zero."""
    period = 0.001
    lo, hi = (0.9, 1.0, 1.0), (1000.0, 100.0, 11.0)         # (c0, c1, c2)
    mid = schedule_mixture([lo, hi], [0.5])
    assert sampled_loop_stable(lo, period) and sampled_loop_stable(hi, period)
    assert not sampled_loop_stable(mid, period)
    # the same corners in a model: each corner passes, the grid between them does not
    chain = """name: chain
states: {x: {}, v: {}, w: {}}
inputs: {u: {min: -1.0e6, max: 1.0e6}}
outputs: {y: x}
parameters:
  m: {value: 1.0, min: 0.5, max: 2.0}
dynamics: {x: v, v: w, w: u/m}
controller:
  poles: {y: [-1, -2, -3]}
  sample_time: 0.001
  schedule:
    over: [m]
    step_poles:
      - {at: {m: min}, y: [-1, "-0.01+0.949j", "-0.01-0.949j"]}
      - {at: {m: max}, y: [-10.1, "-0.45+9.94j", "-0.45-9.94j"]}
measurements:
  pos: {expr: x, noise: 1.0e-5}
estimator: {type: ekf, parameters: [m]}
"""
    a = synth.analyze(synth.load_model_text(chain, "chain.yaml"))
    corners = [tuple(float(c) for c in cs[0]) for cs in a.gains.schedule_coefficients]
    assert all(sampled_loop_stable(c, period) for c in corners)
    assert not sampled_loop_stable(schedule_mixture(corners, [0.5]), period), corners
    between = [w for w in a.warnings if "between the schedule's corners" in w]
    assert len(between) == 1 and "at m " in between[0], a.warnings
    assert not [w for w in a.warnings if "at the schedule's corner" in w], a.warnings


#: (replace this, by this) -> (key, message fragment)
BAD = {
    "not_estimated": ((SCHEDULE, SCHEDULE.replace("over: [m]", "over: [c]").replace("{m: m", "{c: m")
                       .replace("{m: min}", "{c: min}").replace("{m: max}", "{c: max}")),
                      ("controller.schedule.over.0", "'c' is not estimated")),
    "unknown_key": ((SCHEDULE, SCHEDULE + "    poles: 1\n"), ("controller.schedule.poles", "unknown key 'poles'")),
    "no_over": ((SCHEDULE, SCHEDULE.replace("    over: [m]\n", "")), ("controller.schedule.over", "names of")),
    "twice": ((SCHEDULE, SCHEDULE.replace("over: [m]", "over: [m, m]")), ("controller.schedule.over", "twice")),
    "corner_count": ((SCHEDULE, SCHEDULE.replace("      - {at: {m: max}, y: [-6, -9]}\n", "")),
                     ("controller.schedule.step_poles", "the 2 corners")),
    "corner_twice": ((SCHEDULE, SCHEDULE.replace("{m: max}", "{m: min}")),
                     ("controller.schedule.step_poles.1", "given twice")),
    "bad_at": ((SCHEDULE, SCHEDULE.replace("{m: max}", "{m: top}")),
               ("controller.schedule.step_poles.1", "min or max")),
    "no_poles": ((SCHEDULE, SCHEDULE.replace("{at: {m: max}, y: [-6, -9]}", "{at: {m: max}}")),
                 ("controller.schedule.step_poles.1", "output -> list")),
    "not_a_pole": ((SCHEDULE, SCHEDULE.replace("[-6, -9]", "[-6, x]")),
                   ("controller.schedule.step_poles.1.y", "not a number")),
    "unstable": ((SCHEDULE, SCHEDULE.replace("[-6, -9]", "[6, -9]")),
                 ("controller.schedule.step_poles.1.y", "")),
    "wrong_count": ((SCHEDULE, SCHEDULE.replace("[-6, -9]", "[-6, -9, -10]")),
                    ("controller.schedule.step_poles.1.y", "relative degree 2")),
    "with_step_poles": ((SCHEDULE, SCHEDULE + "  step_poles: {y: [-1, -2]}\n"),
                        ("controller.schedule", "not both")),
    "too_many": ((SCHEDULE, SCHEDULE.replace("over: [m]", "over: [m, c, x, v]")),
                 ("controller.schedule.over", "at most 3")),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_a_bad_schedule_is_a_located_error(name, tmp_path, capsys):
    (old, new), (key, fragment) = BAD[name]
    text = cart_text().replace(old, new)
    assert text != cart_text()
    _, line = analyze_error(text, tmp_path, capsys)
    assert f": {key}: " in line and fragment in line, line


def test_a_schedule_needs_a_range_and_an_estimator(tmp_path, capsys):
    no_range = cart_text().replace("m: {value: 2.0, min: 1.5, max: 3.0}", "m: {value: 2.0}")
    _, line = analyze_error(no_range, tmp_path, capsys)
    assert "controller.schedule.over" in line and ("range" in line or "estimat" in line), line
    no_estimator = cart_text().replace("  parameters: [m]\n", "")
    _, line = analyze_error(no_estimator, tmp_path, capsys)
    assert "controller.schedule.over.0: 'm' is not estimated" in line, line


def test_the_record_carries_the_corners_and_a_build_ships_them(tmp_path):
    model = synth.load_model_text(cart_text("  schedule: {over: [m]}\n"), str(tmp_path / "cart.yaml"))
    law = synth.derive_law(synth.analyze(model))
    design = robust_design(law)
    assert design.schedule is not None and len(design.schedule) == 2
    record = design_record(model, design, "test")
    text = record_text(record)
    assert "schedule:\n  - at: {m: min}\n    y: [" in text
    again = read_record_text(text, "cart.design.yaml")
    assert again.schedule == record.schedule
    check_record(again, model)
    shipped = shipped_law(model, record=again).law
    assert tuple(dict(zip(["y"], c)) for c in shipped.analysis.gains.schedule_poles) == \
        tuple(dict(c) for _, c in record.schedule)
    # the design gives no scenario away: every declared plant, shipped schedule vs the flat one
    from synth.sim.sampled_loop import declared_plants
    from synth.sim.simulate import ScenarioRunner
    flat = synth.derive_law(synth.analyze(model))
    for scenario in ("sine", "rest"):
        def worst(law_):
            r = ScenarioRunner(model, scenario, law_)
            return max(max(r.run(plant=ch).metrics["max_abs_error"].values()) for _, ch in declared_plants(model))
        assert worst(shipped) <= worst(design.law(flat)) * (1 + 1e-12)
    # a record for another schedule is refused, located
    bad = text.replace("  - at: {m: min}", "  - at: {m: max}", 1)
    with pytest.raises(DesignError, match="corner 0 is at m min"):
        check_record(read_record_text(bad, "cart.design.yaml"), model)
    unscheduled = synth.load_model_text(CART, str(tmp_path / "cart.yaml"))
    with pytest.raises(SynthError):
        check_record(read_record_text(text.replace(record.model_digest, unscheduled.digest), "c.design.yaml"),
                     unscheduled)


def test_tune_keeps_the_schedule_in_the_section_it_prints_and_refuses_measured_scenarios():
    from synth.errors import ScenarioError
    from synth.model.loader import load_model_text
    from synth.sweeps.tune import controller_section, tune
    model = load_model_text(cart_text(), "cart.yaml")
    with pytest.raises(ScenarioError, match="tune tunes one set"):
        tune(model, ["sine"], max_runs=2)
    text = controller_section({"y": (-8, -10)}, 0.01, "poles", None, model.controller.schedule)
    again = load_model_text(CART.replace("controller:\n" + POLES_LINE + "  sample_time: 0.01\n", text), "c.yaml")
    assert again.controller.schedule == model.controller.schedule


# --- random plants (beyond the zoo): the schedule's mixture, bit for bit against NumPy ---

RANDOM_COMPARED: list = []
RANDOM_SCHEDULE = """controller:
  poles: {y: [-2, -3]}
  sample_time: 0.02
  schedule:
    over: [kp]
    step_poles:
      - {at: {kp: min}, y: [-4, -5]}
      - {at: {kp: max}, y: [-3, -6]}
measurements:
  m1: x1
  m2: x3 + 0.1*x2
estimator: {type: ekf, parameters: [kp]}
"""


def _random_texts(k, family, f, g, h, kk):
    from test_random_plants import plant_text
    base = plant_text(k, family, f, g, h, kk)
    base = base.replace("dynamics:\n", "parameters:\n  kp: {value: 1.0, min: 0.5, max: 2.0}\ndynamics:\n")
    base = base.replace('  x3: "-x3 + ', '  x3: "-kp*x3 + ')     # kp is seen through m2, apart from d
    sched = base.replace("controller: {poles: {y: [-2, -3]}}\n", RANDOM_SCHEDULE)
    fixed = sched.replace(RANDOM_SCHEDULE[RANDOM_SCHEDULE.index("  schedule:"):RANDOM_SCHEDULE.index("measurements:")],
                          "  step_poles: {y: [-4, -5]}\n")
    return sched, fixed


@fuzz_settings(examples=3)
@given(st.lists(st.tuples(st.sampled_from(("plain", "switched")), *[expressions(STATES, max_leaves=6)] * 4),
                min_size=2, max_size=2))
def test_random_plants_step_mixes_the_corners_bit_for_bit(specs):
    """A random plant with a parameter the EKF estimates and a schedule over it: its C `_step` equals,
    bit for bit, the `_step` with step_poles whose gains are set before each step to the mixture NumPy
    computes at the estimate that step ran on; refusals are located."""
    import tempfile
    from pathlib import Path
    for k, spec in enumerate(specs):
        texts = _random_texts(k, *spec)
        try:
            sched, fixed = (synth.derive_law(synth.analyze(synth.load_model_text(t, f"plant{k}.yaml"))) for t in texts)
            from synth.symbolic.estimator import design_estimator
            design_estimator(sched)
        except SynthError as exc:
            assert str(exc).startswith(f"plant{k}.yaml"), str(exc)
            assert any(m in str(exc) for m in ALLOWED_REFUSALS + ("not observable",)), str(exc)
            continue
        corners = [[g.value for g in c] for c in sched.schedule_gains]
        iface = synth.symbolic.interface.Interface.of(fixed)
        names, defaults = [n for n, *_ in iface.params], [v for _, v, *_ in iface.params]
        index = _z_index(sched, "kp")
        with tempfile.TemporaryDirectory() as tmp:
            a, b = CStep(sched, Path(tmp) / "a"), CStep(fixed, Path(tmp) / "b")
            first, readings = random_walk_readings(k)
            assert a.init(first) == b.init(first)
            for meas, ref in readings:
                sa, ua = a.step(meas, ref)
                t = _position(a.member("z")[index], 0.5, 2.0)
                values = dict(zip(names, defaults))
                values.update(_mixture(sched, [t]))
                b.set_params([values[n] for n in names])
                b.state[:] = a.before
                sb, ub = b.step(meas, ref)
                assert sa == sb and ua.tobytes() == ub.tobytes() and a.state.tobytes() == b.state.tobytes()
                RANDOM_COMPARED.append(float(t))


def test_random_plants_were_compared():
    if not RANDOM_COMPARED:
        test_random_plants_step_mixes_the_corners_bit_for_bit()
    assert len(RANDOM_COMPARED) >= 20, len(RANDOM_COMPARED)
    # the estimate moved off its design point: mixtures strictly between the corners were compared
    assert len({round(t, 6) for t in RANDOM_COMPARED if 0 < t < 1}) > 5, sorted(set(RANDOM_COMPARED))[:10]
