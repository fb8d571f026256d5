"""Gains per configuration of the firmware (issue 27): `controller.step_poles` are the gains
`<name>_step` runs on the estimates, `poles` those of `<name>_control` on the full state.

Checked against independent evaluations: the C `_step` of a model with step_poles S is, bit for
bit, the C `_step` of the model whose poles are S (the cart, and random plants beyond the zoo);
its `_control` is that of the model without step_poles; the CasADi step function equals the C.  The design gives each configuration its own
gains only where that gives no scenario away (checked by simulating every declared plant).
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import synth
from synth.design.record import DesignError, read_record_text, record_text
from synth.design.search import configurations, design_record, robust_design
from synth.design.shipped import check_record, shipped_law
from synth.emit.casadi.function import step_function
from synth.sim.sampled_loop import declared_plants
from synth.sim.simulate import ScenarioRunner
from synth.errors import SynthError
from synth.symbolic.estimator import design_estimator

from estimator_helpers import CStep, random_walk_readings
from helpers import CController, analyze_error, fuzz_settings
from test_estimator import MEASURED
from test_random_plants import ALLOWED_REFUSALS, STATES, plant_text
from test_uncertainty import CART
from trees import expressions

POLES_LINE = "  poles: {y: [-8, -10]}\n"
STEP_LINE = "  step_poles: {y: [-12, -15]}\n"
#: a scenario on the full state beside CART's two on sensors
FULL_STATE = """  free:
    duration: 4.0
    sample_time: 0.01
    reference: {y: "0.3*sin(3*t)"}
    disturbance: {d: "0.2*sin(2*t)"}
    initial_state: {x: 0.0, v: 0.0}
"""


def cart_text(step_line: str = STEP_LINE, poles_line: str = POLES_LINE, full_state: bool = True) -> str:
    assert CART.count(POLES_LINE) == 1
    text = CART.replace(POLES_LINE, poles_line + step_line)
    return text + FULL_STATE if full_state else text


def model_of(text: str):
    return synth.load_model_text(text, "cart.yaml")


def law_of_text(text: str):
    return synth.derive_law(synth.analyze(model_of(text)))


def test_the_law_has_step_gain_fields_only_where_step_poles_are_given():
    law = law_of_text(cart_text())
    assert [str(g.sym) for g in law.step_gains] == ["c0_y_step", "c1_y_step"]
    assert [g.value for g in law.step_gains] == [180.0, 27.0]          # (s + 12)(s + 15)
    assert [g.value for g in law.gains] == [80.0, 18.0]                # (s + 8)(s + 10)
    assert law.step_overrides == (("c0_y", "c0_y_step"), ("c1_y", "c1_y_step"))
    assert not law_of_text(cart_text("")).step_gains


def _wandering(steps: int, seed: int):
    rng = np.random.default_rng(seed)
    pos = np.cumsum(rng.normal(0, 2e-3, steps))
    force = 0.2 * np.sin(np.arange(steps) * 0.05) + rng.normal(0, 0.01, steps)
    ref = np.stack([0.3 * np.sin(np.arange(steps) * 0.03), 0.09 * np.cos(np.arange(steps) * 0.03),
                    np.zeros(steps)], axis=1)
    return np.stack([pos, force], axis=1), ref


def test_step_runs_the_step_poles_bit_for_bit_and_control_keeps_the_poles(tmp_path):
    """_step of (poles P, step_poles S) = _step of (poles S), every output and the whole state, bit
    for bit; _control of (P, S) = _control of (P); the CasADi step function = the C."""
    split = law_of_text(cart_text())
    as_step = law_of_text(cart_text("", "  poles: {y: [-12, -15]}\n"))
    plain = law_of_text(cart_text(""))
    a, b = CStep(split, tmp_path / "split"), CStep(as_step, tmp_path / "as_step")
    meas, ref = _wandering(150, 1)
    assert a.init(meas[0]) == b.init(meas[0])
    g = step_function(split)
    p = a.params[:g.size1_in(4)]
    for k in range(len(meas)):
        z0, p0 = a.member("z").copy(), a.member("P").copy()
        (sa, ua), (sb, ub) = a.step(meas[k], ref[k]), b.step(meas[k], ref[k])
        assert sa == sb and ua.tobytes() == ub.tobytes(), k
        assert a.state.tobytes() == b.state.tobytes(), k
        if sa & 0x3C0 == 0:            # no fault handling (not in the CasADi function)
            u_ca, _ = (np.asarray(v).ravel() for v in g(z0, p0, meas[k], ref[k], p))
            assert u_ca == pytest.approx(ua, rel=1e-9, abs=1e-12)
    c_split, c_plain = CController(split, "double", tmp_path / "cs"), CController(plain, "double", tmp_path / "cp")
    rng = np.random.default_rng(2)
    x, r, d = rng.normal(0, 0.3, (50, 2)), rng.normal(0, 0.3, (50, 3)), rng.normal(0, 0.3, (50, 3))
    (u1, s1), (u2, s2) = c_split(x, r, d), c_plain(x, r, d)
    assert np.array_equal(u1, u2) and np.array_equal(s1, s2)
    # and the gains matter: _step with P differs
    c = CStep(plain, tmp_path / "plain")
    c.init(meas[0])
    a.init(meas[0])
    assert any(c.step(meas[k], ref[k])[1].tobytes() != a.step(meas[k], ref[k])[1].tobytes() for k in range(50))


def test_the_simulated_loop_runs_each_configuration_on_its_own_gains():
    split, as_step, plain = (model_of(t) for t in (cart_text(), cart_text("", "  poles: {y: [-12, -15]}\n"),
                                                      cart_text("")))

    def run(model, scenario):
        return ScenarioRunner(model, scenario, synth.derive_law(synth.analyze(model))).run(plant={"m": 2.6})
    for scenario, twin in (("sine", as_step), ("free", plain)):
        mine, theirs = run(split, scenario), run(twin, scenario)
        assert np.array_equal(mine.u, theirs.u), scenario
        assert mine.metrics["max_abs_error"] == theirs.metrics["max_abs_error"]
    assert not np.array_equal(run(split, "free").u, run(as_step, "free").u)


@pytest.mark.parametrize("old, new, key, fragment", [
    (POLES_LINE + STEP_LINE, "  coefficients: {y: [80, 18]}\n" + STEP_LINE, "controller.step_poles",
     "step_poles go with poles"),
    (STEP_LINE, "  step_poles: {y: [-12, -15, -20]}\n", "controller.step_poles.y", "give 2 step poles, not 3"),
    (STEP_LINE, "  step_poles: {z: [-12, -15]}\n", "controller.step_poles.z", "'z' is not an output"),
    (STEP_LINE, "  step_poles: {y: [-12, 15]}\n", "controller.step_poles.y", "is not stable"),
    (STEP_LINE, "  step_poles: {y: [-12, \"-15+2j\"]}\n", "controller.step_poles.y", "conjugate"),
    (STEP_LINE, "  step_poles: [-12, -15]\n", "controller.step_poles", "expected a mapping output -> list"),
    (STEP_LINE, "  step_poles: {y: [-12, \"fast\"]}\n", "controller.step_poles.y", "is not a number"),
    ("  c: 0.5\n", "  c: 0.5\n  c0_y_step: 1.0\n", "c0_y_step", "is taken by a declared name"),
])
def test_bad_step_poles_are_one_located_line(old, new, key, fragment, tmp_path, capsys):
    text = cart_text()
    assert text.count(old) == 1
    text = text.replace(old, new)
    if key == "c0_y_step":
        text = text.replace("v: (u - c*v + d)/m", "v: (u - c*v + d)/m + 0*c0_y_step")
    path, err = analyze_error(text, tmp_path, capsys)
    assert err.startswith(f"{path}:") and f": {key}: " in err and fragment in err, err


def test_step_poles_need_measurements(tmp_path, capsys):
    text = cart_text(full_state=False)
    head = text[:text.index("measurements:")]
    path, err = analyze_error(head + FULL_STATE.join(["scenarios:\n", ""]), tmp_path, capsys)
    assert ": controller.step_poles: " in err and "no 'measurements' section" in err, err


def _record(text: str, step_poles):
    model = model_of(text)
    r = design_record(model, robust_design(synth.derive_law(synth.analyze(model))), "0.0.0")
    return replace(r, step_poles=step_poles)


def test_a_design_file_with_step_poles_reads_back_and_is_shipped():
    text = cart_text("")
    record = _record(text, {"y": (-11 + 0j, -14 + 0j)})
    again = read_record_text(record_text(record), "cart.design.yaml")
    assert again == record and again.step_poles == {"y": (-11 + 0j, -14 + 0j)}
    shipped = shipped_law(model_of(text), record=again).law
    assert shipped.analysis.gains.step_poles == ((-11 + 0j, -14 + 0j),)
    assert [g.value for g in shipped.step_gains] == [154.0, 25.0]
    assert shipped.analysis.gains.poles == ((-8 + 0j, -10 + 0j),)


@pytest.mark.parametrize("step_poles, fragment", [
    ({"z": (-11 + 0j, -14 + 0j)}, "step_poles for z"),
    ({"y": (-11 + 0j,)}, "1 poles for 'y'"),
    ({"y": (-11 + 0j, 14 + 0j)}, "is not stable"),
])
def test_a_design_file_with_bad_step_poles_is_refused(step_poles, fragment):
    text = cart_text("")
    bad = read_record_text(record_text(_record(text, step_poles)), "cart.design.yaml")
    with pytest.raises(DesignError, match=fragment):
        check_record(bad, model_of(text))


def test_analyze_json_gives_the_step_poles(tmp_path, capsys):
    import json
    from synth.cli import main
    path = tmp_path / "cart.yaml"
    path.write_text(cart_text())
    assert main(["analyze", str(path), "--json"]) == 0
    ctl = json.loads(capsys.readouterr().out)["controller"]
    assert ctl["poles"] == {"y": [-8.0, -10.0]} and ctl["coefficients"] == {"y": [80.0, 18.0]}
    assert ctl["step_poles"] == {"y": [-12.0, -15.0]} and ctl["step_coefficients"] == {"y": [180.0, 27.0]}


def test_the_configurations_of_a_model():
    assert configurations(model_of(cart_text(""))) == {"poles": ("free",), "step_poles": ("sine", "rest")}
    assert configurations(model_of(cart_text("", full_state=False))) == {"poles": ("sine", "rest")}
    assert configurations(model_of(cart_text(full_state=False))) == {"step_poles": ("sine", "rest")}


def _worst(model, law, scenario) -> float:
    """The scenario's largest max|e| over the declared plants, penalties as the design counts them."""
    runner = ScenarioRunner(model, scenario, law)
    worst = 0.0
    for _, changes in declared_plants(model):
        m = runner.run(plant=changes).metrics
        worst = max(worst, max(m["max_abs_error"].values()) + 10 * m["saturated_fraction"]
                    + 100 * m["fallback_fraction"] + 1000 * m["diverged"])
    return worst


def test_a_design_per_configuration_gives_no_scenario_away():
    """The cart with m up to 9 (poles -30, -40 unstable there): one set for every scenario, then each
    configuration's refinement of it, kept only where no scenario's simulated worst case grows;
    what the record ships is what the design verified."""
    from synth.design.poles import with_poles
    text = cart_text("").replace("m: {value: 2.0, min: 1.5, max: 3.0}", "m: {value: 2.0, min: 1.5, max: 9.0}") \
        .replace(POLES_LINE, "  poles: {y: [-30, -40]}\n")
    model = model_of(text)
    law = synth.derive_law(synth.analyze(model))
    design = robust_design(law)
    assert design.changed and design.joint is not None, design.reason
    for fragment in ("for every scenario: ", "full state (_control): ", "on the measurements (_step): "):
        assert fragment in design.reason, design.reason
    assert all(c.stable for c in design.cases)
    record = read_record_text(record_text(design_record(model, design, "0.0.0")), "cart.design.yaml")
    shipped = shipped_law(model, record=record).law
    joint = with_poles(law, design.joint)          # one set: _control and _step alike
    designed = design.law(law)                      # the law of the design, without the record
    assert [g.value for g in designed.gains + designed.step_gains] == \
        [g.value for g in shipped.gains + shipped.step_gains]
    assert shipped.analysis.gains.poles[0] == tuple(design.poles["y"])
    assert (record.step_poles is None) == (design.step_poles is None or design.step_poles == design.poles)
    for scenarios in configurations(model).values():
        for scenario in scenarios:
            assert _worst(model, shipped, scenario) <= _worst(model, joint, scenario) * (1 + 1e-12), scenario


def test_tune_tunes_the_gains_its_scenarios_run(tmp_path, capsys):
    """With step_poles, tuning a scenario on sensors tunes _step's gains (and keeps the model's poles);
    scenarios of both kinds at once are refused, located."""
    from synth.cli import main
    path = tmp_path / "cart.yaml"
    path.write_text(cart_text())
    assert main(["tune", str(path), "--scenario", "sine", "--runs", "6"]) == 0
    out = capsys.readouterr().out
    assert "controller:\n  poles:\n    y: [-8, -10]\n  step_poles:\n    y: [" in out, out
    section = out[out.index("controller:"):]
    tuned = synth.load_model_text(cart_text("", "").replace("controller:\n", section.replace("  sample_time: 0.01\n", "")),
                                  "tuned.yaml")
    assert tuned.controller.poles == {"y": (-8 + 0j, -10 + 0j)} and tuned.controller.step_poles is not None
    assert main(["tune", str(path), "--scenario", "sine", "--scenario", "free", "--runs", "6"]) == 1
    err = capsys.readouterr().err
    assert f"{path}:" in err and ": controller.step_poles: " in err and "one kind at a time" in err, err


# --- random plants (beyond the zoo): _step with step_poles S is _step with poles S, bit for bit ---

RANDOM_COMPARED: list = []


@fuzz_settings(examples=3)
@given(st.lists(st.tuples(st.sampled_from(("plain", "switched")), *[expressions(STATES, max_leaves=6)] * 4),
                min_size=2, max_size=2))
def test_random_plants_step_runs_its_step_poles(specs):
    import tempfile
    from pathlib import Path
    for k, (family, f, g, h, kk) in enumerate(specs):
        base = plant_text(k, family, f, g, h, kk)
        texts = [base.replace("controller: {poles: {y: [-2, -3]}}", f"controller:\n  {line}" + MEASURED)
                 for line in ("poles: {y: [-2, -3]}\n  step_poles: {y: [-4, -5]}", "poles: {y: [-4, -5]}")]
        try:
            laws = [synth.derive_law(synth.analyze(synth.load_model_text(t, f"plant{k}.yaml"))) for t in texts]
            design_estimator(laws[0])
        except SynthError as exc:
            assert str(exc).startswith(f"plant{k}.yaml"), str(exc)
            assert any(m in str(exc) for m in ALLOWED_REFUSALS + ("not observable",)), str(exc)
            continue
        assert [g.value for g in laws[0].step_gains] == [g.value for g in laws[1].gains] == [20.0, 9.0]
        with tempfile.TemporaryDirectory() as tmp:
            a, b = CStep(laws[0], Path(tmp) / "a"), CStep(laws[1], Path(tmp) / "b")
            first, readings = random_walk_readings(k)
            assert a.init(first) == b.init(first)
            for meas, ref in readings:
                (sa, ua), (sb, ub) = a.step(meas, ref), b.step(meas, ref)
                assert sa == sb and ua.tobytes() == ub.tobytes() and a.state.tobytes() == b.state.tobytes()
                RANDOM_COMPARED.append(1)


def test_random_plants_were_compared():
    if not RANDOM_COMPARED:
        test_random_plants_step_runs_its_step_poles()
    assert len(RANDOM_COMPARED) >= 20, len(RANDOM_COMPARED)


def test_declared_step_poles_are_kept_where_stable_on_their_own_scenarios():
    design = robust_design(law_of_text(cart_text(full_state=False)))
    assert not design.changed and design.step_poles == {"y": (-12 + 0j, -15 + 0j)}, design.reason
    assert "stable on all 3 declared plants" in design.reason


@pytest.mark.parametrize("path", ["tests/models/mimo_valves.yaml", "tests/models/measured_cart.yaml",
                                  "examples/hydraulic_cylinder.yaml"])
def test_the_one_way_to_give_a_law_poles_is_exact_on_its_shortcut(path):
    """designed_law patches the gains where only the poles change: the same C, byte for byte, as the
    law derived again from the designed model; tune's fields are the same gains."""
    from synth.design.poles import gain_fields
    from synth.design.shipped import designed_law
    from synth.emit.c.code import emit_c
    from synth.symbolic.law import gain_symbol
    model = synth.load_model(path)
    law = synth.derive_law(synth.analyze(model))
    poles = {o.name: tuple(complex(1.3 * p.real, 0.7 * p.imag) for p in model.controller.poles[o.name])
             for o in law.analysis.outputs}
    patched = designed_law(model, poles, law=law)
    derived = designed_law(model, poles)
    assert patched is not derived and patched.gains == derived.gains
    for real in ("double", "float"):
        assert emit_c(patched, real) == emit_c(derived, real)
    assert {str(gain_symbol(g.output, g.order)): g.value for g in patched.gains} == gain_fields(poles)
