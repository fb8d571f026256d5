"""Generated estimators, filters and `<name>_step` (issue 10): C against CasADi and SciPy, bad input.

The EKF's C (Jacobians by synth's chain rule through the definitions) is compared
with the CasADi estimator (Jacobians by CasADi's own differentiation) step by
step; the cascades (derivative and reference filters) with SciPy's exact ZOH
discretization of the same continuous filter; the overlap compensation with its
formula; random plants (hypothesis) check the EKF beyond the zoo.
"""
from __future__ import annotations

import dataclasses
import math
import sys

import numpy as np
import pytest
import sympy
from hypothesis import given
from hypothesis import strategies as st

import synth
from synth.emit.casadi.function import estimator_function
from synth.errors import ModelError, SynthError
from synth.sim.simulate import ScenarioRunner, run_scenario
from synth.symbolic.estimator import cascade_coefficients, design_estimator, estimator_of

from estimator_helpers import CStep
from helpers import CYLINDER, MODELS, fuzz_settings, law_of, shipped_cylinder_text, with_fallback
from test_random_plants import ALLOWED_REFUSALS, STATES, plant_text
from trees import expressions

CART = MODELS / "measured_cart.yaml"


def _replay(scenario: str, steps: int, lag: float = 0.0):
    """Measurements of a closed-loop run of the cylinder (plant state and disturbance, with noise),
    on a plant whose valve lags by `lag` [s]."""
    model = synth.load_model(CYLINDER)
    if lag:
        from synth.model.model import Actuator
        sc = {s.name: s for s in model.scenarios}[scenario]
        sc = dataclasses.replace(sc, plant=dataclasses.replace(sc.plant, actuators=(Actuator("U", lag=lag),)))
        model = dataclasses.replace(model, scenarios=tuple(sc if s.name == scenario else s for s in model.scenarios))
    result = run_scenario(model, scenario)
    rng = np.random.default_rng(3)
    x, d = result.plant_x[:steps], result.dist[:steps, 0]
    meas = np.stack([x[:, 0], x[:, 2], x[:, 3], d], axis=1)
    meas += rng.normal(0, 1, meas.shape) * np.array([3e-7, 5e3, 5e3, 20.0])
    return meas, result.ref[:steps]


def test_step_equals_the_casadi_estimator(tmp_path):
    law = law_of(str(CYLINDER))
    assert _step_against_casadi(law, tmp_path) == 9      # x, F_d and its derivative, E_oil, m_ta, F_c


def lagged_cylinder_law(tau: str = "5 ms"):
    """The example (its shipped poles) with its spool's lag modelled by the EKF (estimator.lags)."""
    text = shipped_cylinder_text().replace("  parameters: [E_oil, m_ta, F_c]",
                                           f"  parameters: [E_oil, m_ta, F_c]\n  lags: {{U: {tau}}}", 1)
    return synth.derive_law(synth.analyze(synth.load_model_text(text, "hydraulic_cylinder.yaml")))


def test_a_modelled_lag_is_a_state_of_the_ekf_and_the_c_equals_casadi(tmp_path):
    """estimator.lags: the spool is z's last entry, following U with its time constant; the plant's
    equations see it in place of U (in the dynamics and the definitions they use)."""
    law = lagged_cylinder_law()
    design = design_estimator(law)
    u, spool = law.model.input_syms[0], synth.symbol("U_spool")
    assert design.z_names[-1] == "U_spool" and design.lags == (("U", 9, 0.005),)
    assert sympy.simplify(design.f[-1] - (u - spool) / sympy.Float(0.005)) == 0
    nx = len(law.model.states)
    assert all(u not in e.free_symbols for e in design.f[:nx])
    assert all(u not in e.free_symbols for _, e in design.definitions)
    assert any(spool in e.free_symbols for _, e in design.definitions)
    assert dict(design.process_noise)["q_U_spool"] > 0 and design.z_initial[-1] == 0.0
    assert _step_against_casadi(law, tmp_path, lag=0.005) == 10      # replayed from a plant with the lag


def _step_against_casadi(law, tmp_path, lag: float = 0.0) -> int:
    """<name>_step of the C against the CasADi estimator over 300 samples of a replayed bell run (on a
    plant with a valve lag of `lag`); the number of z entries."""
    c = CStep(law, tmp_path)
    f = estimator_function(law)
    design = c.design
    nx, nz = len(law.model.states), len(design.z)
    p = c.params[:f.size1_in(4)]
    scale = np.array(design.z_scale)
    meas, ref = _replay("bell", 300, lag)
    assert c.init(meas[0]) == 0
    worst = 0.0
    for k in range(len(meas)):
        z0, p0 = c.member("z").copy(), c.member("P").copy()
        status, _ = c.step(meas[k], ref[k])
        assert status & 0xC0 == 0, status
        z_post, _, z_next, p_next = (np.asarray(v).ravel() for v in f(z0, p0, meas[k], c.member("u"), p))
        worst = max(worst, np.max(np.abs(z_post[:nx] - c.member("x")) / scale[:nx]),
                    np.max(np.abs(z_next - c.member("z")) / scale),
                    np.max(np.abs(p_next - c.member("P")) / np.maximum(1.0, np.abs(p_next))))
        dist = [i for kind, i in design.dist_source]
        assert np.allclose(c.member("dist"), z_post[dist], rtol=0, atol=1e-9 * scale[dist].max())
    assert worst < 1e-9, worst
    return nz


@pytest.mark.parametrize("root", ["p0", "pt"])
def test_the_prediction_through_a_zero_pressure_drop_is_finite_and_equals_casadi(tmp_path, root):
    """The valve's flow sqrt|dp| has an infinite derivative where the pressure drop vanishes: the EKF's
    Jacobian takes the root floored and the entry bounded (h |A_ij| <= TANGENT_LIMIT), the C and the
    CasADi estimator alike. Steps from a running estimate with both chamber pressures moved to within
    delta of p0 (or of pt), so that the valve's flow is at a root whichever way U opens it (readings
    equal to the estimate): C = CasADi off the root; at the root itself the C's prediction is
    followed (no ESTIMATOR status, where 0/0 used to skip it); and the covariance stays what it is far from the
    root (unbounded, the tangent grew the pressures' variances 1e9-fold at delta = 1e-9 Pa)."""
    from synth.symbolic.estimator import TANGENT_LIMIT
    law = law_of(str(CYLINDER))
    c = CStep(law, tmp_path)
    f = estimator_function(law)
    design = c.design
    nz = len(design.z)
    assert design.jac_steep == ((2, 2), (3, 3))      # d a1/d x3 and d a2/d x4: the valve's roots
    p = c.params[:f.size1_in(4)]
    scale = np.array(design.z_scale)
    at = {q.name: q.value for q in law.model.parameters}[root]
    meas, ref = _replay("bell", 60)
    c.init(meas[0])
    for k in range(len(meas)):
        c.step(meas[k], ref[k])
    start_z, start_p, start = c.member("z").copy(), c.member("P").copy(), c.state.copy()
    compared, variances = 0, {}
    for delta in (0.0, 1e-9, 1.0, 100.0, 1e4):
        c.state[:] = start
        z = c.member("z")
        z[:] = start_z
        z[2] = z[3] = at - delta if root == "p0" else at + delta
        z0, pp0 = z.copy(), start_p.copy()
        reading = np.array([z[0], z[2], z[3], z[4]])
        status, u = c.step(reading, ref[-1])
        assert status & 0x80 == 0, (delta, status)          # the prediction was followed
        assert np.isfinite(c.member("z")).all() and np.isfinite(c.member("P")).all(), delta
        variances[delta] = c.member("P")[[2 * (nz + 1), 3 * (nz + 1)]].copy()
        if delta == 0.0:
            # at the root itself the derivatives differ: SymPy's is sign(w)^2 / (2 sqrt|w|) with the
            # root floored, 0 there; CasADi's AD gives 0 * inf, which its bound turns into the bound
            continue
        _, _, z_next, p_next = (np.asarray(v).ravel() for v in f(z0, pp0, reading, c.member("u"), p))
        compared += 1
        assert np.max(np.abs(z_next - c.member("z")) / scale) < 1e-9, delta
        assert np.max(np.abs(p_next - c.member("P")) / np.maximum(1.0, np.abs(p_next))) < 1e-9, delta
    assert compared >= 4
    for delta, v in variances.items():
        assert np.all(v < 2.0 * variances[1e4]), (delta, v, variances[1e4])
    assert TANGENT_LIMIT == 2.0


#: samples after the velocity estimate crosses zero that count as "at the reversal" (0.1 s at 4 ms)
REVERSAL_SAMPLES = 25


def test_float32_step_follows_the_double_one(tmp_path):
    from synth.design.shipped import shipped_law
    law = shipped_law(synth.load_model(CYLINDER)).law      # the firmware as the example ships it
    double, single = CStep(law, tmp_path / "d"), CStep(law, tmp_path / "f", "float")
    meas, ref = _replay("bell", 1000)
    double.init(meas[0])
    single.init(meas[0])
    scale = np.array(double.design.z_scale)
    states = len(double.design.z) - len(double.design.parameters_estimated)
    worst = worst_parameter = worst_reversal = 0.0
    since_reversal = REVERSAL_SAMPLES
    for k in range(len(meas)):
        before = double.member("z")[1]
        double.step(meas[k], ref[k])
        status, u = single.step(meas[k], ref[k])
        assert status & 0xC0 == 0 and np.isfinite(u).all()
        # the velocity estimate crossing 0: the paper's friction jumps by 2 (F_c + F_s) = 1000 N there,
        # inside the prediction's substeps, and amplifies any rounding for a few samples
        since_reversal = 0 if np.sign(double.member("z")[1]) != np.sign(before) else since_reversal + 1
        gap = np.abs(single.member("z") - double.member("z")) / scale
        if since_reversal < REVERSAL_SAMPLES:
            worst_reversal = max(worst_reversal, np.max(gap[:states]))
        else:
            worst = max(worst, np.max(gap[:states]))
        worst_parameter = max(worst_parameter, np.max(gap[states:]))
    # scaled covariances keep float32 close: 1e-7 resolution of pressures of 1e7 Pa beside 1e-6 m
    assert worst < 1e-3, worst
    # and within a tenth of a second of a reversal (where a glibc expf one ulp apart already moved it
    # past 1e-3 on one machine and not on another) ten times that
    assert worst_reversal < 1e-2, worst_reversal
    # an estimated parameter integrates small innovations over the run, weakly excited (m_ta: its std
    # falls to an eighth): rounding moves it by a hundredth of its scale at most (0.1 kg of 100 kg)
    assert worst_parameter < 1e-2, worst_parameter


def test_a_float32_prediction_that_cannot_be_followed_is_held_and_reported(tmp_path):
    """Maglev's Jacobian 2 k i^2 / (m z^3) at the model box's floor of the gap (4 um) with 3 A grows
    the float32 tangent past its bound (2^50 for 5 quantities: where float's Phi P Phi' stays finite)
    within a substep: the prediction is held (z as the update left it, P grown by the process noise)
    with STATUS_ESTIMATOR, the command finite and in its limits; in the nominal hold nothing of it acts.
    (That the bound makes the float32 step provable is test_field's proof test.)"""
    from synth.design.shipped import shipped_law
    from synth.emit.c.estimator import tangent_bound
    law = shipped_law(synth.load_model(str(MODELS / "field" / "maglev.yaml"))).law
    c = CStep(law, tmp_path, "float")
    ref = np.array([0.01, 0.0, 0.0, 0.0])
    assert c.init(np.array([0.01, 0.7])) & 128 == 0
    for _ in range(20):
        status, u = c.step(np.array([0.01, 0.7]), ref)
        assert status & 128 == 0
    z = c.member("z")
    z[0], z[1], z[2] = 4e-6, 0.0, 3.0       # an estimate where the linearization cannot be followed
    held = z.copy()
    status, u = c.step(np.full(2, np.nan), ref)      # readings missing: the update leaves z as it is
    assert status & 128 and np.isfinite(u).all() and -30.0 <= u[0] <= 30.0
    assert np.isfinite(c.state).all()
    assert np.array_equal(c.member("z")[:3], held[:3]) or status & 512      # held (or restarted)
    assert tangent_bound("float", len(c.design.z)) == 2.0 ** 50


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_nonfinite_measurement_is_skipped_and_never_poisons_the_state(tmp_path, bad):
    law = law_of(str(CYLINDER))
    c = CStep(law, tmp_path)
    meas, ref = _replay("bell", 60)
    c.init(meas[0])
    for k in range(50):
        c.step(meas[k], ref[k])
    for slot in range(4):
        before = c.state.copy()
        m = meas[50].copy()
        m[slot] = bad
        status, u = c.step(m, ref[50])
        assert status & 64 and np.isfinite(c.state).all() and np.isfinite(u).all() and abs(u[0]) <= 1.0
        assert not np.array_equal(before, c.state)    # the other measurements and the prediction still act
    status, u = c.step(np.full(4, bad), ref[51])
    assert status & 64 and np.isfinite(c.state).all()
    assert c.init(np.full(4, bad)) & 64 and np.isfinite(c.state).all()


def test_bad_tuning_is_reported_by_params_update_and_never_poisons_the_state(tmp_path):
    law = law_of(str(CYLINDER))
    c = CStep(law, tmp_path)
    fields = [f[0] for f in synth.emit.c.code.Interface.of(law).params]
    values = [f[1] for f in synth.emit.c.code.Interface.of(law).params]
    update = getattr(c.dll, "hydraulic_cylinder_params_update")
    meas, ref = _replay("bell", 5)
    for field, value in (("r_s", 0.0), ("T_s", -1.0), ("q_x2", np.nan), ("sigma0_x2", -1.0)):
        vals = list(values)
        vals[fields.index(field)] = value
        c.set_params(vals)
        assert update(c.params.ctypes.data) & 32, field
        c.init(meas[0])
        for k in range(5):
            _, u = c.step(meas[k], ref[k])
            assert np.isfinite(c.state).all() and np.isfinite(u).all(), field


def test_disturbance_observer_without_the_force_sensor():
    """bell_no_force_sensor: the EKF estimates F_d and dF_d/dt from position and pressures (with the
    poles a build ships; m_ta and F_c, confounded with F_d without the force sensor, are not estimated)."""
    from synth.design.shipped import shipped_law
    model = synth.load_model(CYLINDER)
    result = run_scenario(model, "bell_no_force_sensor", shipped_law(model).law)
    assert result.metrics["warnings"] and all("is not observable and not estimated" in w
                                              for w in result.metrics["warnings"])
    est = result.metrics["estimation"]
    assert result.metrics["sensors"]["measurements"] == ["s", "p_A", "p_B"]
    assert est["F_d_0"]["rms"] < 200.0        # of a 20 kN bell
    assert result.metrics["max_abs_error"]["y"] < 3e-3
    assert result.metrics["fallback_fraction"] == 0


def test_measured_scenarios_are_seeded_and_report_estimation_errors(tmp_path):
    model = synth.load_model(CYLINDER)
    runner = ScenarioRunner(model, "bell_measured")
    a, b = runner.run(), runner.run()
    assert a.metrics["max_abs_error"] == b.metrics["max_abs_error"]
    assert set(a.metrics["estimation"]) == {"x1", "x2", "x3", "x4", "F_d_0", "F_d_1", "E_oil", "m_ta", "F_c"}
    assert a.metrics["estimation"]["x2"]["rms"] < 5e-3
    other = dataclasses.replace({s.name: s for s in model.scenarios}["bell_measured"], seed=7)
    changed = dataclasses.replace(model, scenarios=(other,))
    c = ScenarioRunner(changed, "bell_measured").run()
    assert c.metrics["max_abs_error"] != a.metrics["max_abs_error"]
    paths = synth.write_result(a, tmp_path)
    assert [p.name for p in paths] == ["bell_measured.csv", "bell_measured.json", "bell_measured.png"]


def test_sensor_delay_bias_and_resolution():
    from synth.sim.simulate import _Sensors
    model = synth.load_model(CART)
    scenario = dataclasses.replace(model.scenarios[0], sensors=(
        synth.model.model.Sensor("pos", resolution=0.01, delay=2, bias=0.003),))
    sensors = _Sensors(law_of(str(CART)), scenario, model)
    sensors.start(10)
    seen = [sensors.measure(k, np.array([0.1 * k, 0.0]), np.array([0.0]))[0] for k in range(5)]
    # 0.1 k + 0.003 rounded to 0.01, two samples late (the first held)
    assert seen == pytest.approx([0.0, 0.0, 0.0, 0.1, 0.2])


# --- filters, reference filter, overlap: the cart on position and force only

def _cascade_reference(w: float, period: float, order: int):
    """SciPy's exact ZOH discretization of n lags w/(s + w) in series: (Phi, Gamma)."""
    from scipy.signal import cont2discrete
    a = np.diag(np.full(order, -w)) + np.diag(np.full(order - 1, w), -1)
    b = np.zeros((order, 1))
    b[0, 0] = w
    phi, gamma, *_ = cont2discrete((a, b, np.eye(order), np.zeros((order, 1))), period, method="zoh")
    return phi, gamma[:, 0]


@pytest.mark.parametrize("w,period,order", [(200.0, 0.002, 2), (20.0, 0.002, 3), (5.0, 1.0, 4), (1e3, 1.0, 2)])
def test_cascade_coefficients_equal_scipy(w, period, order):
    phi_col, gamma = cascade_coefficients(w, period, order)
    phi, gamma_ref = _cascade_reference(w, period, order)
    for i in range(order):
        for j in range(order):
            assert phi[i, j] == pytest.approx(phi_col[i - j] if i >= j else 0.0, abs=1e-12)
    assert gamma == pytest.approx(list(gamma_ref), rel=1e-9, abs=1e-15)


def test_filters_reference_filter_and_overlap_in_c(tmp_path):
    law = law_of(str(CART))
    design = design_estimator(law)
    assert design.kind == "filters" and [f.order for f in design.filters] == [2]
    assert design.estimated == ("v",)
    c = CStep(law, tmp_path)
    period, w, wr = 0.002, 200.0, 20.0
    phi, gamma = _cascade_reference(w, period, 2)
    rphi, rgamma = _cascade_reference(wr, period, 3)
    t = np.arange(600) * period
    pos = 0.1 * np.sin(2 * t)
    c.init(np.array([pos[0], 0.0]))
    xi, rxi = np.full(2, pos[0]), np.zeros(3)
    for k in range(len(t)):
        status, u = c.step(np.array([pos[k], 0.1]), np.array([0.2]))
        xi = phi @ xi + gamma * pos[k]
        rxi = rphi @ rxi + rgamma * 0.2
        assert c.member("filt") == pytest.approx(xi, abs=1e-12)
        # the law gets the raw position, the cascade's derivative as velocity and the filtered reference
        assert c.member("x") == pytest.approx([pos[k], w * (xi[0] - xi[1])], abs=1e-9)
        # (the C's prefilter is a scaled companion form: another realization of the same w^3/(s + w)^3,
        # sampled exactly too, so its outputs equal the cascade's)
        assert c.member("ref") == pytest.approx([rxi[2], wr * (rxi[1] - rxi[2]),
                                                 wr * wr * (rxi[0] - 2 * rxi[1] + rxi[2])], abs=1e-9)
        # overlap 0.5 with a linear band of 0.1: the command, and what the model assumes it does
        v = c.member("u")[0]
        if abs(u[0]) < 10.0:
            expect = v + math.copysign(0.5, v) if abs(v) >= 0.1 else v * 6.0
            assert u[0] == pytest.approx(expect, abs=1e-9)
        else:
            assert status & 1 and v == pytest.approx(math.copysign(9.5, u[0]))
    # after the transient the filtered velocity follows 0.2 cos(2t) within the cascade's lag (2/w and
    # at most a sample): |error| <= amplitude * omega * lag
    assert abs(c.member("x")[1] - 0.2 * math.cos(2 * t[-1])) < 0.2 * 2 * (2 / w + period)


def test_params_update_refuses_any_field_not_finite_and_an_estimated_nominal_outside_its_range(tmp_path):
    """Every parameter, gain and tuning field NaN or Inf, and the nominal of an estimated parameter
    outside its declared range (where its estimate starts): DOMAIN, valid 0, and _step gives the
    fallback with the state untouched (fault fuzzing of the issue: m_ta = inf was accepted, then z
    went non-finite)."""
    from synth.emit.c.code import STATUS, Interface, params_buffer, params_update_function
    domain = dict((n, bit) for n, bit, _ in STATUS)["DOMAIN"]
    law = law_of(str(CYLINDER))
    c = CStep(law, tmp_path)
    update = params_update_function(c.dll, law)
    defaults = {f: v for f, v, *_ in Interface.of(law).params}

    def values(changes):
        return [changes.get(f, v) for f, v in defaults.items()]

    def run(changes):
        buf = params_buffer(law, values(changes), np.float64)
        return update(buf.ctypes.data), buf[-1]      # the status, and `valid` (the struct's last)

    assert run({}) == (0, 1.0)
    for field in defaults:
        for bad in (math.inf, -math.inf, math.nan):
            status, flag = run({field: bad})
            assert status & domain and flag == 0.0, (field, bad)
    for name, _, lo, hi in c.design.parameters_estimated:
        for bad in (lo - abs(lo) * 0.01 - 1e-9, hi + abs(hi) * 0.01 + 1e-9):
            status, flag = run({name: bad})
            assert status & domain and flag == 0.0, (name, bad)
        assert run({name: lo}) == (0, 1.0) and run({name: hi}) == (0, 1.0)
    c.set_params(values({"m_ta": math.inf}))
    nm = len(c.design.measurements)
    c.init(np.zeros(nm))
    before = c.state.copy()
    status, u = c.step(np.zeros(nm), np.zeros(4))
    # the state untouched but for the sensors' reaches: unfollowed, the machine may be anywhere
    from synth.emit.c.estimator import reach_caps
    assert np.array_equal(c.member("reach"), reach_caps(c.design))
    c.member("reach")[:] = 0.0          # as _init left it (every sensor read)
    assert status & domain and u[0] == 0.0 and np.array_equal(c.state, before)
    # the T_s the firmware runs with is accepted within 100x of the design's, either way
    assert run({"T_s": 0.004 * 99})[1] == 1.0 and run({"T_s": 0.004 * 101})[1] == 0.0
    assert run({"T_s": 0.004 / 99})[1] == 1.0 and run({"T_s": 0.004 / 101})[1] == 0.0


def test_filters_without_reference_filter_build_and_take_the_references_as_given(tmp_path):
    """The fuzzer (seed 27) found the filters' step without a reference prefilter writing an unused
    finite test (-Werror: the build refused its own C, exit 2). The references reach the law as given."""
    text = CART.read_text().replace("reference_filter: {y: 20}\n", "")
    assert "reference_filter" not in text
    law = synth.derive_law(synth.analyze(synth.load_model_text(text, "cart.yaml")))
    files = synth.build_files(law)
    assert "measured_cart_finite" not in files["measured_cart.c"]
    c = CStep(law, tmp_path)
    c.init(np.array([0.0, 0.0]))
    ref = np.array([0.2, 0.0, 0.0])
    c.step(np.array([0.0, 0.0]), ref)
    assert c.member("ref") == pytest.approx(ref)


@pytest.mark.parametrize("poles", [["-20", "-30+10j", "-30-10j"], ["-5", "-400", "-3000"], ["-50", "-50", "-50"]])
def test_reference_prefilter_with_its_own_poles_equals_scipy(poles, tmp_path):
    """Declared poles (complex pairs, widely spread): y_f and its derivatives equal SciPy's exact ZOH
    discretization of the unscaled companion form (states y_f, y_f', y_f'') of the same polynomial."""
    from scipy.signal import cont2discrete
    text = CART.read_text().replace("reference_filter: {y: 20}", f"reference_filter: {{y: [{', '.join(poles)}]}}")
    law = synth.derive_law(synth.analyze(synth.load_model_text(text, "cart.yaml")))
    c = CStep(law, tmp_path)
    coeffs = np.poly([complex(p) for p in poles]).real          # s^3 + c1 s^2 + c2 s + c3
    a = np.array([[0, 1, 0], [0, 0, 1], [-coeffs[3], -coeffs[2], -coeffs[1]]])
    b = np.array([[0], [0], [coeffs[3]]])
    phi, gamma, *_ = cont2discrete((a, b, np.eye(3), np.zeros((3, 1))), 0.002, method="zoh")
    c.init(np.array([0.0, 0.0]))
    xi = np.zeros(3)
    rng = np.random.default_rng(1)
    for k in range(400):
        r = 0.2 if k < 200 else float(rng.uniform(-0.5, 0.5))
        c.step(np.array([0.0, 0.0]), np.array([r]))
        xi = phi @ xi + gamma[:, 0] * r
        assert c.member("ref") == pytest.approx(xi, rel=1e-9, abs=1e-9 * np.max(np.abs(xi)) + 1e-12)


def test_a_prefilter_too_fast_for_the_exponentials_scaling_holds_and_says_so(tmp_path):
    """The prefilter's matrix exponential takes at most MAX_SQUARINGS squarings (params_update's work
    bounded whatever the fields hold): the cart's w T times its companion norm (8 w T) just inside
    2^15 is discretized (the filter then passes the reference on within a sample, as the exact ZOH
    does), just outside it holds with DOMAIN (Phi = I, Gamma = 0) and the step runs the fallback."""
    from synth.emit.c.code import STATUS, Interface, params_buffer, params_update_function
    from synth.emit.c.estimator import MAX_SQUARINGS
    domain = dict((n, bit) for n, bit, _ in STATUS)["DOMAIN"]
    law = law_of(str(CART))
    c = CStep(law, tmp_path)
    update = params_update_function(c.dll, law)
    defaults = {f: v for f, v, *_ in Interface.of(law).params}
    limit = 2.0 ** MAX_SQUARINGS / 2 / (8 * defaults["T_s"])       # the largest w the scaling takes
    for w, ok in ((0.99 * limit, True), (1.01 * limit, False)):
        buf = params_buffer(law, [w if f == "wr_y" else v for f, v in defaults.items()], np.float64)
        status = update(buf.ctypes.data)
        assert bool(status & domain) is not ok and buf[-1] == (1.0 if ok else 0.0), (w, status)
        c.set_params([w if f == "wr_y" else v for f, v in defaults.items()])
        c.init(np.array([0.0, 0.0]))
        status, _ = c.step(np.array([0.0, 0.0]), np.array([0.2]))
        if ok:
            assert c.member("ref")[0] == pytest.approx(0.2, rel=1e-9), c.member("ref")
        else:
            assert status & domain


@pytest.mark.parametrize("then", ["hold", "rate"])
def test_an_input_fallback_holds_or_rate_limits_the_command_while_the_encoder_is_missing(then, tmp_path):
    """Issue 40 item 3 on the step alone: the cylinder at rest, the encoder missing (NaN) for 0.4 s and
    the reference stepping 10 mm meanwhile.  Without a fallback the law opens the valve fully on the
    estimate alone; with `fallback: {after: 100 ms, then: hold | rate, rate: 0.5}` it keeps the last
    command, or moves at most 0.5 per s, from 0.1 s after the encoder's last fused reading
    (STATUS_TIMEOUT) until the encoder is back."""
    from synth.emit.c.estimator import TIMEOUT_STATUS

    def run(fallback, directory):
        text = with_fallback(shipped_cylinder_text(), fallback) if fallback else shipped_cylinder_text()
        c = CStep(synth.derive_law(synth.analyze(synth.load_model_text(text, "fb.yaml"))), directory)
        p_a, area, phi = 40e5, 3.1172e-3, 1.6754
        meas = np.array([0.25, p_a, (p_a * area - 500.0) * phi / area, 0.0])     # at rest, the friction held
        c.init(meas)
        out = []
        for k in range(160):
            m = meas.copy()
            m[0] = math.nan if 50 <= k < 150 else m[0]
            status, u = c.step(m, np.array([0.25 if k < 80 else 0.26, 0.0, 0.0, 0.0]))
            out.append((status, float(u[0])))
        return np.array([s for s, _ in out]), np.array([u for _, u in out])
    _, free = run(None, tmp_path / "none")
    assert free[80:150].max() == 1.0                        # on the estimate alone: fully open
    rate = ", rate: 0.5" if then == "rate" else ""
    status, u = run(f"{{after: 100 ms, then: {then}{rate}, sensors: [s]}}", tmp_path / then)
    late = (status & TIMEOUT_STATUS[1]) != 0
    first = int(np.argmax(late))
    assert first == 50 + round(0.1 / 0.004) - 1 and late[first:150].all() and not late[151:].any(), late
    if then == "hold":
        assert np.all(u[first:150] == u[first - 1])
    else:
        assert np.all(np.abs(np.diff(u[first - 1:150])) <= 0.5 * 0.004 * (1 + 1e-9))
        assert u[149] - u[first] > 0.1                      # toward the law's command, at the rate
    assert u[first:150].max() < 0.2


def test_a_plausible_reading_ends_a_run_of_rejections_in_the_filters_step(tmp_path):
    """Found by measuring how fast sensors are back after a fault (fault bench, `never_back`): the
    filters' step counted an implausible reading as rejected and never cleared the count when the
    readings were plausible again, so a 3-sample burst left `rejected` at 3 for ever (199 of 400 huge
    bursts on the cart never back) and every later burst added to it until a single bad reading reset
    the filters. A plausible reading ends the run, as the EKF's fused one does."""
    c = CStep(law_of(str(CART)), tmp_path)
    c.init(np.array([0.0, 0.0]))
    ref = np.array([0.0])
    for k in range(5):
        c.step(np.array([0.0, 0.0]), ref)
    for k in range(3):
        status, _ = c.step(np.array([10.0, 0.0]), ref)      # outside x's range [-1, 1]: implausible
        assert status & 256
    assert c.member("rejected")[0] == 3.0
    c.step(np.array([0.0, 0.0]), ref)
    assert c.member("rejected")[0] == 0.0 and c.member("missing")[0] == 0.0


def test_casadi_filters_function_equals_the_c(tmp_path):
    law = law_of(str(CART))
    c = CStep(law, tmp_path)
    f = estimator_function(law)
    assert f.name_in() == ["filt", "meas", "p"]
    p = c.params[:f.size1_in(2)]
    c.init(np.array([0.0, 0.0]))
    for k in range(50):
        before = c.member("filt").copy()
        meas = np.array([0.01 * k, 0.0])
        c.step(meas, np.array([0.2]))
        assert np.asarray(f(before, meas, p)).ravel() == pytest.approx(c.member("filt"), abs=1e-12)


def test_overlap_compensation_restores_the_zero_lapped_valve():
    """A drive with the overlap the model declares: compensated, the cart tracks as with a zero-lapped
    drive and no compensation; uncompensated, the deadband leaves an error several times larger."""
    base = synth.load_model(CART)
    scenario = base.scenarios[0]
    lapped = dataclasses.replace(scenario, plant=synth.model.model.Plant(
        actuators=(synth.model.model.Actuator("u", overlap=0.5),)))
    plain = (dataclasses.replace(base.inputs[0], overlap=0.0, overlap_band=0.0),)

    def settled_error(model, sc):
        r = ScenarioRunner(dataclasses.replace(model, scenarios=(sc,)), "step").run()
        return float(np.abs(r.y_ref - r.y)[r.t > 1.0].max())
    ideal = settled_error(dataclasses.replace(base, inputs=plain), scenario)
    compensated = settled_error(base, lapped)
    uncompensated = settled_error(dataclasses.replace(base, inputs=plain), lapped)
    assert compensated < 1.5 * ideal and uncompensated > 3 * compensated, (ideal, compensated, uncompensated)


# --- bad input: located, one line, exit 1

def _with(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


BAD = [
    ("  s:   {expr: x1, unit: m, description: incremental encoder, noise: 3.0e-7}",
     "  s:   {expr: x9, unit: m}", "measurements.s.expr", "unknown symbol 'x9'"),
    ("  s:   {expr: x1, unit: m, description: incremental encoder, noise: 3.0e-7}",
     "  s:   {expr: U, unit: m}", "measurements.s", "not on an input"),
    ("noise: 3.0e-7}", "noise: -1.0}", "measurements.s.noise", "positive"),
    ("noise: 3.0e-7}", "noise: .nan}", "measurements.s.noise", "not a finite number"),
    ("      s:   {resolution: 1.0e-6}", "      s:   {delay: 1.5}", "scenarios.bell_measured.sensors.s.delay",
     "whole number"),
    ("      s:   {resolution: 1.0e-6}", "      s:   {noise: -3}", "scenarios.bell_measured.sensors.s.noise",
     "must not be negative"),
    ("      s:   {resolution: 1.0e-6}", "      s:   {noise: .nan}", "scenarios.bell_measured.sensors.s.noise",
     "not a finite number"),
    ("      s:   {resolution: 1.0e-6}", "      speed: {noise: 1}", "scenarios.bell_measured.sensors.speed",
     "unknown key 'speed'"),
    ("reserve), min: -1.0, max: 1.0,", "reserve), min: -1.0, max: 1.0, overlap: 1.5,", "inputs.U.overlap",
     "outside the input's range"),
    ("reserve), min: -1.0, max: 1.0,", "reserve), min: -1.0, max: 1.0, overlap: -0.1,", "inputs.U.overlap",
     "outside the input's range"),
]


@pytest.mark.parametrize("old,new,key,message", BAD, ids=[b[2] + ":" + b[3][:12] for b in BAD])
def test_bad_measurement_input_is_located(old, new, key, message, tmp_path, capsys):
    from synth.cli import main
    path = tmp_path / "m.yaml"
    path.write_text(_with(CYLINDER.read_text(), old, new))
    assert main([str(path), "-o", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f": {key}: " in err and message in err, err
    line = int(err.split(":")[1])
    assert line == next(i for i, ln in enumerate(path.read_text().splitlines(), 1) if new.strip() in ln), err


UNOBSERVABLE = """
name: hidden_position
states: {x: {min: -1, max: 1}, v: {min: -1, max: 1}}
inputs: {u: {min: -1, max: 1}}
outputs: {y: x}
dynamics: {x: v, v: -v + u}
controller: {poles: {y: [-2, -3]}, sample_time: 0.01}
measurements: {speed: v}
"""


def test_an_unobservable_quantity_is_named(tmp_path, capsys):
    from synth.cli import main
    path = tmp_path / "hidden.yaml"
    path.write_text(UNOBSERVABLE)
    assert main([str(path), "-o", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err.strip()
    assert ": measurements: x cannot be reconstructed: not observable from the measurements (speed)" in err, err


@pytest.mark.parametrize("extra,key,message", [
    ("estimator: {type: filters}\n", "measurements", "x is not measured and not a derivative"),
    ("estimator: {process_noise: {w: 1.0}}\n", "estimator.process_noise.w", "not a quantity the estimator models"),
    ("estimator: {type: kalman}\n", "estimator.type", "must be 'auto', 'ekf' or 'filters'"),
    ("estimator: {substeps: 0}\n", "estimator.substeps", "whole number from 1 to 64"),
    ("estimator: {lags: {u: -1}}\n", "estimator.lags.u", "positive time constant"),
    ("estimator: {lags: {u: 0}}\n", "estimator.lags.u", "positive time constant"),
    ("estimator: {lags: {w: 5 ms}}\n", "estimator.lags.w", "'w' is not an input"),
    ("estimator: {lags: {u: 5 bar}}\n", "estimator.lags.u", "bar"),
    ("estimator: {lags: [u]}\n", "estimator.lags", "mapping"),
    ("estimator: {type: filters, lags: {u: 5 ms}}\n", "estimator.lags.u", "EKF only"),
    ("reference_filter: {y: -3}\n", "reference_filter.y", "positive frequency"),
    ("reference_filter: {y: [-3, -4]}\n", "reference_filter.y", "order r + 1 = 3: give 3 poles"),
    ("reference_filter: {y: [-3, 4, -5]}\n", "reference_filter.y", "negative real parts"),
    ("reference_filter: {y: [-3, '-4+1j', '-4+2j']}\n", "reference_filter.y", "conjugate pairs"),
    ("reference_filter: {y: [-3, -4, nope]}\n", "reference_filter.y", "is not a number"),
])
def test_bad_estimator_sections_are_located(extra, key, message, tmp_path, capsys):
    from synth.cli import main
    path = tmp_path / "m.yaml"
    measured = "{speed: v}" if "filters" in extra else "{pos: x}"
    path.write_text(UNOBSERVABLE.replace("measurements: {speed: v}", f"measurements: {measured}") + extra)
    assert main([str(path), "-o", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err.strip()
    assert f": {key}: " in err and message in err, err


def test_a_model_without_disturbances_gets_a_step(tmp_path):
    text = UNOBSERVABLE.replace("{speed: v}", "{pos: x}")
    law = synth.derive_law(synth.analyze(synth.load_model_text(text, "m.yaml")))
    c = CStep(law, tmp_path)
    assert c.design.kind == "ekf" and c.init(np.array([0.1])) == 0
    for _ in range(200):
        status, u = c.step(np.array([0.1]), np.array([0.1, 0.0, 0.0]))
    assert status & 0xC0 == 0 and c.member("x") == pytest.approx([0.1, 0.0], abs=1e-3)


def test_a_tuning_field_may_not_repeat_a_model_name(tmp_path, capsys):
    from synth.cli import main
    path = tmp_path / "m.yaml"
    path.write_text(_with(CYLINDER.read_text(), "  pt:      {value: 1.0e5,", "  T_s: 1.0\n  pt:      {value: 1.0e5,"))
    assert main([str(path), "-o", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err.strip()
    assert ": measurements: the estimator's tuning field 'T_s' is already a parameter" in err, err


def test_measurements_need_a_sample_time(tmp_path):
    text = UNOBSERVABLE.replace(", sample_time: 0.01", "").replace("{speed: v}", "{pos: x}")
    law = synth.derive_law(synth.analyze(synth.load_model_text(text, "m.yaml")))
    with pytest.raises(ModelError, match="sample_time"):
        design_estimator(law)


# --- random plants: the EKF's C against the CasADi estimator, beyond the zoo

COMPARED: list = []
MEASURED = """
  sample_time: 0.02
measurements:
  m1: x1
  m2: x3 + 0.1*x2
"""


@fuzz_settings(examples=4)
@given(st.lists(st.tuples(st.sampled_from(("plain", "switched")), *[expressions(STATES, max_leaves=6)] * 4),
                min_size=3, max_size=3))
def test_random_plants_ekf_c_equals_casadi(specs):
    import tempfile
    from pathlib import Path
    for k, (family, f, g, h, kk) in enumerate(specs):
        text = plant_text(k, family, f, g, h, kk).replace("controller: {poles: {y: [-2, -3]}}",
                                                          "controller:\n  poles: {y: [-2, -3]}" + MEASURED)
        try:
            law = synth.derive_law(synth.analyze(synth.load_model_text(text, f"plant{k}.yaml")))
            design = design_estimator(law)
        except SynthError as exc:
            assert str(exc).startswith(f"plant{k}.yaml"), str(exc)
            assert any(m in str(exc) for m in ALLOWED_REFUSALS + ("not observable",)), str(exc)
            continue
        with tempfile.TemporaryDirectory() as tmp:
            c = CStep(law, Path(tmp))
            fn = estimator_function(law)
            p = c.params[:fn.size1_in(4)]
            rng = np.random.default_rng(k)
            meas = np.array([0.1, 0.2])
            c.init(meas)
            scale = np.array(design.z_scale)
            for step in range(20):
                z0, p0 = c.member("z").copy(), c.member("P").copy()
                # readings that wander (a random walk): readings drawn afresh each step are mostly
                # rejected or reset by the C's fault handling, which the CasADi function does not have
                meas = meas + rng.normal(0.0, 0.05, 2)
                status, _ = c.step(meas, np.array([0.3, 0.0, 0.0]))
                if status & 0x2C0 or not np.isfinite(c.state).all():
                    # a random plant may leave its domain (the C then keeps its last estimate), and a
                    # reset is the C's fault handling, not part of the CasADi estimator; a reading
                    # beyond its gate is rejected by both
                    break
                _, _, z_next, p_next = (np.asarray(v).ravel() for v in fn(z0, p0, meas, c.member("u"), p))
                if not (np.isfinite(z_next).all() and np.isfinite(p_next).all()):
                    break
                COMPARED.append(1)
                assert np.max(np.abs(z_next - c.member("z")) / scale) < 1e-8, text
                assert np.max(np.abs(p_next - c.member("P")) / np.maximum(1, np.abs(p_next))) < 1e-8, text


def test_random_plants_were_compared():
    """The property test above compared steps (random trees may leave their domain, but not all)."""
    if not COMPARED:
        test_random_plants_ekf_c_equals_casadi()
    assert len(COMPARED) >= 20, len(COMPARED)


def _measured_random_plants(specs):
    """(k, model text, law, estimator design) of each random plant of `specs` (measured as MEASURED)
    that builds; a refusal must be one located, allowed message.  (The test above writes this loop
    out: its derandomized examples follow its source, and the examples of an edit of it meet a plant
    whose prediction is so ill-conditioned -- sin(x2^7) u, P's x2 variance 322 times larger after one
    sample -- that the C and CasADi differ by 6e-8 of P in rounding; see issue 40's note.)"""
    for k, (family, f, g, h, kk) in enumerate(specs):
        text = plant_text(k, family, f, g, h, kk).replace("controller: {poles: {y: [-2, -3]}}",
                                                          "controller:\n  poles: {y: [-2, -3]}" + MEASURED)
        try:
            law = synth.derive_law(synth.analyze(synth.load_model_text(text, f"plant{k}.yaml")))
            design = design_estimator(law)
        except SynthError as exc:
            assert str(exc).startswith(f"plant{k}.yaml"), str(exc)
            assert any(m in str(exc) for m in ALLOWED_REFUSALS + ("not observable",)), str(exc)
            continue
        yield k, text, law, design


REACHES: list = []


def widened_reach(r: float, change: float, noise2: float, unit: float, most: float, cap: float) -> float:
    """`<name>_widen` of the C, in Python: r grown by unit sqrt(change) (at most `most`; `most` where
    change is not a finite variance), capped, then by noise2 as a root of the sum of squares, capped."""
    def capped(v):
        return v if v == v and 0.0 <= v <= cap else cap
    grow = most
    if 0.0 <= change <= sys.float_info.max and unit * math.sqrt(change) < most:
        grow = unit * math.sqrt(change)
    nxt = capped(r + grow)
    return capped(math.sqrt(nxt * nxt + noise2))


@fuzz_settings(examples=4)
@given(st.lists(st.tuples(st.sampled_from(("plain", "switched")), *[expressions(STATES, max_leaves=6)] * 4),
                min_size=3, max_size=3))
def test_random_plants_reach_grows_by_the_casadi_change(specs):
    """Random plants, beyond the zoo: while m1 (x1 as it is) is missing, its reach in the C grows each
    sample as `widened_reach` of `change_function`'s variance (CasADi's own differentiation of the RK4
    map: diag((Phi - I) P (Phi - I)')), REACH_STDS scales, the declared rate bound and the process
    noise; to the rounding of the C's form (Phi P Phi')_ii - 2 (Phi P)_ii + P_ii of that variance."""
    import tempfile
    from pathlib import Path
    from synth.emit.c.code import Interface
    from synth.emit.c.estimator import REACH_STDS, direct_indices, reach_caps
    from synth.emit.casadi.function import change_function
    from synth.emit.c.printer import c_name
    for k, text, law, design in _measured_random_plants(specs):
        j = direct_indices(design)[0]
        assert j == 0 and direct_indices(design)[1] is None      # m1 = x1 has a reach, m2 has none
        fields = dict((f, v) for f, v, *_ in Interface.of(law).params)
        q, ts = fields[c_name(design.process_noise[j][0])], fields["T_s"]
        unit, cap, rate = REACH_STDS * design.z_scale[j], reach_caps(design)[0], design.rate_bounds[j]
        most = cap if rate is None else rate * ts
        noise2 = (REACH_STDS * q) * (REACH_STDS * q) * ts
        diag = j * (len(design.z) + 1)
        with tempfile.TemporaryDirectory() as tmp:
            c = CStep(law, Path(tmp))
            fn = change_function(law)
            p = c.params[:fn.size1_in(4)]
            rng = np.random.default_rng(k)
            meas = np.array([0.1, 0.2])
            c.init(meas)
            for step in range(25):
                meas = meas + rng.normal(0.0, 0.05, 2)
                reading = meas.copy()
                if step >= 5:
                    reading[0] = math.nan          # m1 gone: the update leaves its reach alone
                z0, p0, r0 = c.member("z").copy(), c.member("P").copy(), float(c.member("reach")[0])
                status, _ = c.step(reading, np.array([0.3, 0.0, 0.0]))
                if status & 0x280 or not np.isfinite(c.state).all():
                    break       # a held prediction, a reset or a restart: the fault handling's, not the growth
                if step < 5:
                    continue
                change = np.asarray(fn(z0, p0, reading, c.member("u"), p)).ravel()
                if not np.isfinite(change).all():
                    break
                expected = widened_reach(r0, float(change[j]), noise2, unit, most, cap)
                # the C's variance is a difference of terms of the size of P_jj: its rounding, through the root
                tol = unit * math.sqrt(16 * sys.float_info.epsilon * (abs(p0[diag]) + abs(c.member("P")[diag]))) + 1e-12
                REACHES.append(1)
                assert abs(float(c.member("reach")[0]) - expected) <= tol, (text, step, expected, c.member("reach")[0])


def test_random_plants_reaches_were_compared():
    """The property test above compared reach growths (random trees may leave their domain)."""
    if not REACHES:
        test_random_plants_reach_grows_by_the_casadi_change()
    assert len(REACHES) >= 20, len(REACHES)


def test_manifest_and_report_of_a_model_with_filters():
    import json
    files = synth.build_files(law_of(str(CART)))
    step = json.loads(files["manifest.json"])["step"]
    assert step["estimator"] == "filters" and step["estimated"] == ["v"]
    assert step["ref"] == [{"signal": "y", "order": 0, "raw": True, "unit": "m"}]
    assert step["overlap"] == {"u": {"overlap": 0.5, "band": 0.1}}
    assert [s["member"] for s in step["state"]] == ["x", "dist", "ref", "u", "filt", "rfilt", "missing", "rejected",
                                                    "setpoint"]
    report = files["report.md"]
    assert "## Firmware on what is measured" in report and "filters one raw setpoint per output" in report
    assert "measured_cart_estimator.casadi" in files
    assert "the derivative filters' sample as a `casadi.Function`, inputs `filt`" in report


def test_a_scenario_without_the_sensors_it_needs_is_located(tmp_path, capsys):
    from synth.cli import main
    path = tmp_path / "m.yaml"
    text = _with(CYLINDER.read_text(), """      s:   {resolution: 1.0e-6}
      p_A: {noise: 5.0e+3}
      p_B: {noise: 5.0e+3}
      F:   {present: false}""", """      s:   {present: false}
      p_A: {present: false}
      p_B: {present: false}""")
    path.write_text(text)
    assert main(["simulate", str(path), "--scenario", "bell_no_force_sensor", "-o", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err.strip()
    assert ": scenarios.bell_no_force_sensor.sensors: without p_A, p_B, s: x1, x2, x3, x4 cannot be " \
           "reconstructed: not observable from the measurements (F)" in err, err


def test_a_weakly_observable_design_warns(tmp_path, capsys):
    """Only chamber B's pressure: observable in rank, but so poorly conditioned that the build warns."""
    from synth.cli import main
    text = CYLINDER.read_text()
    text = text[:text.index("scenarios:")]
    # the states alone (p_B cannot tell the parameters apart)
    text = "\n".join(ln for ln in text.splitlines() if not ln.startswith("  parameters: [")) + "\n"
    for name in ("s", "p_A", "F"):
        line = next(ln for ln in text.splitlines() if ln.startswith(f"  {name}:") and "expr:" in ln)
        text = text.replace(line + "\n", "")
    path = tmp_path / "pb.yaml"
    path.write_text(text)
    assert main([str(path), "-o", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    assert any(ln.startswith(f"{path}: warning: measurements: ") and "only weakly observable from the "
               "measurements (p_B)" in ln for ln in err.splitlines()), err
    import json
    assert json.loads((tmp_path / "out" / "manifest.json").read_text())["step"]["warnings"]
    assert not design_estimator(law_of(str(CYLINDER))).warnings


def test_observability_is_not_fooled_by_a_huge_input_range(tmp_path):
    """Found by the fuzzer: with U's min at -1e200 every drawn point overflowed the observability test
    (an internal error, then a false 'not observable'); points with the inputs near rest decide it.
    The law, its estimator and its C (compiled under the strict flags); the sampled loop's
    verification, which does not test observability, is the build's of the cylinder elsewhere."""
    from synth.build import build_files, check_c_compiles
    path = tmp_path / "m.yaml"
    path.write_text(_with(shipped_cylinder_text(), "reserve), min: -1.0, max: 1.0,", "reserve), min: -1.0e+200, max: 1.0,"))
    law = synth.derive_law(synth.analyze(synth.load_model(str(path))))
    design = estimator_of(law)
    assert design is not None and design.kind == "ekf"
    assert not [w for w in design.warnings if "observable" in w], design.warnings
    check_c_compiles(build_files(law))


def test_the_default_tuning_works_for_the_cylinder():
    """Without an estimator section (scales from the declarations and scenarios, default noise levels)
    the measured scenarios still track within a few millimetres and never fall back."""
    model = dataclasses.replace(synth.load_model(CYLINDER), estimator=None)
    for scenario in ("bell_measured", "bell_no_force_sensor"):
        m = ScenarioRunner(model, scenario).run().metrics
        assert m["max_abs_error"]["y"] < 3e-3 and m["fallback_fraction"] == 0, (scenario, m["max_abs_error"])
