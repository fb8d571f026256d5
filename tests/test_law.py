"""The law: eq. 19 symbolically, and u solving the tracking-error ODE (computed independently)."""
from __future__ import annotations

import numpy as np
import pytest
import sympy

import synth
from synth.expressions import symbol as S

from helpers import CYLINDER, MODELS, ZOO, CController, law_of, random_inputs
from test_emit_c import unlimited


def paper_eq19():
    x1, x2, x3, x4 = (S(f"x{i}") for i in range(1, 5))
    m, A, phi, E, VpA, VpB, H, Bv, Kv, fvi, Fc, Fs, cs, p0, pt = (
        S(n) for n in "m_ta A_A phi E_oil V_pipeA V_pipeB H B_v K_v f_vi F_c F_s c_s p0 pt".split())
    Fd, dFd = S("F_d"), S("F_d__1")
    y0, y1, y2, y3 = (S(f"y__ref{j}") for j in range(4))
    c0, c1, c2 = (S(f"c{j}_y") for j in range(3))
    VA, VB = VpA + x1 * A, VpB + (H - x1) * A / phi
    friction = {"x2 >= 0": (fvi * x2 + Fc + Fs * sympy.exp(-x2 / cs), fvi - Fs / cs * sympy.exp(-x2 / cs)),
                "x2 < 0": (fvi * x2 - Fc - Fs * sympy.exp(x2 / cs), fvi - Fs / cs * sympy.exp(x2 / cs))}
    sg = lambda v: sympy.sign(v) * sympy.sqrt(abs(v))  # noqa: E731
    valve = {"U >= 0": (sg(p0 - x3), sg(x4 - pt)), "U < 0": (sg(x3 - pt), sg(p0 - x4))}
    laws = {}
    for fname, (Ff, dFf) in friction.items():
        for vname, (a1, a2) in valve.items():
            Un = (y3 * VA * VB * phi**2 * m**2 + E * A**2 * m * VB * phi**2 * x2 + E * A**2 * m * VA * x2
                  + dFd * VA * VB * phi**2 * m + dFf * VA * VB * phi * (phi * A * x3 - A * x4)
                  - dFf * VA * VB * phi**2 * (Ff + Fd)
                  + c2 * VA * VB * phi * m * (phi * m * y2 - phi * A * x3 + A * x4)
                  + c2 * VA * VB * phi**2 * m * (Ff + Fd)
                  + c1 * VA * VB * phi**2 * m**2 * (y1 - x2) + c0 * VA * VB * phi**2 * m**2 * (y0 - x1))
            Ud = E * A * m * phi * Bv * Kv * (VB * phi * a1 + VA * a2)
            laws[fname, vname] = (Un / Ud, {S("V_A"): VA, S("V_B"): VB, S("F_f"): Ff, S("dF_f__dx2"): dFf})
    return laws


@pytest.mark.parametrize("friction", ["x2 >= 0", "x2 < 0"])
@pytest.mark.parametrize("valve", ["U >= 0", "U < 0"])
def test_cylinder_law_equals_paper_eq19(friction, valve):
    law = law_of(str(CYLINDER))
    expected, defs = paper_eq19()[friction, valve]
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


def naive_output_derivatives(model, r, output, dist_orders):
    """y, y', ..., y^(r) with every definition inlined: independent of synth's structured calculus."""
    expand = {}
    for d in model.definitions:
        expand[d.sym] = d.expr.xreplace(expand)
    flow = {s.sym: f.xreplace(expand) for s, f in zip(model.states, model.dynamics)}
    signals = {d.name: [S(d.name)] + [S(f"{d.name}__{k}") for k in range(1, dist_orders + 2)]
               for d in model.disturbances}
    y = [output.expr.xreplace(expand)]
    for _ in range(r):
        prev = y[-1]
        nxt = sum((sympy.diff(prev, s) * f for s, f in flow.items()), sympy.S.Zero)
        for sig in signals.values():
            nxt += sum((sympy.diff(prev, sig[k]) * sig[k + 1] for k in range(len(sig) - 1)), sympy.S.Zero)
        y.append(nxt.replace(sympy.DiracDelta, lambda *a: 0))
    return y


@pytest.mark.parametrize("name", ["hydraulic_cylinder"] + ZOO)
def test_u_solves_the_tracking_error_ode(name, tmp_path):
    path = CYLINDER if name == "hydraulic_cylinder" else MODELS / f"{name}.yaml"
    law = unlimited(law_of(str(path)))
    model = law.model
    x, ref, dist = random_inputs(law, 300, seed=11)
    u, status = CController(law, "double", tmp_path)(x, ref, dist)
    ok = status == 0
    assert ok.mean() > 0.9
    rho = law.analysis.max_difference_relative_degree
    gains = {(g.output, g.order): g.value for g in law.gains}
    for i, out in enumerate(model.outputs):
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
            assert abs(residual) <= 1e-8 * sum(abs(t) for t in terms) + 1e-12, (name, out.name, k, residual)
