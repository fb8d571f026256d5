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
    >>> round(r.cases[0].worst, 4), round(r.margins[0].stable[1], 2)     # closed form: rho 0.8361, k < 4
    (0.8361, 3.99)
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
import sympy

from synth.emit.c_code import Interface
from synth.symbolic.casadi_bridge import Translator
from synth.symbolic.law import ControlLaw

#: at rest (every sample's Jacobian the same) a loop with a spectral radius above 1 + STABILITY_TOL is
#: unstable; within the tolerance it is marginal (the cylinder's pressure level at rest: a continuum of
#: equilibria, eigenvalue exactly 1)
STABILITY_TOL = 1e-6
#: along a moving trajectory of N samples, rho is a finite-time rate: a deviation that grows less than
#: tenfold over the whole scenario (rho <= 10^(1/N)) shows no exponential growth.  An estimated
#: parameter's deviation decays like 1/k (information accumulates), not exponentially, so its rho
#: sits at 1 within that band
MARGINAL_GROWTH = 10.0
#: a margin's end is found to this fraction of the parameter's value (or declared half-width)
MARGIN_RESOLUTION = 0.02
#: a margin is searched out to this many declared half-widths beyond the value
MARGIN_REACH = 8.0
#: samples within this fraction of the largest |g| of a jump surface g = 0 along a trajectory do not
#: count in rho (the cylinder: velocities below a quarter of the top speed, around each reversal):
#: there the friction's jump governs how deviations evolve, which no linearization represents
JUMP_BAND = 0.25
#: Jacobians multiplied together between two steps of the growth rate's power iteration
BLOCK = 8
#: corners of the declared box, at most (beyond, a seeded sample of them)
MAX_CORNERS = 64


@dataclass(frozen=True)
class LoopCase:
    """One plant: the parameter values that differ from the scenario's own, rho per scenario, and
    the rho up to which each scenario counts as stable (`limit`)."""
    label: str
    parameters: Mapping[str, float]
    radius: Mapping[str, float]
    limit: Mapping[str, float] = field(default_factory=dict)

    @property
    def worst(self) -> float:
        return max(self.radius.values())

    @property
    def stable(self) -> bool:
        return all(rho <= self.limit.get(name, 1.0 + STABILITY_TOL) for name, rho in self.radius.items())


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
            meas = _measurement(graph.design, m, X, D, PPL)
            if graph.ekf is not None:
                # the EKF's gain and posterior covariance frozen along the run (a linearization holds
                # P, and with it K, at the run's values)
                nm = graph.ekf.nm
                K, PPOST = ca.MX.sym("K", n_est * nm), ca.MX.sym("Ppost", n_est * n_est)
                out = graph(EST, None, meas, REF, PC, frozen=(K, PPOST))
                extra = [REF, K, PPOST]
                Z, PF, PAR = ca.MX.sym("z", n_est), ca.MX.sym("P", n_est * n_est), ca.MX.sym("p", np_ctrl)
                self.gain = ca.Function("synth_gain", [Z, PF, PAR], list(graph.ekf.frozen_gain(Z, PF, PAR)))
            else:
                out = graph(EST, None, meas, REF, PC)
                extra = [REF, ca.MX.sym("K", 0), ca.MX.sym("Ppost", 0)]
                self.gain = None
            state, cmd, est_next = ca.vertcat(X, EST), out["u"], out["est_next"]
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
        from synth.model.model import inline_definitions
        from synth.symbolic.jumps import jump_surfaces
        inline = inline_definitions(m.definitions)
        syms = [s.sym for s in m.states] + [p.sym for p in m.parameters]
        self.surfaces = [sympy.lambdify(syms, g.xreplace(inline), modules="numpy") for g in jump_surfaces(m)]
        self.away = None
        #: (row of the loop state, index among the plant's parameters) of each estimated parameter
        self.estimated = []
        if self.sensors and graph.ekf is not None:
            names = [p.name for p in m.parameters]
            self.estimated = [(nx + i, names.index(name)) for name, i, _, _ in graph.design.parameters_estimated]
        self.size = state.shape[0]
        self.function = _compiled(ca.Function("synth_loop", self.inputs, [jac]))
        self._maps: dict[int, ca.Function] = {}

    def trajectory(self, result, plant_values: Mapping[str, float], controller_values) -> list[np.ndarray]:
        """The mapped inputs along a nominal run: states, the law's inputs, disturbance, parameters."""
        m, runner = self.law.model, self.runner
        n = len(result.t)
        d = runner.dgrid[:n, 0, :]
        pp = np.tile(np.array([plant_values[p.name] for p in m.parameters] or [0.0])[:, None], (1, n))
        pc = np.tile(np.asarray(controller_values, dtype=float)[:, None], (1, n))
        self.away = self._away(result.x, plant_values)
        if not self.sensors:
            dist = result.dist if result.dist.size else np.zeros((n, 1))
            return [result.x.T, result.ref.T, dist.T, d.T, pp, pc]
        sensors = runner.sensors
        states = result.step_state
        est_name = "z" if sensors.design.kind == "ekf" else "filt"
        est = sensors.member(states, est_name)
        # the estimator state going into sample k is what sample k - 1 left (the first: after _init)
        est_in = np.vstack([est[:1], est[:-1]])
        if self.gain is not None:
            cov = sensors.member(states, "P")
            cov_in = np.vstack([cov[:1], cov[:-1]])
            gain, p_post = (v.full() for v in self.gain.map(n)(est_in.T, cov_in.T, pc))
        else:
            gain, p_post = np.zeros((0, n)), np.zeros((0, n))
        ref = sensors.member(states, "ref")
        return [np.vstack([result.x.T, est_in.T]), ref.T, gain, p_post, d.T, pp, pc]

    def _away(self, x: np.ndarray, plant_values: Mapping[str, float]) -> np.ndarray | None:
        """The samples away from the model's jumps in a state (None: every sample counts): where each
        switching surface g = 0 is farther than JUMP_BAND of the largest |g| along the trajectory."""
        if not self.surfaces:
            return None
        m = self.law.model
        args = [x[:, j] for j in range(len(m.states))] + [plant_values[p.name] for p in m.parameters]
        away = np.ones(len(x), dtype=bool)
        with np.errstate(all="ignore"):
            for fn in self.surfaces:
                g = np.abs(np.broadcast_to(np.asarray(fn(*args), dtype=float), (len(x),)))
                top = np.max(g[np.isfinite(g)], initial=0.0)
                away &= g > JUMP_BAND * top
        return away if away.any() else None

    def radii(self, args: list[np.ndarray], plants: list[np.ndarray]) -> list[float]:
        """rho along the trajectory for each plant parameter vector in `plants` (one mapped call)."""
        return list(_growth(self.jacobians(args, plants), self.away))

    def jacobians(self, args: list[np.ndarray], plants: list[np.ndarray]) -> np.ndarray:
        """The loop's Jacobians [plant, sample, row, col] along the trajectory, in coordinates scaled by
        each state's size along it.  An estimated parameter is taken at the plant's value in the
        estimator too, and held there: the loop is linearized as it runs once the EKF has found it
        (the adaptation itself is slow, its deviation decays like 1/k, and the start-up is the
        simulations' part)."""
        n, k = args[0].shape[1], self.size
        batch = [np.tile(a, (1, len(plants))) for a in args]
        batch[-2] = np.hstack([np.tile(pp[:, None], (1, n)) for pp in plants])
        for row, index in self.estimated:
            batch[0][row] = np.repeat([pp[index] for pp in plants], n)
        jac = self._mapped(n * len(plants))(*batch).full()
        jac = jac.reshape(k, len(plants), n, k).transpose(1, 2, 0, 3)      # [plant, sample, row, col]
        if self.estimated:
            keep = [i for i in range(k) if i not in {row for row, _ in self.estimated}]
            jac = jac[:, :, keep][:, :, :, keep]
        else:
            keep = list(range(k))
        # deviations are measured relative to each state's size along the trajectory
        size = np.max(np.abs(args[0][keep]), axis=1)
        size = np.where(size > 0, size, 1.0)
        return jac * size[None, None, None, :] / size[None, None, :, None]

    def limit(self, args: list[np.ndarray]) -> float:
        """The rho up to which the loop counts as stable on this trajectory (see MARGINAL_GROWTH)."""
        n = args[0].shape[1] if self.away is None else int(np.sum(self.away))
        at_rest = all(np.allclose(a, a[:, :1], rtol=1e-12, atol=0.0) for a in args)
        return 1.0 + STABILITY_TOL if at_rest else MARGINAL_GROWTH ** (1.0 / n)

    def _mapped(self, count: int) -> ca.Function:
        fn = self._maps.get(count)
        if fn is None:
            fn = self._maps[count] = self.function.map(count, "thread", 2)
        return fn


def _growth(jac: np.ndarray, away: np.ndarray | None = None) -> np.ndarray:
    """rho of sequences of Jacobians [plant, sample, row, col]: the spectral radius where a sequence
    is all the same matrix (at rest), else the mean log growth of a deviation per sample (power
    iteration from a fixed direction), counted over the samples `away` from the model's jumps (the
    deviation is carried through the others).  Runs of samples on the same side of that mask are
    multiplied in blocks of BLOCK first (batched), so the iteration steps once per block."""
    plants, n, k = jac.shape[0], jac.shape[1], jac.shape[2]
    out = np.empty(plants)
    mask = np.ones(n, dtype=bool) if away is None else away
    with np.errstate(all="ignore"):
        finite = np.all(np.isfinite(jac), axis=(1, 2, 3))
        blocks, counted = [], []
        edges = np.flatnonzero(np.diff(mask.astype(np.int8))) + 1
        for a, b in zip(np.r_[0, edges], np.r_[edges, n]):
            for c in range(a, b, BLOCK):
                blocks.append(_product(jac[:, c:min(c + BLOCK, b)]))
                counted.append(bool(mask[a]))
        v = np.tile(np.random.default_rng(0).standard_normal(k), (plants, 1))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        total = np.zeros(plants)
        for block, count in zip(blocks, counted):
            v = np.einsum("pij,pj->pi", block, v)
            norm = np.linalg.norm(v, axis=1)
            if count:
                total += np.log(np.maximum(norm, 1e-300))
            v /= np.where(norm > 0, norm, 1.0)[:, None]
    samples = int(np.sum(mask))
    for p in range(plants):
        if not finite[p]:
            out[p] = math.inf
        elif np.allclose(jac[p], jac[p, :1], rtol=1e-12, atol=0.0):
            # at rest: every sample's Jacobian is the same, and rho is its spectral radius
            out[p] = float(np.max(np.abs(np.linalg.eigvals(jac[p, 0]))))
        else:
            out[p] = math.exp(total[p] / samples)
    return out


def _product(jac: np.ndarray) -> np.ndarray:
    """J_m ... J_1 of [plant, m, row, col] (later samples on the left), by a batched tree of products."""
    while jac.shape[1] > 1:
        if jac.shape[1] % 2:
            tail = jac[:, -1:]
            jac = jac[:, :-1]
        else:
            tail = None
        jac = np.matmul(jac[:, 1::2], jac[:, 0::2])
        if tail is not None:
            jac = np.concatenate([jac, tail], axis=1) if jac.shape[1] else tail
            if jac.shape[1] > 1:      # the lone last sample multiplies the product of the others
                jac = np.concatenate([jac[:, :-2], np.matmul(jac[:, -1:], jac[:, -2:-1])], axis=1)
    return jac[:, 0]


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
            _LIBRARIES[key] = ca.external(function.name(), str(lib))   # loaded: the file may go
        return _LIBRARIES[key]


class LoopRuns:
    """The scenarios of a law with their nominal closed-loop runs and loop Jacobians: rho of any
    plant (parameter changes) and any gains, along the trajectories of the runs (frozen: a change
    of gains moves the trajectory little; `retrace` runs them again)."""

    def __init__(self, law: ControlLaw, controller: Mapping[str, float] | None = None,
                 substeps: int | None = None):
        from synth.sim.simulate import SUBSTEPS, ScenarioRunner
        m = law.model
        self.law = law
        self.period = m.controller.sample_time
        self.substeps = substeps or SUBSTEPS
        self.runs = []
        seen = []
        for sc in m.scenarios:
            key = replace(sc, name="")
            if key in seen:        # the same loop under another name
                continue
            seen.append(key)
            runner = ScenarioRunner(m, sc.name, law, self.substeps)
            self.runs.append([sc.name, runner, _Loop(runner.law, runner, self.substeps), None])
        self.retrace(controller)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(r[0] for r in self.runs)

    def retrace(self, controller: Mapping[str, float] | None = None) -> list:
        """Run the scenarios again with these controller fields (gains); returns the results."""
        self.controller = dict(controller or {})
        results = []
        for run in self.runs:
            _, runner, loop, _ = run
            result = runner.run(controller=self.controller)
            run[3] = loop.trajectory(result, runner.plant_values, self._values(runner))
            results.append(result)
        return results

    def _values(self, runner, controller: Mapping[str, float] | None = None) -> np.ndarray:
        values = list(runner.field_values)
        for name, value in dict(self.controller, **(controller or {})).items():
            values[runner.fields.index(name)] = value
        return np.asarray(values, dtype=float)

    def limits(self) -> dict[str, float]:
        """Per scenario, the rho up to which its loop counts as stable."""
        return {name: loop.limit(args) for name, _, loop, args in self.runs}

    def stable(self, radius: Mapping[str, float]) -> bool:
        limits = self.limits()
        return all(rho <= limits[name] for name, rho in radius.items())

    def radii(self, plants: list[Mapping[str, float]], controller: Mapping[str, float] | None = None,
              names=None) -> dict[str, list[float]]:
        """rho per scenario (all, or `names`) for each plant, all plants of a scenario in one call."""
        out = {}
        for name, runner, loop, args in self.runs:
            if names is not None and name not in names:
                continue
            if controller:
                args = list(args)
                args[-1] = np.tile(self._values(runner, controller)[:, None], (1, args[0].shape[1]))
            vectors = [np.array([dict(runner.plant_values, **c)[p.name] for p in runner.model.parameters] or [0.0])
                       for c in plants]
            out[name] = [float(v) for v in loop.radii(args, vectors)]
        return out


    def gain_model(self, pairs: list[tuple[str, Mapping[str, float]]], fields: list[str]) -> "GainModel":
        """rho of (scenario, plant changes) pairs as a function of the `fields` (gains), along the
        frozen trajectories: the loop's Jacobian is affine in the gains there (they enter the law's
        w linearly), so it is taken at the present gains and once per gain moved by a small step."""
        base = dict(self.controller)
        terms = []
        by_name = {name: (runner, loop, args) for name, runner, loop, args in self.runs}
        limits = self.limits()
        for name, changes in pairs:
            runner, loop, args = by_name[name]
            plant = [np.array([dict(runner.plant_values, **changes)[p.name] for p in runner.model.parameters] or [0.0])]
            values = self._values(runner)
            at = {f: values[runner.fields.index(f)] for f in fields}
            j0 = loop.jacobians(args, plant)[0]
            slopes = []
            for f in fields:
                step = 1e-3 * max(abs(at[f]), 1e-6)
                moved = list(args)
                moved[-1] = np.tile(self._values(runner, dict(base, **{f: at[f] + step}))[:, None],
                                    (1, args[0].shape[1]))
                slopes.append((loop.jacobians(moved, plant)[0] - j0) / step)
            terms.append((j0, slopes, at, loop.away, limits[name]))
        return GainModel(fields, terms)


class GainModel:
    """rho (relative to each scenario's stability limit) of a set of (scenario, plant) pairs for any
    gains: J(c) = J(c0) + sum_j (c_j - c0_j) dJ/dc_j along the frozen trajectories."""

    def __init__(self, fields: list[str], terms):
        self.fields, self.terms = fields, terms

    def worst(self, gains: Mapping[str, float]) -> float:
        out = 0.0
        for j0, slopes, at, away, limit in self.terms:
            jac = j0 + sum((gains[f] - at[f]) * d for f, d in zip(self.fields, slopes))
            out = max(out, float(_growth(jac[None], away)[0]) / limit)
        return out


def robustness(law: ControlLaw, controller: Mapping[str, float] | None = None, margins: bool = True,
               substeps: int | None = None) -> Robustness | None:
    """The sampled-loop analysis of `law` (None without a sample time or scenarios).  `controller`
    overrides params fields (gains) of the controller, as `ScenarioRunner.run` takes them."""
    m = law.model
    if not (m.controller and m.controller.sample_time) or not m.scenarios:
        return None
    runs = LoopRuns(law, controller, substeps)
    cases = declared_cases(runs)
    found = [_margin(runs, p, cases) for p in uncertain_parameters(m)] if margins and cases[0].stable else []
    warnings = []
    unstable = [c for c in cases if not c.stable]
    if unstable:
        worst = max(unstable, key=lambda c: c.worst)
        where = max(worst.radius, key=worst.radius.get)
        what = "the nominal plant" if worst.label == "nominal" else \
            f"declared plants ({len(unstable)} of {len(cases)})"
        warnings.append(f"the sampled loop (T = {runs.period:g} s) is unstable on {what}: worst {worst.label}, "
                        f"rho {worst.worst:.3f} in scenario {where} (deviations grow by that factor per sample)")
    notes = tuple(f"scenario {name}: its plant's acting limits and actuators are not part of the linearization"
                  for name, runner, *_ in runs.runs if runner.scenario.plant.limits or runner.scenario.plant.actuators)
    return Robustness(runs.period, runs.names, tuple(cases), tuple(found), tuple(warnings), runs.substeps,
                      _poles(law), notes)


def declared_plants(model) -> list[tuple[str, dict]]:
    """(label, parameter changes) of the plants the declared ranges allow: the nominal, each
    uncertain parameter at its bounds, and the corners of the box (a seeded sample of at most
    MAX_CORNERS of them)."""
    uncertain = uncertain_parameters(model)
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
    return plants


def declared_cases(runs: LoopRuns, controller: Mapping[str, float] | None = None) -> list[LoopCase]:
    """rho of every declared plant on every scenario."""
    plants = declared_plants(runs.law.model)
    radii = runs.radii([c for _, c in plants], controller)
    limits = runs.limits()
    return [LoopCase(label, changes, {name: radii[name][i] for name in radii}, limits)
            for i, (label, changes) in enumerate(plants)]


def _radius(runs: LoopRuns, changes: Mapping[str, float], names=None) -> dict[str, float]:
    """rho per scenario for the plant with `changes` to its parameters."""
    return {name: r[0] for name, r in runs.radii([changes], names=names).items()}


def _poles(law):
    c = law.model.controller
    return dict(c.poles) if c is not None and c.poles is not None else None


def _margin(runs: LoopRuns, p, cases) -> Margin:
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
        while runs.stable(worst(probe)) and probe != reach:
            inside = probe
            step *= 2
            probe = reach if abs(step) >= abs(reach - p.value) else p.value + step
        if runs.stable(worst(probe)):
            ends.append(None)
            continue
        outside = probe
        while True:
            a = _crossing(runs, p, inside, outside, worst, tol)
            if runs.stable(worst(a)):     # every scenario at the end found
                break
            outside = a                  # another scenario is unstable there first: search below it
        ends.append(a)
    return Margin(p.name, p.value, (p.min, p.max), (ends[0], ends[1]), (reach_lo, reach_hi))


def _crossing(runs: LoopRuns, p, inside: float, outside: float, worst, tol: float) -> float:
    """The last stable point, to `tol`, of the scenario that is worst at `outside`, between the stable
    `inside` and `outside`: regula falsi (Illinois) on its log rho."""
    limits = runs.limits()
    critical = max(worst(outside), key=lambda name: worst(outside)[name] / limits[name])
    limit = math.log(limits[critical])
    a, b = inside, outside
    fa, fb = math.log(worst(a)[critical]) - limit, math.log(worst(b)[critical]) - limit
    side = 0
    while abs(b - a) > tol:
        c = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
        lo, hi = min(a, b), max(a, b)
        c = min(max(c, lo + 0.05 * (hi - lo)), hi - 0.05 * (hi - lo))   # a step of at least 5 %
        fc = math.log(_radius(runs, {p.name: c}, names={critical})[critical]) - limit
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




def _finite(v):
    """A number for JSON: None where it is not finite (a loop that overflowed)."""
    return float(v) if v is not None and math.isfinite(v) else None


def robustness_data(r: Robustness) -> dict:
    """The analysis as JSON-ready data (`synth analyze --json`'s `robustness`); a rho that overflowed
    is null."""
    return {
        "sample_time": r.sample_time,
        "substeps": r.substeps,
        "scenarios": list(r.scenarios),
        "poles": None if r.poles is None else {o: [[p.real, p.imag] for p in ps] for o, ps in r.poles.items()},
        "what": "rho: the growth of small deviations per sample of the closed loop as it runs (plant RK4 over "
                "the sample with the input held, the law, the estimator), along each scenario's nominal run, "
                "samples near a jump of the model in a state not counted; at rest the spectral radius of the "
                "one-sample Jacobian. Stable where rho <= limit (1 + 1e-6 at rest, else a deviation growing at "
                "most tenfold over the scenario)",
        "cases": [{"label": c.label, "parameters": dict(c.parameters),
                   "radius": {n: _finite(v) for n, v in c.radius.items()}, "limit": dict(c.limit),
                   "worst": _finite(c.worst), "stable": c.stable} for c in r.cases],
        "margins": [{"parameter": mg.parameter, "value": mg.value, "declared": list(mg.declared),
                     "stable": list(mg.stable), "searched": list(mg.reach), "covered": mg.covered,
                     "text": mg.text()} for mg in r.margins],
        "stable_on_declared": all(c.stable for c in r.cases),
        "warnings": list(r.warnings),
        "notes": list(r.notes),
    }
