"""`synth design` on random plants with a declared actuator lag (issue 36, tests beyond the zoo).

Each plant is a second-order axis x1' = x2, x2' = F(x) + k (2 + sin(G(x))) u with random
expression trees F and G, an uncertain gain k and a valve lag declared up to 20 ms at a 10 ms
sample; its given poles are fast enough that the lag makes them unstable on some declared plants.
`synth design` must either record poles and the build then ship them, or stop with one located
line and write nothing.  What the record claims (the sampled loop stable on every declared plant)
is checked independently of synth's sampled-loop analysis: the compiled `_control` the build ships,
in a loop written here (NumPy RK4 of the plant and of the lag, a zero-order hold), on the corners
of k and the lag -- a small deviation of the initial state must not grow tenfold over the run (what
"stable" means on a moving run: `sampled_loop.MARGINAL_GROWTH`), where the given poles' deviation
grows by orders of magnitude on some corner whenever the design found them unstable.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import sympy
from hypothesis import given
from hypothesis import strategies as st

import synth
from synth.cli import main
from synth.sim.sampled_loop import MARGINAL_GROWTH

from helpers import CController, fuzz_settings, rk4
from test_random_plants import ALLOWED_REFUSALS
from trees import expressions

T = 0.01
LAG = 0.02
DURATION = 2.0
#: what "stable" claims of a moving run (sampled_loop.MARGINAL_GROWTH): a deviation grows less than
#: tenfold over the whole scenario; more than that from the run's first quarter to its last refutes it
GROWTH = MARGINAL_GROWTH


def plant_text(f: str, g: str, poles: tuple[int, int]) -> str:
    return f"""name: lagged
states: {{x1: {{min: -2, max: 2}}, x2: {{min: -4, max: 4}}}}
inputs: {{u: {{min: -200, max: 200, lag: {{max: {LAG}}}}}}}
parameters:
  k: {{value: 1.0, min: 0.7, max: 1.3}}
outputs: {{y: x1}}
definitions:
  F: "{f}"
  G: "{g}"
dynamics:
  x1: x2
  x2: F + k*(2 + sin(G))*u
controller:
  poles: {{y: [{poles[0]}, {poles[1]}]}}
  sample_time: {T}
scenarios:
  track:
    duration: {DURATION}
    sample_time: {T}
    reference: {{y: "0.3*sin(2*t)"}}
    initial_state: {{x1: 0.0, x2: 0.6}}
"""


def deviation_growth(control: CController, k: float, lag: float, substeps: int = 10) -> float:
    """How a small deviation of the initial position grows: its largest size over the run's last
    quarter over that in its first (below 1 where the loop contracts it); the plant and the lag
    integrated here (RK4), the law `control` (the compiled C the build ships) held over each sample;
    `lag` > 0."""
    from synth.model.model import inline_definitions
    law = control.law
    m = law.model
    x1, x2, a = (sympy.Symbol(n) for n in ("x1", "x2", "a"))
    defs = inline_definitions(m.definitions)
    values = {p.sym: (k if p.name == "k" else p.value) for p in m.parameters}
    accel = sympy.sympify(m.dynamics[1]).xreplace(defs).xreplace(values).xreplace({m.inputs[0].sym: a})
    state = dict(zip((s.sym for s in m.states), (x1, x2)))
    f = sympy.lambdify((x1, x2, a), accel.xreplace(state), "numpy")
    refs = law.references

    def reference(t):
        by_order = {0: 0.3 * math.sin(2 * t), 1: 0.6 * math.cos(2 * t), 2: -1.2 * math.sin(2 * t)}
        return [by_order[s.order] for s in refs]

    def run(z):
        h = T / substeps
        out = []
        for step in range(int(round(DURATION / T))):
            u, _ = control(z[None, :2], [reference(step * T)], [[0.0]])
            u = float(u[0, 0])

            def d(z):
                return np.array([z[1], f(z[0], z[1], z[2]), (u - z[2]) / lag])
            z = rk4(d, z, h, substeps)
            out.append(z.copy())
        return np.array(out)
    u0, _ = control(np.array([[0.0, 0.6]]), [reference(0.0)], [[0.0]])
    start = np.array([0.0, 0.6, float(u0[0, 0])])
    delta = 1e-5
    nominal, moved = run(start), run(start + np.array([delta, 0.0, 0.0]))
    if not (np.all(np.isfinite(nominal)) and np.all(np.isfinite(moved))):
        return math.inf
    quarter = len(nominal) // 4
    gap = np.max(np.abs(moved[:, :2] - nominal[:, :2]), axis=1)
    return float(np.max(gap[-quarter:]) / np.max(gap[:quarter]))


@fuzz_settings(2)
@given(expressions(("x1", "x2"), max_leaves=6), expressions(("x1", "x2"), max_leaves=5),
       st.sampled_from(((-60, -80), (-90, -90), (-50, -120))))
def test_random_plants_with_a_lag_get_a_design_the_loop_holds(f, g, poles):
    import tempfile
    with tempfile.TemporaryDirectory(prefix="synth-lag-") as tmp:
        _design_holds(Path(tmp), f, g, poles)


def _design_holds(directory: Path, f: str, g: str, poles) -> None:
    import contextlib
    import io
    path = directory / "lagged.yaml"
    path.write_text(plant_text(f, g, poles))
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["design", str(path)])
    record = directory / "lagged.design.yaml"
    if code != 0:
        lines = [ln for ln in err.getvalue().splitlines() if ln.startswith(str(path))]
        assert code == 1 and len(lines) == 1 and "Traceback" not in err.getvalue(), err.getvalue()
        assert not record.exists()
        # the search's answer with its figures (what limits it), a scenario whose run is the fallback's
        # (a force no input within the limits can hold), or what random trees may be
        assert ("no poles keep the sampled loop stable on every declared plant: the best found" in lines[0] or
                "scenarios.track: the law fell back to the safe input in" in lines[0] or
                any(why in lines[0] for why in ALLOWED_REFUSALS)), lines[0]
        return
    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        assert main([str(path), "-o", str(directory / "out")]) == 0       # the build ships and verifies it
    shipped = synth.design.shipped.shipped_law(synth.load_model(path))
    assert shipped.source == "recorded"
    corners = [(k, LAG) for k in (0.7, 1.3)]       # the lag's max: where the given poles fail
    control = CController(shipped.law, "double", directory / "shipped")
    growth = {c: deviation_growth(control, *c) for c in corners}
    assert max(growth.values()) < GROWTH, (f, g, poles, shipped.poles_text(), growth)
    if shipped.record.changed and "unstable on" in shipped.record.reason:
        # the harness can tell: the given poles, unstable on a declared plant by the design's
        # analysis, let a deviation grow on one of the corners here too
        given = CController(synth.derive_law(synth.analyze(synth.load_model(path))), "double", directory / "given")
        assert max(deviation_growth(given, *c) for c in corners) > GROWTH, (f, g, poles, shipped.record.reason)


def test_a_run_of_the_fallback_is_never_verified(tmp_path):
    """Found by the test above: a force no input within the limits holds (F = sinh(10)^3) made the law
    fall back in every sample, the states left their ranges by 10^12, and `synth design` recorded the
    poles as "stable on all 9 declared plants" (rho 0.994: deviations relative to states growing
    without bound).  A loop linearized along a run of the fallback says nothing of the law: design
    and build stop at the scenario, write nothing; analyze warns."""
    import contextlib
    import io
    path = tmp_path / "lagged.yaml"
    path.write_text(plant_text("(sinh((10)))**3", "x1", (-50, -120)))
    for argv in (["design", str(path)], [str(path), "-o", str(tmp_path / "out")], ["analyze", str(path)]):
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            code = main(argv)
        said = [ln for ln in err.getvalue().splitlines() if "fell back to the safe input in 100% of the samples "
                "of this scenario's nominal run (SINGULAR 199)" in ln]
        if argv[0] == "analyze":
            assert code == 0 and len(said) == 1 and said[0].startswith(f"{path}: warning: scenario track: "), err.getvalue()
        else:
            assert code == 1 and len(said) == 1 and said[0].startswith(f"{path}:17: scenarios.track: "), err.getvalue()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lagged.yaml"]
