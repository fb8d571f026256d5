"""Differential test of the whole pipeline on random plants (hypothesis), independent of the zoo.

Two families of plants with random nonlinearities F, G, H (expression trees
over the whole whitelist) whose structure fixes the right answers:

- plain:  x1' = x2, x2' = F(x) + (2 + sin(G(x))) u + d, x3' = -x3 + tanh(H(x)); y = x1
- hidden: as plain, plus x1' = x2 + K(x) u and x3' = -x3 + tanh(H(x)) - K'(x) u, where K' is
          K spelt differently (K*(1 + x1) - K*x1), so u cancels in y' = (x1 + x3)' only
          on the mathematics, not on the spelling; y = x1 + x3
- switched: as plain, but the input's coefficient switches with its sign, like a valve:
          x2' = F + Piecewise((2 + sin(G), u >= 0), (3 + cos(H), True)) u + d

Both have r = 2, r_d = 2 and one internal state.  For every plant the
analysis must find exactly that, and at random points of the domain the
generated C (compiled, double), SymPy's law (NumPy evaluator) and the CasADi
function must agree, and the C's u must solve the tracking-error ODE computed
independently with every definition written out (test_law.naive_output_derivatives).
"""
from __future__ import annotations

import ctypes
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import sympy
from hypothesis import given
from hypothesis import strategies as st

import synth
from synth.emit.c.code import Interface, emit_c, params_struct
from synth.errors import SynthError

from helpers import STRICT, fuzz_settings, random_inputs
from test_emit_c import casadi_eval
from test_law import naive_output_derivatives, scalar_function
from trees import expressions

PLANTS = 8
ALLOWED_REFUSALS = ("not finite", "not real", "NaN or infinite", "cannot decide", "beyond double precision",
                    "is too large", "divides by zero")
STATES = ("x1", "x2", "x3")


def plant_text(k: int, family: str, f: str, g: str, h: str, kk: str) -> str:
    hidden = family == "hidden"
    gain = f"Piecewise((2 + sin(G), u >= 0), (3 + cos({h}), True))" if family == "switched" else "(2 + sin(G))"
    x1 = f"x2 + ({kk})*u" if hidden else "x2"
    x3 = f"-x3 + tanh({h})" + (f" - (({kk})*(1 + x1) - ({kk})*x1)*u" if hidden else "")
    return f"""
name: plant{k}
states: {{x1: {{min: -2, max: 2}}, x2: {{min: -2, max: 2}}, x3: {{min: -2, max: 2}}}}
inputs: {{u: {{}}}}
disturbances: {{d: {{min: -1, max: 1}}}}
outputs: {{y: {"x1 + x3" if hidden else "x1"}}}
definitions:
  F: "{f}"
  G: "{g}"
dynamics:
  x1: "{x1}"
  x2: F + {gain}*u + d
  x3: "{x3}"
controller: {{poles: {{y: [-2, -3]}}}}
"""


plant = st.tuples(st.sampled_from(("plain", "hidden", "switched")), *[expressions(STATES, max_leaves=8)] * 4)


def laws_of(specs):
    """(text, law) for the plants the front end accepts; a refusal must be a located SynthError."""
    out = []
    for k, (family, f, g, h, kk) in enumerate(specs):
        text = plant_text(k, family, f, g, h, kk)
        try:
            model = synth.load_model_text(text, f"plant{k}.yaml")
            law = synth.derive_law(synth.analyze(model))
        except SynthError as exc:
            # a refusal must be located, and only about what random trees can legitimately
            # do (be undefined everywhere, or beyond what the numbers can show); never about
            # the structure, which is right by construction
            assert str(exc).startswith(f"plant{k}.yaml"), str(exc)
            assert any(f in str(exc) for f in ALLOWED_REFUSALS), str(exc)
            continue
        a = law.analysis
        assert a.relative_degrees == (2,), text
        assert a.outputs[0].disturbance_relative_degree == 2 and a.internal_dynamics_dim == 1, text
        out.append((text, law))
    return out


def compiled(laws, tmp: Path):
    sources = []
    for _, law in laws:
        files = emit_c(law)
        for name, body in files.items():
            (tmp / name).write_text(body)
        sources.append(str(tmp / f"{law.model.name}.c"))
    lib = tmp / "plants.so"
    proc = subprocess.run(["gcc", *STRICT, "-O0", "-shared", "-fPIC", *sources, "-o", str(lib), "-lm"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[:3000]
    return ctypes.CDLL(str(lib))


def c_eval(dll, law, x, ref, dist):
    fn = getattr(dll, f"{law.model.name}_control")
    p = params_struct(dll, law)
    nu = len(law.model.inputs)
    u = np.zeros((len(x), nu))
    status = np.zeros(len(x), dtype=int)
    for k in range(len(x)):
        rows = [np.ascontiguousarray(a[k]) for a in (x, ref, dist)]
        out = np.zeros(nu)
        status[k] = fn(*(a.ctypes.data_as(ctypes.c_void_p) for a in [p] + rows + [out]))
        u[k] = out
    return u, status


@fuzz_settings(5)
@given(st.lists(plant, min_size=PLANTS, max_size=PLANTS))
def test_random_plants_get_the_right_law_and_c(specs):
    laws = laws_of(specs)
    assert len(laws) >= PLANTS // 2, "most random plants must be accepted"
    with tempfile.TemporaryDirectory() as tmp:
        dll = compiled(laws, Path(tmp))
        for text, law in laws:
            x, ref, dist = random_inputs(law, 40, seed=3)
            keep = well_conditioned(law.model, x, dist)
            if not keep.any():
                continue
            x, ref, dist = x[keep], ref[keep], dist[keep]
            u_c, st_c = c_eval(dll, law, x, ref, dist)
            u_ref, st_ref = synth.LawEvaluator(law)(x, ref, dist)
            np.testing.assert_array_equal(st_c, st_ref, err_msg=text)
            ok = st_c == 0
            np.testing.assert_allclose(u_c[ok], u_ref[ok], rtol=1e-8, atol=1e-12, err_msg=text)
            u_ca = casadi_eval(synth.control_function(law), x, ref, dist, [v for _, v, *_ in Interface.of(law).params])
            np.testing.assert_allclose(u_c[ok], u_ca[ok], rtol=1e-8, atol=1e-12, err_msg=text)
            check_error_ode(law, x, ref, dist, u_c, ok, text)


def well_conditioned(model, x, dist) -> np.ndarray:
    """Points where no sin/cos/tan of the model has an argument beyond 1e6 in size: there one
    rounding step of the argument is a large part of a period, and two correct evaluations
    (C, NumPy) that round differently before the function disagree completely."""
    inline = {}
    for d in model.definitions:
        inline[d.sym] = d.expr.xreplace(inline)
    zero = {u.sym: 0 for u in model.inputs}
    args = {f.args[0].xreplace(zero) for e in model.dynamics for f in e.xreplace(inline).atoms(
        sympy.sin, sympy.cos, sympy.tan)}
    syms = [s.sym for s in model.states] + [d.sym for d in model.disturbances]
    keep = np.ones(len(x), dtype=bool)
    values = np.hstack([x, dist[:, :len(model.disturbances)]])
    for arg in args:
        # numbers as floats: NumPy cannot take the log of an integer of 80 digits
        fn = sympy.lambdify(syms, arg.evalf(), modules=[{"sign": np.sign, "Abs": np.abs}, "numpy"])
        with np.errstate(all="ignore"):
            a = np.broadcast_to(np.asarray(fn(*values.T), dtype=float), (len(x),))
        keep &= ~(np.abs(a) > 1e6)
    return keep


def check_error_ode(law, x, ref, dist, u, ok, text):
    """The second derivative of y, written out independently and evaluated with 30 digits at
    the C's u, equals the one the error ODE demands, y_rt'' + c1 (y_rt' - y') + c0 (y_rt - y),
    up to the rounding of u itself."""
    model = law.model
    ys = naive_output_derivatives(model, 2, model.outputs[0], law.analysis.max_difference_relative_degree)
    drift = ys[2].xreplace({s.sym: 0 for s in model.inputs})
    syms = [s.sym for s in model.states] + [s.sym for s in model.inputs] + [s.sym for s in law.disturbances]
    fns = [scalar_function(syms, e, digits=30) for e in ys + [drift]]
    c0, c1 = (g.value for g in law.gains)
    values = np.hstack([x, u, dist])[ok]
    r = ref[ok]
    y0, y1, y2, b = (np.array([f(*row) for row in values]) for f in fns)
    terms = np.stack([r[:, 2], -y2, c1 * (r[:, 1] - y1), c0 * (r[:, 0] - y0)])
    scale = np.abs(terms).sum(axis=0) + np.abs(b) + np.abs(y2 - b)
    finite = np.isfinite(scale)
    residual = np.abs(terms.sum(axis=0))
    bad = finite & ~(residual <= 1e-9 * scale + 1e-12)
    assert not bad.any(), (text, terms[:, bad][:, 0], scale[bad][0])


def singular_plant_text(k: int, f: str, g: str, start: float) -> str:
    """A random plant whose decoupling coefficient x3 (2 + sin(G)) vanishes on x3 = 0, with a
    declared start-up input there."""
    return f"""
name: sing{k}
states: {{x1: {{min: -2, max: 2}}, x2: {{min: -2, max: 2}}, x3: {{min: -2, max: 2}}}}
inputs: {{u: {{min: -5, max: 5, on_singular: {start!r}}}}}
outputs: {{y: x1}}
definitions:
  F: "{f}"
  G: "{g}"
dynamics:
  x1: x2
  x2: F + x3*(2 + sin(G))*u
  x3: -x3
controller: {{poles: {{y: [-2, -3]}}}}
"""


@fuzz_settings(5)
@given(st.lists(st.tuples(expressions(STATES, max_leaves=8), expressions(STATES, max_leaves=8),
                          st.floats(-5.0, 5.0, allow_nan=False)), min_size=4, max_size=4))
def test_random_plants_give_their_on_singular_input_alike_in_c_reference_and_casadi(specs):
    """On the singular set (x3 = 0) the C, the NumPy reference and CasADi all give the declared
    on_singular input (SINGULAR | FALLBACK), and elsewhere the same law; NaN stays DOMAIN."""
    laws, started = [], 0
    for k, (f, g, start) in enumerate(specs):
        text = singular_plant_text(k, f, g, start)
        try:
            laws.append((text, synth.derive_law(synth.analyze(synth.load_model_text(text, f"sing{k}.yaml")))))
        except SynthError as exc:
            assert str(exc).startswith(f"sing{k}.yaml") and any(a in str(exc) for a in ALLOWED_REFUSALS), str(exc)
    with tempfile.TemporaryDirectory() as tmp:
        dll = compiled(laws, Path(tmp)) if laws else None
        for text, law in laws:
            x, ref, dist = random_inputs(law, 40, seed=5)
            x[::2, 2] = 0.0                                  # half the points on the singular set
            u_c, st_c = c_eval(dll, law, x, ref, dist)
            u_ref, st_ref = synth.LawEvaluator(law)(x, ref, dist)
            np.testing.assert_array_equal(st_c, st_ref, err_msg=text)
            np.testing.assert_allclose(u_c, u_ref, rtol=1e-8, atol=1e-12, err_msg=text)
            u_ca = casadi_eval(synth.control_function(law), x, ref, dist, [v for _, v, *_ in Interface.of(law).params])
            np.testing.assert_allclose(u_c, u_ca, rtol=1e-8, atol=1e-12, err_msg=text)
            singular, domain = (st_c & 8) != 0, (st_c & 32) != 0
            # on x3 = 0 the law has no value: SINGULAR there, or DOMAIN where the plant itself is NaN
            assert (singular | domain)[::2].all(), text
            start = law.model.inputs[0].on_singular
            np.testing.assert_array_equal(u_c[singular & ~domain, 0], start, err_msg=text)
            np.testing.assert_array_equal(u_c[domain, 0], 0.0, err_msg=text)
            started += int(np.sum(singular & ~domain))
    assert started or not laws, "no point took the on_singular input"


def coupled_plant_text(k: int, n: int, fs, gs, hs, limited) -> str:
    """n outputs x_i and n inputs, all coupled: x_i' = F_i + (3 + sin G_i) u_i + sum_j 0.5 tanh(H_ij) u_j
    (i != j), with x3' = -x3 + 0.1 x1 for n = 2: the decoupling matrix is diagonally dominant, so
    regular, but nothing is diagonal; a
    limited input has min/max (both sides clipped), the others none (both sides tested at LIMIT)."""
    names = [f"x{i + 1}" for i in range(n)]
    states = ", ".join(f"{v}: {{min: -2, max: 2}}" for v in sorted(set(STATES) | set(names)))
    inputs = ", ".join(f"u{j + 1}: {{min: -4, max: 4}}" if lim else f"u{j + 1}: {{}}" for j, lim in enumerate(limited))
    dyn = []
    for i in range(n):
        terms = [f"({fs[i]})", f"(3 + sin({gs[i]}))*u{i + 1}"]
        terms += [f"0.5*tanh({hs[(i * n + j) % len(hs)]})*u{j + 1}" for j in range(n) if j != i]
        dyn.append(f'  {names[i]}: "{" + ".join(terms)}"')
    if n == 2:
        dyn.append("  x3: -x3 + 0.1*x1")   # the trees' third variable: a stable internal state
    return f"""
name: coupled{k}
states: {{{states}}}
inputs: {{{inputs}}}
outputs: {{{", ".join(f"y{i + 1}: {v}" for i, v in enumerate(names))}}}
dynamics:
{chr(10).join(dyn)}
controller: {{poles: {{{", ".join(f"y{i + 1}: [-{2 + i}]" for i in range(n))}}}}}
"""


@fuzz_settings(5)
@given(st.lists(st.tuples(st.sampled_from((2, 3, 4)), st.lists(expressions(STATES, max_leaves=6), min_size=9,
                                                                  max_size=9),
                          st.lists(st.booleans(), min_size=4, max_size=4)), min_size=4, max_size=4))
def test_random_coupled_plants_c_reference_and_casadi_agree(specs):
    """Blocks of 2 coupled inputs (Cramer's rule, its divisor tested) and of 3 and 4 (the
    elimination): at random points the C, the NumPy reference and CasADi give the same u and status."""
    laws = []
    for k, (n, exprs, limited) in enumerate(specs):
        text = coupled_plant_text(k, n, exprs[:4], exprs[3:7], exprs[6:], limited[:n])
        try:
            law = synth.derive_law(synth.analyze(synth.load_model_text(text, f"coupled{k}.yaml")))
        except SynthError as exc:
            assert str(exc).startswith(f"coupled{k}.yaml") and any(a in str(exc) for a in ALLOWED_REFUSALS), str(exc)
            continue
        assert [len(b.inputs) for b in law.blocks] == [n], text
        laws.append((text, law))
    with tempfile.TemporaryDirectory() as tmp:
        dll = compiled(laws, Path(tmp)) if laws else None
        for text, law in laws:
            x, ref, dist = random_inputs(law, 40, seed=7)
            keep = well_conditioned(law.model, x, dist)
            x, ref, dist = x[keep], ref[keep], dist[keep]
            if not len(x):
                continue
            u_c, st_c = c_eval(dll, law, x, ref, dist)
            u_ref, st_ref = synth.LawEvaluator(law)(x, ref, dist)
            np.testing.assert_array_equal(st_c, st_ref, err_msg=text)
            ok = (st_c & ~1) == 0          # applied as derived, perhaps clipped
            np.testing.assert_allclose(u_c[ok], u_ref[ok], rtol=1e-8, atol=1e-12, err_msg=text)
            u_ca = casadi_eval(synth.control_function(law), x, ref, dist, [v for _, v, *_ in Interface.of(law).params])
            np.testing.assert_allclose(u_c[ok], u_ca[ok], rtol=1e-8, atol=1e-12, err_msg=text)
            for j, inp in enumerate(law.model.inputs):
                if inp.min is not None:
                    assert (u_c[:, j] >= inp.min).all() and (u_c[:, j] <= inp.max).all(), text
