"""The law: eq. 19 symbolically, and u solving the tracking-error ODE (computed independently)."""
from __future__ import annotations

import functools
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
import sympy

import synth
from synth.model.expressions import symbol as S

import paper
from helpers import (CYLINDER, JUMP_SIDE_LINE, LAW_MODELS, MODELS, CController, analyze_error, chain_module,
                     cylinder_text, law_of, paper_law, random_inputs)
from test_emit_c import unlimited


def paper_eq19(friction: str, valve: str):
    """Eq. 19 on one friction and one valve branch, and synth's definitions in the same terms."""
    x = [S(f"x{i}") for i in range(1, 5)]
    ref = [S(f"y__ref{j}") for j in range(4)]
    p = {n: S(n) for n in paper.PARAMS}
    pick = (lambda v, a, b: a) if friction == "x2 >= 0" else (lambda v, a, b: b)
    ops = SimpleNamespace(exp=sympy.exp, sqrt=sympy.sqrt, abs=sympy.Abs, sign=sympy.sign, friction=pick)
    un, ud = paper.eq19(x, ref, [S("F_d"), S("F_d__1")], p, ops, valve)
    x1, x2 = x[0], x[1]
    defs = {S("V_A"): p["V_pipeA"] + x1 * p["A_A"], S("V_B"): p["V_pipeB"] + (p["H"] - x1) * p["A_A"] / p["phi"],
            S("F_f"): pick(x2, p["f_vi"] * x2 + p["F_c"] + p["F_s"] * sympy.exp(-x2 / p["c_s"]),
                           p["f_vi"] * x2 - p["F_c"] - p["F_s"] * sympy.exp(x2 / p["c_s"])),
            S("dF_f__dx2"): pick(x2, p["f_vi"] - p["F_s"] / p["c_s"] * sympy.exp(-x2 / p["c_s"]),
                                 p["f_vi"] - p["F_s"] / p["c_s"] * sympy.exp(x2 / p["c_s"]))}
    return un / ud, defs


@pytest.mark.parametrize("friction", ["x2 >= 0", "x2 < 0"])
@pytest.mark.parametrize("valve", ["U >= 0", "U < 0"])
def test_cylinder_law_equals_paper_eq19(friction, valve):
    law = paper_law()
    expected, defs = paper_eq19(friction, valve)
    branch = {br.condition: br for br in law.blocks[0].branches}[valve]
    ours = branch.solution[0].xreplace(dict(branch.definitions)).xreplace(defs)
    assert sympy.simplify(ours - expected) == 0


def test_law_shares_the_numerator_across_valve_branches():
    block = law_of(str(CYLINDER)).blocks[0]
    assert block.rhs_shared and len(block.branches) == 2


def test_law_uses_no_equation_solver(monkeypatch):
    def forbidden(*args, **kwargs):
        raise AssertionError("sympy.solve must not be used")
    monkeypatch.setattr(sympy, "solve", forbidden)
    monkeypatch.setattr(sympy, "solveset", forbidden)
    model = synth.load_model(MODELS / "mimo.yaml")
    synth.derive_law(synth.analyze(model))


def _piecewise_forms(expr):
    """sign and Abs as Piecewise, whose derivatives SymPy takes piece by piece (0 and +-1)."""
    expr = expr.replace(sympy.sign, lambda a: sympy.Piecewise((1, a > 0), (-1, a < 0), (0, True)))
    return expr.replace(sympy.Abs, lambda a: sympy.Piecewise((a, a >= 0), (-a, True)))


def scalar_function(syms, expr, digits: int | None = None):
    """expr as a Python function of floats, NaN where it is undefined (sqrt or log outside their
    domain): through `math` (the libm the C uses), or with `digits` through mpmath at that
    precision (an evaluation whose own rounding is negligible)."""
    if digits is None:
        fn = sympy.lambdify(syms, expr, modules=[{"sign": lambda v: math.copysign(1.0, v) if v else 0.0,
                                                  "Abs": abs}, "math"])
    else:
        import mpmath
        inner = sympy.lambdify(syms, expr, modules="mpmath")

        def fn(*args):
            with mpmath.workdps(digits):
                value = inner(*(mpmath.mpf(float(a)) for a in args))
                return math.nan if isinstance(value, mpmath.mpc) and value.imag else float(mpmath.re(value))

    def value(*args):
        try:
            return float(fn(*args))
        except (ValueError, ZeroDivisionError, OverflowError, TypeError):
            return math.nan
    return value


def naive_output_derivatives(model, r, output, dist_orders):
    """y, y', ..., y^(r) with every definition inlined: independent of synth's structured calculus.

    Derivatives are plain `sympy.diff` of the written-out expressions, with sign and Abs
    as Piecewise (synth itself differentiates them directly and drops DiracDelta terms).
    """
    expand = {}
    for d in model.definitions:
        expand[d.sym] = _piecewise_forms(d.expr.xreplace(expand))
    flow = {s.sym: _piecewise_forms(f.xreplace(expand)) for s, f in zip(model.states, model.dynamics)}
    signals = {d.name: [S(d.name)] + [S(f"{d.name}__{k}") for k in range(1, dist_orders + 2)]
               for d in model.disturbances}
    y = [_piecewise_forms(output.expr.xreplace(expand))]
    for _ in range(r):
        prev = y[-1]
        nxt = sum((sympy.diff(prev, s) * f for s, f in flow.items()), sympy.S.Zero)
        for sig in signals.values():
            nxt += sum((sympy.diff(prev, sig[k]) * sig[k + 1] for k in range(len(sig) - 1)), sympy.S.Zero)
        y.append(nxt.replace(sympy.DiracDelta, lambda *a: 0))
    return y


@pytest.mark.parametrize("path", LAW_MODELS, ids=lambda p: Path(p).stem)
def test_u_solves_the_tracking_error_ode(path, tmp_path):
    check_error_ode(unlimited(law_of(path)), tmp_path, Path(path).stem)


def test_chain_of_eight_cylinders_solves_the_error_ode(tmp_path):
    """The structural shortcuts for long chains (issue 9) change nothing in the law: N = 8
    (32 states) still solves the error ODE, and its C equals the NumPy evaluator."""
    path = tmp_path / "chain8.yaml"
    path.write_text(chain_module().chain_yaml(8))
    law = unlimited(law_of(str(path)))
    x, ref, dist = random_inputs(law, 200, seed=12)
    u_c, st_c = CController(law, "double", tmp_path)(x, ref, dist)
    u_ref, st_ref = synth.LawEvaluator(law)(x, ref, dist)
    np.testing.assert_array_equal(st_c, st_ref)
    ok = st_ref == 0
    np.testing.assert_allclose(u_c[ok], u_ref[ok], rtol=1e-9, atol=1e-300)
    check_error_ode(law, tmp_path, "chain8", outputs=(0, 3, 7), points=60)


def check_error_ode(law, tmp_path, name, outputs=None, points=300):
    """At random points where the C applied the law (status 0), y^(r) computed by hand-style
    naive derivatives with the C's u satisfies the error ODE to rounding."""
    model = law.model
    x, ref, dist = random_inputs(law, points, seed=11)
    u, status = CController(law, "double", tmp_path)(x, ref, dist)
    ok = status == 0
    assert ok.mean() > 0.9
    # inside a `controller: jump_side` band the law takes the jump's side from the reference, not
    # from the state (its own tests); the error ODE of the model holds outside it
    names = [s.name for s in model.states]
    for state, band in (model.controller.jump_side if model.controller else ()):
        ok &= ~(np.abs(x[:, names.index(state)]) < band)
    assert ok.mean() > 0.8
    rho = law.analysis.max_difference_relative_degree
    gains = {(g.output, g.order): g.value for g in law.gains}
    for i, out in enumerate(model.outputs):
        if outputs is not None and i not in outputs:
            continue
        r = law.analysis.outputs[i].relative_degree
        ys = naive_output_derivatives(model, r, out, rho)
        syms = [s.sym for s in model.states] + [s.sym for s in model.inputs] + \
            [s.sym for s in law.disturbances] + [p.sym for p in model.parameters]
        values = np.hstack([x, u, dist, np.tile([p.value for p in model.parameters], (len(x), 1))])
        fns = [sympy.lambdify(syms, e, modules=[{"sign": np.sign, "Abs": np.abs}, "numpy"]) for e in ys]
        refs = {sig.order: ref[:, k] for k, sig in enumerate(law.references) if sig.signal == out.name}
        for k in np.flatnonzero(ok):
            vals = [float(f(*values[k])) for f in fns]
            terms = [refs[r][k], -vals[r]] + [gains[out.name, j] * (refs[j][k] - vals[j]) for j in range(r)]
            residual = sum(terms)
            if abs(residual) > 1e-8 * sum(abs(t) for t in terms) + 1e-12:
                # the naive derivatives themselves can lose digits to cancellation (the TORA near
                # cos(theta) = 0): the residual is then taken with them evaluated in 40 digits
                point = {sym: sympy.Float(float(v), 40) for sym, v in zip(syms, values[k])}
                exact = [sympy.N(e.xreplace(point), 40) for e in ys]
                terms = [refs[r][k], -exact[r]] + [gains[out.name, j] * (refs[j][k] - exact[j]) for j in range(r)]
                residual = float(sum(terms))
            assert abs(residual) <= 1e-8 * sum(abs(float(t)) for t in terms) + 1e-12, (name, out.name, k, residual)


def test_third_derivative_has_dFd_dt_where_eq12_prints_Fd():
    """Eq. 12 has a typo: its -F_d/m_ta must read -dF_d/dt/m_ta (as eq. 18 has it)."""
    analysis = synth.analyze(synth.load_model(CYLINDER))
    b = analysis.blocks[0].branches[0].drift[0]   # y''' at U = 0
    m, dff = S("m_ta"), S("dF_f__dx2")
    assert sympy.simplify(sympy.diff(b, S("F_d__1")) + 1 / m) == 0
    assert sympy.simplify(sympy.diff(b, S("F_d")) - dff / m**2) == 0   # no stray -1/m_ta


# -- controller: jump_side --------------------------------------------------------------------------

def _cylinder_with_jump_side(line: str = JUMP_SIDE_LINE) -> str:
    return cylinder_text(line)


def test_jump_side_takes_the_friction_side_from_the_reference_near_a_reversal(tmp_path):
    """Inside the band the law's friction follows y_ref' -- the compiled C, CasADi and NumPy alike --
    outside it x2's sign, as the law without the declaration does everywhere."""
    from synth.emit.casadi.function import control_function
    from synth.symbolic.evaluator import LawEvaluator
    with_side = synth.derive_law(synth.analyze(synth.load_model_text(_cylinder_with_jump_side(), "side.yaml")))
    plain = paper_law()
    assert str(with_side.definitions[0][0]) == "x2__side"
    assert "x2__side" not in {str(s) for s, _ in plain.definitions}
    slow = np.array([0.25, -0.002, 40e5, 30e5])       # x2 = -2 mm/s: inside the band
    fast = np.array([0.25, -0.02, 40e5, 30e5])        # -20 mm/s: outside it
    up, down = np.array([0.25, 0.03, 0.0, 0.0]), np.array([0.25, -0.03, 0.0, 0.0])
    dist = np.array([1000.0, 0.0])
    points = [(slow, up), (slow, down), (fast, up), (fast, down)]
    results = {}
    for name, law in (("side", with_side), ("plain", plain)):
        c = CController(law, "double", tmp_path / name)
        fn, ev = control_function(law), LawEvaluator(law)
        values = [v for _, v, *_ in synth.emit.c.code.Interface.of(law).params]
        rows = []
        for x, ref in points:
            u_c = c(x, ref, dist)[0][0, 0]
            assert float(fn(x, ref, dist, values)) == pytest.approx(u_c, rel=1e-12, abs=1e-15)
            assert ev(x, ref, dist)[0][0, 0] == pytest.approx(u_c, rel=1e-12, abs=1e-15)
            rows.append(u_c)
        results[name] = rows
    side, plain_u = results["side"], results["plain"]
    # inside the band: the reference moving up takes the other side of the friction's jump than
    # x2's sign does (a larger command), moving down the same side; outside: the plain law
    assert side[0] > plain_u[0] + 1e-3 and side[1] == pytest.approx(plain_u[1], rel=1e-12)
    assert side[2] == pytest.approx(plain_u[2], rel=1e-12) and side[3] == pytest.approx(plain_u[3], rel=1e-12)


@pytest.mark.parametrize("line,message", [
    ("  jump_side: {x9: 0.005}\n", "not a state"),
    ("  jump_side: {x3: 0.005}\n", "no derivative of an output"),
    ("  jump_side: {x2: -1}\n", "must be positive"),
    ("  jump_side: [x2]\n", "expected a mapping"),
])
def test_a_bad_jump_side_is_a_located_error(line, message, tmp_path, capsys):
    _, err = analyze_error(_cylinder_with_jump_side(line), tmp_path, capsys)
    assert "controller.jump_side" in err and message in err, err


def test_jump_side_and_expected_jumps_together_are_a_located_error(tmp_path, capsys):
    """Both decide the side of the friction's jump in x2: the model declares one of them."""
    text = cylinder_text()
    assert text.count("  type: ekf\n") == 1
    path, err = analyze_error(text.replace("  type: ekf\n", "  type: ekf\n  jumps: expected\n"), tmp_path, capsys)
    line = next(i for i, ln in enumerate(text.splitlines(), 1) if ln.startswith("  jump_side:"))
    assert err.startswith(f"{path}:{line}: controller.jump_side:"), err
    assert "declare one of them" in err and "x2" in err, err


@functools.lru_cache(maxsize=None)
def _jump_side_implementations():
    import tempfile
    from synth.emit.casadi.function import control_function
    from synth.symbolic.evaluator import LawEvaluator
    law = synth.derive_law(synth.analyze(synth.load_model_text(_cylinder_with_jump_side(), "side.yaml")))
    values = [v for _, v, *_ in synth.emit.c.code.Interface.of(law).params]
    return CController(law, "double", Path(tempfile.mkdtemp())), control_function(law), LawEvaluator(law), values


@given(x2=st.floats(-0.02, 0.02), y1=st.floats(-0.1, 0.1), x3=st.floats(5e5, 7.5e6), x4=st.floats(5e5, 7.5e6),
       f=st.floats(-2e4, 2e4))
@settings(max_examples=60, deadline=None, derandomize=True)
def test_jump_side_law_is_one_law_in_c_casadi_and_numpy(x2, y1, x3, x4, f):
    """Random points around the band (both sides of it, the reference either way): the compiled C,
    CasADi's graph and NumPy's evaluation of the rewritten law agree."""
    c, fn, ev, values = _jump_side_implementations()
    x, ref, dist = np.array([0.25, x2, x3, x4]), np.array([0.25, y1, 0.0, 0.0]), np.array([f, 0.0])
    u_c, status = c(x, ref, dist)
    from synth.symbolic.evaluator import BITS
    if status[0] & BITS["FALLBACK"]:     # no valid value: the fallback is the contract's, tested there
        return
    assert float(fn(x, ref, dist, values)) == pytest.approx(u_c[0, 0], rel=1e-10, abs=1e-13)
    assert ev(x, ref, dist)[0][0, 0] == pytest.approx(u_c[0, 0], rel=1e-10, abs=1e-13)
