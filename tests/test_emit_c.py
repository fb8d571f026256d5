"""Generated C: strict compilation, firmware target, agreement with SymPy and CasADi, safety."""
from __future__ import annotations

import dataclasses
import subprocess
from types import SimpleNamespace

import numpy as np
import sympy
import pytest

import synth
from synth.emit.c.code import STATUS

import paper

from helpers import (CYLINDER, LAW_MODELS, MODELS, CController, compile_object, have, law_of, paper_law,
                     random_inputs, write_sources)

BITS = {name: bit for name, bit, _ in STATUS}
ALL = LAW_MODELS


def casadi_eval(f, x, ref, dist, params):
    """The CasADi control function at every row at once (f.map)."""
    n = len(x)
    out = f.map(n)(x.T, ref.T, dist.T if dist.size else np.zeros((0, n)), np.tile(params, (n, 1)).T)
    return np.asarray(out).T.reshape(n, -1)


def unlimited(law):
    """The same law with the input limits removed, to compare the raw law values."""
    m = law.model
    inputs = tuple(dataclasses.replace(u, min=None, max=None) for u in m.inputs)
    return synth.derive_law(synth.analyze(dataclasses.replace(m, inputs=inputs)))


@pytest.mark.parametrize("path", ALL, ids=lambda p: p.rsplit("/", 1)[-1])
@pytest.mark.parametrize("real", ["double", "float"])
def test_compiles_clean_under_strict_flags(path, real, tmp_path):
    source, _ = write_sources(law_of(path), real, tmp_path)
    result = compile_object(source, real)
    assert result.returncode == 0, result.stderr


def test_no_pow_for_small_powers_and_definitions_are_locals():
    code = synth.build_files(law_of(str(CYLINDER)))["hydraulic_cylinder.c"]
    assert "pow(" not in code
    for name in ("V_A", "V_B", "F_f", "dF_f__dx2", "a1", "a2"):
        assert f" {name} = " in code or f" {name};" in code, name
    control = code[code.index("int hydraulic_cylinder_control("):]
    control = control[:control.index("\n}\n")]
    assert control.count("exp(") == 2  # one per friction arm, never both
    model = code[code.index("static void hydraulic_cylinder_est_model("):]
    assert model[:model.index("\n}\n")].count("exp(") == 2  # the estimator's model too


@pytest.mark.skipif(not have("arm-none-eabi-gcc"), reason="gcc-arm-none-eabi not installed")
@pytest.mark.parametrize("path", ALL, ids=lambda p: p.rsplit("/", 1)[-1])
def test_float32_cortex_m4f_calls_no_double_helpers(path, tmp_path):
    source, _ = write_sources(law_of(path), "float", tmp_path)
    result = compile_object(source, "float", "arm-none-eabi-gcc",
                            ["-mcpu=cortex-m4", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard", "-mthumb"])
    assert result.returncode == 0, result.stderr
    symbols = subprocess.run(["arm-none-eabi-nm", "-u", str(source.with_suffix(".o"))],
                             capture_output=True, text=True, check=True).stdout.split()
    undefined = [s for s in symbols if s != "U"]
    assert not [s for s in undefined if s.startswith("__aeabi_d")], undefined
    double_libm = {"exp", "sqrt", "log", "pow", "sin", "cos", "tan", "atan", "atan2", "fabs",
                   "sinh", "cosh", "tanh"}
    assert not double_libm & set(undefined), undefined


@pytest.mark.parametrize("path", ALL, ids=lambda p: p.rsplit("/", 1)[-1])
def test_c_matches_sympy_law_and_casadi(path, tmp_path):
    law = unlimited(law_of(path))
    c = CController(law, "double", tmp_path)
    x, ref, dist = random_inputs(law, 2000, seed=1)
    u_c, st_c = c(x, ref, dist)
    u_ref, st_ref = synth.LawEvaluator(law)(x, ref, dist)
    ok = st_ref == 0
    assert ok.mean() > 0.9
    np.testing.assert_array_equal(st_c, st_ref)
    np.testing.assert_allclose(u_c[ok], u_ref[ok], rtol=1e-9, atol=1e-300)
    u_ca = casadi_eval(synth.control_function(law), x, ref, dist, c.param_values)
    np.testing.assert_allclose(u_c[ok], u_ca[ok], rtol=1e-9, atol=1e-300)


@pytest.mark.parametrize("path", ALL, ids=lambda p: p.rsplit("/", 1)[-1])
def test_saturated_c_matches_reference_and_casadi(path, tmp_path):
    law = law_of(path)
    c = CController(law, "double", tmp_path)
    x, ref, dist = random_inputs(law, 3000, seed=2)
    u_c, st_c = c(x, ref, dist)
    u_ref, st_ref = synth.LawEvaluator(law)(x, ref, dist)
    np.testing.assert_array_equal(st_c, st_ref)
    np.testing.assert_allclose(u_c, u_ref, rtol=1e-9, atol=1e-12)
    u_ca = casadi_eval(synth.control_function(law), x, ref, dist, c.param_values)
    np.testing.assert_allclose(u_c, u_ca, rtol=1e-9, atol=1e-12)
    for j, u in enumerate(law.model.inputs):
        if u.min is not None:
            assert (u_c[:, j] >= u.min).all()
        if u.max is not None:
            assert (u_c[:, j] <= u.max).all()
    assert ((st_c & BITS["SATURATED"]) != 0).any() or all(u.min is None for u in law.model.inputs)


def test_float32_agrees_with_double(tmp_path):
    law = unlimited(law_of(str(CYLINDER)))
    x, ref, dist = random_inputs(law, 2000, seed=3)
    u_d, st_d = CController(law, "double", tmp_path)(x, ref, dist)
    u_f, st_f = CController(law, "float", tmp_path)(x, ref, dist)
    u_ref, st_ref = synth.LawEvaluator(law)(x, ref, dist)
    np.testing.assert_allclose(u_d, u_ref, rtol=1e-9)
    ok = (st_d == 0) & (st_f == 0)
    assert ok.mean() > 0.9
    # float32 carries ~7 digits; measured here: median 8e-8, max 1.6e-6
    err = np.abs(u_f[ok] - u_d[ok]) / np.maximum(np.abs(u_d[ok]), 1.0)
    assert np.median(err) < 1e-6 and err.max() < 1e-5


NUMPY = SimpleNamespace(exp=np.exp, sqrt=np.sqrt, abs=np.abs, sign=np.sign,
                       friction=lambda v, a, b: a if v >= 0 else b)


def clipped_eq19(x, ref, dist, p):
    """Eq. 19 on the valve branch that agrees with its own sign, clipped; None if none does."""
    for valve, keep in (("U >= 0", lambda u: u >= 0), ("U < 0", lambda u: u < 0)):
        un, ud = paper.eq19(x, ref, dist, p, NUMPY, valve)
        if keep(un / ud):
            return float(np.clip(un / ud, -1.0, 1.0))
    return None


def test_cylinder_c_matches_paper_eq19(tmp_path):
    law = paper_law()
    c = CController(law, "double", tmp_path)
    names = [p[0] for p in synth.emit.c.code.Interface.of(law).params]
    params = dict(zip(names, c.param_values))
    x, ref, dist = random_inputs(law, 3000, seed=4)
    rng = np.random.default_rng(4)
    # Near force balance and near the reference, so that most points are unsaturated.
    friction = np.sign(x[:, 1]) * 500.0 + 2000.0 * x[:, 1]
    dist[:, 0] = (x[:, 2] - x[:, 3] / params["phi"]) * params["A_A"] - friction + rng.normal(0, 50, len(x))
    ref = np.stack([x[:, 0] + rng.normal(0, 1e-3, len(x)), x[:, 1] + rng.normal(0, 1e-2, len(x)),
                    rng.normal(0, 1.0, len(x)), rng.normal(0, 100.0, len(x))], axis=1)
    u_c, status = c(x, ref, dist)
    checked = 0
    for k in range(len(x)):
        expected = clipped_eq19(x[k], ref[k], dist[k], params)
        if expected is None:
            assert status[k] & BITS["FALLBACK"]
            continue
        checked += 1
        assert u_c[k, 0] == pytest.approx(expected, rel=1e-9, abs=1e-12)
    assert checked > 2900
    assert ((status & BITS["SATURATED"]) == 0).sum() > 300


BAD = [
    ("nan state", lambda x, r, d: x.__setitem__(2, np.nan), "INPUT_NONFINITE"),
    ("inf reference", lambda x, r, d: r.__setitem__(3, np.inf), "INPUT_NONFINITE"),
    ("-inf disturbance", lambda x, r, d: d.__setitem__(1, -np.inf), "INPUT_NONFINITE"),
    ("nan velocity", lambda x, r, d: x.__setitem__(1, np.nan), "INPUT_NONFINITE"),
]


@pytest.mark.parametrize("real", ["double", "float"])
def test_bad_numbers_give_safe_output_and_status(real, tmp_path):
    law = law_of(str(CYLINDER))
    c = CController(law, real, tmp_path)
    base_x = np.array([0.25, 0.0, 40e5, 40e5])
    base_r = np.array([0.25, 0.0, 0.0, 0.0])
    base_d = np.array([0.0, 0.0])
    for label, spoil, bit in BAD:
        x, r, d = base_x.copy(), base_r.copy(), base_d.copy()
        spoil(x, r, d)
        u, st = c(x, r, d)
        assert np.isfinite(u).all() and abs(u[0, 0]) <= 1.0, label
        assert st[0] & BITS[bit] and st[0] & BITS["FALLBACK"], label
        assert u[0, 0] == 0.0, label
    cases = {
        "pressures at p0 and pt": ([0.25, 0.0, 80e5, 1e5], [0.25, 0, 0, 0], [0, 0]),
        "pressures beyond p0 and pt": ([0.25, 0.0, 90e5, 0.5e5], [0.26, 0, 0, 0], [0, 0]),
        "both pressures at pt": ([0.25, 0.0, 1e5, 1e5], [0.3, 0, 0, 0], [0, 0]),
        "zero velocity": ([0.25, 0.0, 40e5, 40e5], [0.25, 0, 0, 0], [0, 0]),
        "huge reference": ([0.25, 0.0, 40e5, 40e5], [1e30, 1e30, 1e30, 1e30], [1e20, 1e20]),
        "volume zero": ([-0.2 / 3.1172, 0.1, 40e5, 40e5], [0.25, 0, 0, 0], [0, 0]),
        "max floats": ([1e38, -1e38, 1e38, -1e38], [1e38, 1e38, -1e38, 1e38], [1e38, -1e38]),
    }
    for label, (x, r, d) in cases.items():
        u, st = c(np.array(x), np.array(r), np.array(d))
        assert np.isfinite(u).all() and -1.0 <= u[0, 0] <= 1.0, (label, u, st)
        if not np.isfinite(u).all() or st[0] & BITS["FALLBACK"]:
            assert st[0] & (BITS["SINGULAR"] | BITS["NO_BRANCH"] | BITS["DOMAIN"]), label
    rng = np.random.default_rng(5)
    specials = np.array([np.nan, np.inf, -np.inf, 0.0, -0.0, 1e300, -1e300, 1e-300, 80e5, 1e5])
    for _ in range(500):
        x = rng.choice(specials, 4) if rng.random() < 0.5 else rng.normal(0, 1e6, 4)
        r = rng.choice(specials, 4) if rng.random() < 0.5 else rng.normal(0, 1e3, 4)
        d = rng.choice(specials, 2)
        u, st = c(x, r, d)
        assert np.isfinite(u).all() and -1.0 <= u[0, 0] <= 1.0
        if not (np.isfinite(x).all() and np.isfinite(r).all() and np.isfinite(d).all()):
            assert st[0] == BITS["INPUT_NONFINITE"] | BITS["FALLBACK"]


def test_two_coupled_inputs_use_cramers_rule_and_three_the_solve(tmp_path):
    """A 2x2 block is solved in closed form with its divisor tested (visibly to Eva); a 3x3 block by
    the elimination; both agree with the reference at random points."""
    code = synth.build_files(law_of(str(MODELS / "mimo.yaml")))["mimo.c"]
    assert "synth__det0" in code and "mimo_solve(" not in code
    x = [synth.symbol(f"x{i}") for i in range(3)]
    u = [synth.symbol(f"u{i}") for i in range(3)]
    dynamics = {f"x{i}": -x[i] + sum((2.0 + (i == j) * 3.0 + 0.5 * sympy.cos(x[(i + j) % 3])) * u[j]
                                     for j in range(3)) for i in range(3)}
    model = synth.Model.build("coupled3", states=dynamics, inputs=[f"u{i}" for i in range(3)],
                              outputs={f"y{i}": x[i] for i in range(3)},
                              controller={"poles": {f"y{i}": [-2.0 - i] for i in range(3)}})
    law = synth.derive_law(synth.analyze(model))
    assert "coupled3_solve(3, synth__M0, synth__v0)" in synth.build_files(law)["coupled3.c"]
    rng = np.random.default_rng(3)
    xs, refs = rng.uniform(-2, 2, (64, 3)), rng.uniform(-2, 2, (64, 6))
    u_c, st = CController(law, "double", tmp_path)(xs, refs, np.zeros((64, 0)))
    u_ref, st_ref = synth.LawEvaluator(law)(xs, refs, np.zeros((64, 0)))
    np.testing.assert_array_equal(st, st_ref)
    np.testing.assert_allclose(u_c, u_ref, rtol=1e-9, atol=1e-12)


def test_infeasible_sign_gives_no_branch_and_the_fallback(tmp_path):
    """x' = -x + |u| cannot make x fall faster than -x: no branch agrees, the C says so."""
    x, u = synth.symbol("x"), synth.symbol("u")
    model = synth.Model.build("onesided", states={"x": -x + abs(u)},
                              inputs=[synth.Variable("u", min=-3.0, max=3.0)], outputs={"y": x},
                              controller={"poles": {"y": [-10]}})
    law = synth.derive_law(synth.analyze(model))
    c = CController(law, "double", tmp_path)
    u_c, st = c([[1.0]], [[0.0, 0.0]], np.zeros((1, 0)))   # wants x' = -10: impossible
    assert st[0] == BITS["FALLBACK"] | BITS["NO_BRANCH"] and u_c[0, 0] == 0.0
    u_c, st = c([[1.0]], [[2.0, 0.0]], np.zeros((1, 0)))   # wants x' = +10: u = 11, saturated
    assert st[0] == BITS["SATURATED"] and u_c[0, 0] == 3.0
    np.testing.assert_array_equal(synth.LawEvaluator(law)([[1.0]], [[0.0, 0.0]], np.zeros((1, 0)))[1], [20])


def test_pow_minus_one_c_equals_the_reference(tmp_path):
    """Issue 7 defect 1: u/(k + x**2) printed as 1.0/k + x*x gave 0.333 instead of 1.5 at x = 1."""
    law = law_of(str(MODELS / "pow_minus_one.yaml"))
    u_c, st = CController(law, "double", tmp_path)([[1.0]], [[1.5, 0.0]], np.zeros((1, 0)))
    u_ref, _ = synth.LawEvaluator(law)([[1.0]], [[1.5, 0.0]], np.zeros((1, 0)))
    assert st[0] == 0 and u_c[0, 0] == pytest.approx(1.5, rel=1e-12) and u_ref[0, 0] == pytest.approx(1.5)


@pytest.mark.parametrize("path", [str(CYLINDER), str(MODELS / "mimo_valves.yaml")], ids=lambda p: p.rsplit("/", 1)[-1])
def test_params_update_and_defaults_agree(path, tmp_path):
    """derived[] in <name>_params_default is what <name>_params_update computes; gains are never
    part of it (a retuned gain acts at once); a changed physical parameter acts after the update."""
    law = law_of(path)
    c = CController(law, "double", tmp_path)
    import ctypes
    default = np.ctypeslib.as_array(ctypes.cast(getattr(c.dll, f"{law.model.name}_params_default"),
                                                ctypes.POINTER(ctypes.c_double)), (len(c.default_params),))
    np.testing.assert_allclose(default, c.default_params, rtol=1e-15)
    assert not any(str(g.sym) in str(e) for _, e in synth.emit.c.code.derived_terms(law) for g in law.gains)
    x, ref, dist = random_inputs(law, 200, seed=5)
    values = c.param_values.copy()
    names = [p[0] for p in synth.emit.c.code.Interface.of(law).params]
    values[names.index(str(law.gains[0].sym))] *= 1.5          # a gain
    values[0] *= 1.1                                           # a physical parameter
    u_c, st_c = c(x, ref, dist, values)
    u_ref, st_ref = synth.LawEvaluator(law)(x, ref, dist, values)
    np.testing.assert_array_equal(st_c, st_ref)
    np.testing.assert_allclose(u_c, u_ref, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("real", ["double", "float"])
def test_on_singular_is_the_input_while_singular_in_c_reference_and_casadi(real, tmp_path):
    """The series motor at i = 0: A = 0, SINGULAR | FALLBACK, and u = the declared start-up
    voltage (20 V) from the C, the reference and CasADi alike; NaN still gives the fallback 0."""
    law = law_of(str(MODELS / "series_dc_start.yaml"))
    c = CController(law, real, tmp_path)
    x = np.array([[0.0, 0.0], [0.0, 150.0], [1e-300, 10.0], [np.nan, 0.0], [2.0, 50.0]])
    ref = np.tile([80.0, 0.0, 0.0], (len(x), 1))
    dist = np.zeros((len(x), 0))
    u_c, st_c = c(x, ref, dist)
    u_ref, st_ref = synth.LawEvaluator(law)(x, ref, dist)
    singular = BITS["SINGULAR"] | BITS["FALLBACK"]
    assert list(st_c[:3]) == [singular] * 3 and list(st_ref[:3]) == [singular] * 3
    assert list(u_c[:3, 0]) == [20.0] * 3 and list(u_ref[:3, 0]) == [20.0] * 3
    assert st_c[3] == BITS["INPUT_NONFINITE"] | BITS["FALLBACK"] and u_c[3, 0] == 0.0 and u_ref[3, 0] == 0.0
    assert st_c[4] & BITS["FALLBACK"] == 0
    u_ca = casadi_eval(synth.control_function(law), x[[0, 1, 2, 4]], ref[:4], dist[:4], c.param_values)
    np.testing.assert_allclose(u_ca[:, 0], u_ref[[0, 1, 2, 4], 0], rtol=1e-6 if real == "float" else 1e-12)
    header = (tmp_path / "series_dc_start.h").read_text()
    assert "#define SERIES_DC_START_ON_SINGULAR_V (20.0" in header


def test_series_motor_starts_with_its_on_singular_input():
    """Without on_singular the motor stays at rest for ever (100 % fallback, exit 1); with it the
    law takes over after the first sample and tracks."""
    from synth.sim.simulate import run_scenario
    model = synth.load_model(MODELS / "series_dc_start.yaml")
    m = run_scenario(model, "start").metrics
    assert m["fallback_fraction"] < 0.01
    assert m["max_abs_error"]["y"] < 1.0                # rad/s, of a 100 rad/s step
    text = (MODELS / "series_dc_start.yaml").read_text().replace(", on_singular: 20.0", "")
    stuck = run_scenario(synth.load_model_text(text, "motor.yaml"), "start").metrics
    assert stuck["fallback_fraction"] == 1.0 and stuck["max_abs_error"]["y"] > 99.0
