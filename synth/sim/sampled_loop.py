"""The true sampled loop: the closed loop as it runs, linearized along each scenario's trajectory.

One sample of the loop maps the plant's state x_k (and, on sensors, the estimator's own state:
the EKF's prediction z_k or the derivative filters) to the next one: the estimator's update, the
law on what it gives and the valve compensation compute u_k, the plant is integrated over the
sample with u_k held (classic RK4 with the substeps of `synth simulate`, the disturbance held at
its sample value), and the EKF predicts.  Its Jacobian J_k (CasADi's AD; compiled with the system
compiler where there is one) along the nominal closed-loop trajectory of a scenario gives the
growth of small deviations,

    rho = exp( lim 1/N log |J_N ... J_1 v| )      (the largest Lyapunov exponent, per sample),

computed by QR iteration.  Where the trajectory rests at an equilibrium every J_k is the same and
rho is its spectral radius; along a tracking run it is the mean rate at which a deviation grows
or dies out per sample, reversals and force peaks included.  rho < 1: the loop pulls deviations
back; rho > 1: they grow (the loop is unstable on that plant).  The EKF's covariance is taken
from the nominal run (its gain is frozen along it); the reference prefilter acts outside the loop.

The plant differs from the controller's model only in its parameters: `robustness` runs the
nominal trajectory once per scenario and evaluates J along it for the nominal plant, each
uncertain parameter at its bounds, every corner of the declared box, and then searches, per
uncertain parameter with the others nominal, the interval over which the loop stays stable (its
margin), by bisection from the value to where rho reaches 1.  A scenario's acting plant limits
and actuator dynamics are not part of the linearization.

Example:
    >>> from synth import analyze, derive_law, load_model
    >>> law = derive_law(analyze(load_model("tests/models/uncertain_double_integrator.yaml")))
    >>> r = robustness(law)
    >>> round(r.cases[0].worst, 4), r.margins[0].stable[1] > 1.9
    (0.9048, True)
"""
from __future__ import annotations

import hashlib
import itertools
import math
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Mapping

import casadi as ca
import numpy as np

from synth.emit.c_code import Interface
from synth.symbolic.casadi_bridge import Translator
from synth.symbolic.law import ControlLaw

#: a loop with rho above 1 + STABILITY_TOL grows deviations (unstable); within the tolerance it is
#: marginal (the cylinder's pressure level at rest: a continuum of equilibria, eigenvalue exactly 1)
STABILITY_TOL = 1e-6
#: a margin's end is found to this fraction of the parameter's value (or declared half-width)
MARGIN_RESOLUTION = 0.02
#: a margin is searched out to this many declared half-widths beyond the value
MARGIN_REACH = 8.0
#: corners of the declared box, at most (beyond, a seeded sample of them)
MAX_CORNERS = 64


@dataclass(frozen=True)
class LoopCase:
    """One plant: the parameter values that differ from the scenario's own, and rho per scenario."""
    label: str
    parameters: Mapping[str, float]
    radius: Mapping[str, float]

    @property
    def worst(self) -> float:
        return max(self.radius.values())

    @property
    def stable(self) -> bool:
        return self.worst <= 1.0 + STABILITY_TOL


@dataclass(frozen=True)
class Margin:
    """The interval of one uncertain parameter (the others nominal) over which the loop is stable;
    an end is None where the loop was still stable at the search limit (`reach`)."""
    parameter: str
    value: float
    declared: tuple[float, float]
    stable: tuple[float | None, float | None]
    reach: tuple[float, float]

    @property
    def covered(self) -> bool:
        """Is the declared range inside the stable interval?"""
        lo, hi = self.stable
        return (lo is None or lo < self.declared[0]) and (hi is None or hi > self.declared[1])

    def text(self) -> str:
        lo, hi = self.stable
        left = f"below {self.reach[0]:.4g}" if lo is None else f"{lo:.4g}"
        right = f"beyond {self.reach[1]:.4g}" if hi is None else f"{hi:.4g}"
        return f"{left} .. {right}"


@dataclass(frozen=True)
class Robustness:
    """The sampled-loop analysis of a law: per plant case rho per scenario, margins, warnings."""
    sample_time: float
    scenarios: tuple[str, ...]
    cases: tuple[LoopCase, ...]
    margins: tuple[Margin, ...]
    warnings: tuple[str, ...] = ()
    substeps: int = 40
    #: the poles the analysis used, per output (None where the law was given coefficients)
    poles: Mapping[str, tuple[complex, ...]] | None = None
    notes: tuple[str, ...] = field(default=())

    @property
    def nominal(self) -> LoopCase:
        return self.cases[0]

    @property
    def worst_declared(self) -> LoopCase:
        return max(self.cases, key=lambda c: c.worst)


def uncertain_parameters(model):
    """The parameters with a declared range."""
    return [p for p in model.parameters if p.uncertain]


class _Loop:
    """The Jacobian of one sample of the closed loop of a scenario, as a (compiled) CasADi function
    mapped over the samples of a trajectory."""

    def __init__(self, law: ControlLaw, runner, substeps: int):
        from synth.emit.casadi_function import StepGraph, control_function, plant_function
        m = law.model
        self.law, self.runner = law, runner
        iface = Interface.of(law)
        nx, nu, nd = len(m.states), len(m.inputs), max(len(m.disturbances), 1)
        np_plant, np_ctrl = len(m.parameters), len(iface.params)
        plant = plant_function(m)
        period = runner.scenario.sample_time
        h = period / substeps
        xs, us, ds, ps = (ca.SX.sym(n, k) for n, k in (("x", nx), ("u", nu), ("d", nd), ("p", np_plant)))
        d_in = ds[:len(m.disturbances)] if m.disturbances else ca.SX(0, 1)
        k1 = plant(xs, us, d_in, ps)
        k2 = plant(xs + h / 2 * k1, us, d_in, ps)
        k3 = plant(xs + h / 2 * k2, us, d_in, ps)
        k4 = plant(xs + h * k3, us, d_in, ps)
        x_next = xs + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        substep = ca.Function("substep", [xs, us, ds, ps], [x_next, ca.jacobian(x_next, ca.vertcat(xs, us))])
        X, D, PPL, PC = (ca.MX.sym(n, k) for n, k in (("x", nx), ("d", nd), ("pp", np_plant), ("pc", np_ctrl)))
        REF = ca.MX.sym("ref", len(law.references))
        self.sensors = runner.sensors is not None
        if not self.sensors:
            DIST = ca.MX.sym("dist", max(len(law.disturbances), 1))
            u = control_function(law)(X, REF, DIST[:len(law.disturbances)] if law.disturbances else
                                      ca.MX(0, 1), PC)
            state, extra, cmd, est_next = X, [REF, DIST], u, None
        else:
            graph = StepGraph(law)
            n_est = graph.state_size
            EST = ca.MX.sym("est", n_est)
            PF = ca.MX.sym("P", n_est * n_est if graph.ekf is not None else 0)
            meas = _measurement(graph.design, m, X, D, PPL)
            out = graph(EST, PF, meas, REF, PC)
            state, extra, cmd, est_next = ca.vertcat(X, EST), [REF, PF], out["u"], out["est_next"]
        # the plant over one sample with the command held: tangent of the substeps by the chain rule
        xk, tangent = X, ca.MX.eye(nx)
        du = ca.MX.zeros(nx, nu)
        for _ in range(substeps):
            xn, jk = substep(xk, cmd, D, PPL)
            tangent, du = ca.mtimes(jk[:, :nx], tangent), ca.mtimes(jk[:, :nx], du) + jk[:, nx:]
            xk = xn
        # d x_next / d state: the plant's own tangent plus the command's dependence on the state
        jac = ca.horzcat(tangent, ca.MX.zeros(nx, state.shape[0] - nx)) + ca.mtimes(du, ca.jacobian(cmd, state))
        if est_next is not None:
            jac = ca.vertcat(jac, ca.jacobian(est_next, state))
        self.inputs = [state] + extra + [D, PPL, PC]
        self.size = state.shape[0]
        self.function = _compiled(ca.Function("synth_loop", self.inputs, [jac]))
        self._maps: dict[int, ca.Function] = {}

    def trajectory(self, result, plant_values: Mapping[str, float], controller_values) -> list[np.ndarray]:
        """The mapped inputs along a nominal run: states, the law's inputs, disturbance, parameters."""
        m, law, runner = self.law.model, self.law, self.runner
        n = len(result.t)
        d = runner.dgrid[:n, 0, :]
        pp = np.tile(np.array([plant_values[p.name] for p in m.parameters] or [0.0])[:, None], (1, n))
        pc = np.tile(np.asarray(controller_values, dtype=float)[:, None], (1, n))
        if not self.sensors:
            dist = result.dist if result.dist.size else np.zeros((n, 1))
            return [result.x.T, result.ref.T, dist.T, d.T, pp, pc]
        sensors = runner.sensors
        states = result.step_state
        est_name = "z" if sensors.design.kind == "ekf" else "filt"
        est = sensors.member(states, est_name)
        # the estimator state going into sample k is what sample k - 1 left (the first: after _init)
        est_in = np.vstack([est[:1], est[:-1]])
        if sensors.design.kind == "ekf":
            cov = sensors.member(states, "P")
            cov_in = np.vstack([cov[:1], cov[:-1]])
        else:
            cov_in = np.zeros((n, 0))
        ref = sensors.member(states, "ref")
        return [np.vstack([result.x.T, est_in.T]), ref.T, cov_in.T, d.T, pp, pc]

    def radii(self, args: list[np.ndarray], plants: list[np.ndarray]) -> list[float]:
        """rho along the trajectory for each plant parameter vector in `plants` (one mapped call)."""
        n, k = args[0].shape[1], self.size
        batch = [np.tile(a, (1, len(plants))) for a in args]
        batch[-2] = np.hstack([np.tile(pp[:, None], (1, n)) for pp in plants])
        jac = self._mapped(n * len(plants))(*batch).full()
        jac = jac.reshape(k, len(plants), n, k).transpose(1, 2, 0, 3)      # [plant, sample, row, col]
        # deviations are measured relative to each state's size along the trajectory
        size = np.max(np.abs(args[0]), axis=1)
        size = np.where(size > 0, size, 1.0)
        return list(_growth(jac * size[None, None, None, :] / size[None, None, :, None]))

    def _mapped(self, count: int) -> ca.Function:
        fn = self._maps.get(count)
        if fn is None:
            fn = self._maps[count] = self.function.map(count, "thread", 2)
        return fn


def _growth(jac: np.ndarray) -> np.ndarray:
    """rho of sequences of Jacobians [plant, sample, row, col]: the spectral radius where a sequence
    is all the same matrix (at rest), else the mean log growth of a deviation per sample (power
    iteration from a fixed direction, renormalized every sample)."""
    plants, n, k = jac.shape[0], jac.shape[1], jac.shape[2]
    out = np.empty(plants)
    with np.errstate(all="ignore"):
        finite = np.all(np.isfinite(jac), axis=(1, 2, 3))
        v = np.tile(np.random.default_rng(0).standard_normal(k), (plants, 1))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        total = np.zeros(plants)
        for i in range(n):
            v = np.einsum("pij,pj->pi", jac[:, i], v)
            norm = np.linalg.norm(v, axis=1)
            total += np.log(np.maximum(norm, 1e-300))
            v /= np.where(norm > 0, norm, 1.0)[:, None]
    for p in range(plants):
        if not finite[p]:
            out[p] = math.inf
        elif np.allclose(jac[p], jac[p, :1], rtol=1e-12, atol=0.0):
            # at rest: every sample's Jacobian is the same, and rho is its spectral radius
            out[p] = float(np.max(np.abs(np.linalg.eigvals(jac[p, 0]))))
        else:
            out[p] = math.exp(total[p] / n)
    return out


def _measurement(design, m, X, D, PPL):
    """The plant's measurements without noise: the design's expressions on the plant's state,
    disturbances and parameters."""
    env = {s.sym: X[i] for i, s in enumerate(m.states)}
    env.update({d.sym: D[i] for i, d in enumerate(m.disturbances)})
    env.update({p.sym: PPL[i] for i, p in enumerate(m.parameters)})
    tr = Translator(env)
    return ca.vertcat(*[tr(e) for e in design.meas_exprs])


_LIBRARIES: dict[str, tuple] = {}


def _compiled(function: ca.Function) -> ca.Function:
    """The function compiled to a shared library by the system compiler (cached per process by its
    C text); the function itself where there is no compiler or the build fails."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        return function
    with tempfile.TemporaryDirectory(prefix="synth-loop-") as folder:
        cwd = Path.cwd()
        try:
            os.chdir(folder)
            function.generate("synth_loop.c")
        finally:
            os.chdir(cwd)
        text = (Path(folder) / "synth_loop.c").read_text()
        key = hashlib.sha256(text.encode()).hexdigest()
        if key not in _LIBRARIES:
            lib = Path(folder) / "libsynth_loop.so"
            proc = subprocess.run([cc, "-O1", "-shared", "-fPIC", str(Path(folder) / "synth_loop.c"), "-o",
                                   str(lib), "-lm"], capture_output=True, text=True)
            if proc.returncode != 0:
                return function
            _LIBRARIES[key] = ca.external("synth_loop", str(lib))   # loaded: the file may go
        return _LIBRARIES[key]


def robustness(law: ControlLaw, controller: Mapping[str, float] | None = None, margins: bool = True,
               substeps: int | None = None) -> Robustness | None:
    """The sampled-loop analysis of `law` (None without a sample time or scenarios).  `controller`
    overrides params fields (gains) of the controller, as `ScenarioRunner.run` takes them."""
    from synth.sim.simulate import SUBSTEPS, ScenarioRunner
    m = law.model
    period = m.controller.sample_time if m.controller else None
    if not period or not m.scenarios:
        return None
    substeps = substeps or SUBSTEPS
    runs = []
    seen = []
    for sc in m.scenarios:
        key = replace(sc, name="")
        if key in seen:        # the same loop under another name
            continue
        seen.append(key)
        runner = ScenarioRunner(m, sc.name, law, substeps)
        values = list(runner.field_values)
        for name, value in (controller or {}).items():
            values[runner.fields.index(name)] = value
        result = runner.run(controller=controller)
        loop = _Loop(runner.law, runner, substeps)
        runs.append((sc.name, runner, loop, loop.trajectory(result, runner.plant_values, values)))
    return _analyze(law, runs, period, substeps, margins)


def _radius(runs, changes: Mapping[str, float], stop_unstable: bool = False) -> dict[str, float]:
    """rho per scenario for the plant with `changes` to its parameters (early exit when asked)."""
    return {name: r[0] for name, r in _radii(runs, [changes], stop_unstable).items()}


def _radii(runs, plants: list[Mapping[str, float]], stop_unstable: bool = False) -> dict[str, list[float]]:
    """rho per scenario for each plant (parameter changes), all plants of a scenario in one call."""
    out = {}
    for name, runner, loop, args in runs:
        vectors = [np.array([dict(runner.plant_values, **c)[p.name] for p in runner.model.parameters] or [0.0])
                   for c in plants]
        out[name] = loop.radii(args, vectors)
        if stop_unstable and max(out[name]) > 1.0 + STABILITY_TOL:
            break
    return out


def _analyze(law, runs, period, substeps, with_margins) -> Robustness:
    m = law.model
    uncertain = uncertain_parameters(m)
    plants = [("nominal", {})]
    for p in uncertain:
        plants += [(f"{p.name} = {bound}", {p.name: getattr(p, bound)}) for bound in ("min", "max")]
    if len(uncertain) > 1:
        corners = list(itertools.product(*[(p.min, p.max) for p in uncertain]))
        if len(corners) > MAX_CORNERS:
            rng = np.random.default_rng(0)
            corners = [corners[i] for i in sorted(rng.choice(len(corners), MAX_CORNERS, replace=False))]
        for values in corners:
            label = "corner " + ", ".join(f"{p.name} = {'min' if v == p.min else 'max'}"
                                          for p, v in zip(uncertain, values))
            plants.append((label, {p.name: v for p, v in zip(uncertain, values)}))
    radii = _radii(runs, [c for _, c in plants])
    cases = [LoopCase(label, changes, {name: radii[name][i] for name in radii})
             for i, (label, changes) in enumerate(plants)]
    margins = []
    if with_margins and cases[0].stable:
        for p in uncertain:
            margins.append(_margin(runs, p, cases))
    warnings = []
    unstable = [c for c in cases if not c.stable]
    if unstable:
        worst = max(unstable, key=lambda c: c.worst)
        where = max(worst.radius, key=worst.radius.get)
        what = "the nominal plant" if worst.label == "nominal" else f"declared plants ({len(unstable)} of {len(cases)})"
        warnings.append(f"the sampled loop (T = {period:g} s) is unstable on {what}: worst {worst.label}, rho "
                        f"{worst.worst:.3f} in scenario {where} (deviations grow by that factor per sample)")
    return Robustness(period, tuple(name for name, *_ in runs), tuple(cases), tuple(margins), tuple(warnings),
                      substeps, _poles(law))


def _poles(law):
    c = law.model.controller
    return dict(c.poles) if c is not None and c.poles is not None else None


def _margin(runs, p, cases) -> Margin:
    """The stable interval of parameter p (the others nominal): past each declared bound while the
    loop stays stable, then regula falsi (Illinois) on log rho of the scenario that is unstable at
    the outer end, each end confirmed on every scenario."""
    known = {c.parameters[p.name]: c.radius for c in cases if set(c.parameters) == {p.name}}
    known[p.value] = cases[0].radius
    half = (p.max - p.min) / 2
    reach_lo = p.value - MARGIN_REACH * half
    if p.value > 0 and reach_lo <= 0:
        reach_lo = p.value * 1e-3          # a positive parameter stays positive
    reach_hi = p.value + MARGIN_REACH * half
    tol = MARGIN_RESOLUTION * max(abs(p.value), half)

    def worst(value):
        if value not in known:
            known[value] = _radius(runs, {p.name: value})
        return known[value]

    ends = []
    for bound, reach in ((p.min, reach_lo), (p.max, reach_hi)):
        inside, probe, step = p.value, bound, bound - p.value
        while _is_stable(worst(probe)) and probe != reach:
            inside = probe
            step *= 2
            probe = reach if abs(step) >= abs(reach - p.value) else p.value + step
        if _is_stable(worst(probe)):
            ends.append(None)
            continue
        outside = probe
        while True:
            a = _crossing(runs, p, inside, outside, worst, tol)
            if _is_stable(worst(a)):     # every scenario at the end found
                break
            outside = a                  # another scenario is unstable there first: search below it
        ends.append(a)
    return Margin(p.name, p.value, (p.min, p.max), (ends[0], ends[1]), (reach_lo, reach_hi))


def _crossing(runs, p, inside: float, outside: float, worst, tol: float) -> float:
    """The last stable point, to `tol`, of the scenario that is worst at `outside`, between the stable
    `inside` and `outside`: regula falsi (Illinois) on its log rho."""
    critical = max(worst(outside), key=worst(outside).get)
    run = [r for r in runs if r[0] == critical]
    limit = math.log(1.0 + STABILITY_TOL)
    a, b = inside, outside
    fa, fb = math.log(worst(a)[critical]) - limit, math.log(worst(b)[critical]) - limit
    side = 0
    while abs(b - a) > tol:
        c = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
        lo, hi = min(a, b), max(a, b)
        c = min(max(c, lo + 0.05 * (hi - lo)), hi - 0.05 * (hi - lo))   # a step of at least 5 %
        fc = math.log(_radius(run, {p.name: c})[critical]) - limit
        if fc > 0:
            b, fb = c, fc
            if side == -1:
                fa /= 2
            side = -1
        else:
            a, fa = c, fc
            if side == 1:
                fb /= 2
            side = 1
    return a


def _is_stable(radius: Mapping[str, float]) -> bool:
    return max(radius.values()) <= 1.0 + STABILITY_TOL
