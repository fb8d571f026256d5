"""The true sampled loop: the closed loop as it runs, linearized along each scenario's trajectory.

One sample of the loop maps the plant's state x_k (and, on sensors, the estimator's own state:
the EKF's prediction z_k or the derivative filters) to the next one: the estimator's update, the
law on what it gives and the valve compensation compute u_k, the plant is integrated over the
sample with u_k held (classic RK4 with the substeps of `synth simulate`, the disturbance held at
its sample value), and the EKF predicts.  Its Jacobian J_k along the nominal closed-loop
trajectory of a scenario gives the growth of small deviations,

    rho = exp( lim 1/N log |J_N ... J_1 v| )      (the largest Lyapunov exponent, per sample),

computed by power iteration: the deviation v is carried sample by sample as the product J_k v
(forward-mode AD of CasADi, compiled with the system compiler with a driver that runs the whole
trajectory in one call), normalized after each, the logs summed.  Where the trajectory rests at
an equilibrium every J_k is the same and rho is its spectral radius (J from n such products);
along a tracking run it is the mean rate at which a deviation grows or dies out per sample,
reversals and force peaks included.  rho < 1: the loop pulls deviations
back; rho > 1: they grow (the loop is unstable on that plant).  The EKF's covariance is taken
from the nominal run (its gain is frozen along it); the reference prefilter acts outside the loop.

The plant differs from the controller's model only in its parameters: `robustness` runs the
nominal trajectory once per scenario and evaluates J along it for the nominal plant, each
uncertain parameter at its bounds, every corner of the declared box, and then searches, per
uncertain parameter with the others nominal, the interval over which the loop stays stable (its
margin), by bisection from the value to where rho reaches 1.  An input's declared lag and delay
(`inputs: U: {lag:, delay:}`) are part of the plant and of its box: the lag's output and the
delayed commands are states of the loop.  A scenario's acting plant limits and its `plant:
actuators` are not part of the linearization.  rho within MARGINAL_BAND of its limit
is reported as marginal: the band is far wider than what another machine's rounding moves rho
by, so no machine reports stable where another reports unstable.

Example:
    >>> from synth import analyze, derive_law, load_model
    >>> law = derive_law(analyze(load_model("tests/models/uncertain_double_integrator.yaml")))
    >>> r = robustness(law)
    >>> round(r.cases[0].worst, 4), round(r.margins[0].stable[1], 2)     # closed form: rho 0.8361, k < 4
    (0.8361, 3.99)
"""
from __future__ import annotations

import ctypes
import hashlib
import itertools
import math
import os
import tempfile
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Mapping

import casadi as ca
import numpy as np
import sympy

from synth.symbolic.interface import Interface
from synth.model.model import Uncertain, delay_name, lag_name, plant_of
from synth.emit.templating import render
from synth.sim.firmware import PendingLibrary
from synth.symbolic.casadi_bridge import Translator
from synth.symbolic.domain import _anchors, _scale
from synth.symbolic.law import ControlLaw, per_law

#: at rest (every sample's Jacobian the same) a loop with a spectral radius above 1 + STABILITY_TOL is
#: unstable; within the tolerance it is marginal (the cylinder's pressure level at rest: a continuum of
#: equilibria, eigenvalue exactly 1)
STABILITY_TOL = 1e-6
#: along a moving trajectory of N samples, rho is a finite-time rate: a deviation that grows less than
#: tenfold over the whole scenario (rho <= 10^(1/N)) shows no exponential growth.  An estimated
#: parameter's deviation decays like 1/k (information accumulates), not exponentially, so its rho
#: sits at 1 within that band
MARGINAL_GROWTH = 10.0
#: a rho this close to its limit (relative) is reported as marginal, neither stable nor unstable: far
#: above what rounding moves it by (another CPU, libm or BLAS changes a moving run's rho by about 1e-12
#: and a spectral radius at rest by about 1e-15), so noise never turns stable into unstable
MARGINAL_BAND = {"moving": 1e-5, "rest": 1e-9}
#: deviations are measured relative to each quantity's largest magnitude along the run, but at least
#: this fraction of its typical (declared) magnitude: a velocity that stays near 0 at rest (2e-5 m/s on
#: a pneumatic cylinder holding its position) would otherwise outweigh the others by its inverse, and
#: the finite-time growth would measure the transient amplification of those coordinates (81-fold over
#: 4 s there, rho 1.0013 where every frozen eigenvalue is below 0.9996), not the loop's
SCALE_FLOOR = 0.01
#: a typical magnitude above this (a range declared to 1e200) is not taken as one: 1 instead
TYPICAL_LIMIT = 1e15
#: a margin's end is found to this fraction of the parameter's value (or declared half-width)
MARGIN_RESOLUTION = 0.02
#: a margin is searched out to this many declared half-widths beyond the value
MARGIN_REACH = 8.0
#: samples within this fraction of the largest |g| of a jump surface g = 0 along a trajectory do not
#: count in rho (the cylinder: velocities below a quarter of the top speed, around each reversal):
#: there the friction's jump governs how deviations evolve, which no linearization represents
JUMP_BAND = 0.25
#: corners of the declared box, at most (beyond, a seeded sample of them)
MAX_CORNERS = 64
#: threads that evaluate (scenario, plant) pairs at once (each a C call that releases the GIL; the
#: result does not depend on their number)
THREADS = max(2, min(8, os.cpu_count() or 2))


@dataclass(frozen=True)
class LoopCase:
    """One plant: the parameter values that differ from the scenario's own, rho per scenario (of the
    loop the poles set: where the model has internal dynamics, on the quotient by their
    directions), the rho up to which each scenario counts as stable (`limit`) and the band around it
    that is marginal; `internal`: the growth rate of the internal dynamics per scenario (empty
    where the model has none)."""
    label: str
    parameters: Mapping[str, float]
    radius: Mapping[str, float]
    limit: Mapping[str, float] = field(default_factory=dict)
    band: Mapping[str, float] = field(default_factory=dict)
    internal: Mapping[str, float] = field(default_factory=dict)

    def internal_verdict_of(self, name: str) -> str:
        """"stable", "marginal" or "unstable" for the internal dynamics in one scenario, with the
        same limit and band as the loop's ("stable" where the model has none)."""
        if name not in self.internal:
            return "stable"
        rho, limit = self.internal[name], self.limit.get(name, 1.0 + STABILITY_TOL)
        band = self.band.get(name, MARGINAL_BAND["rest"]) * limit
        return "stable" if rho < limit - band else "unstable" if not rho <= limit + band else "marginal"

    @property
    def internal_growing(self) -> tuple[str, ...]:
        """The scenarios whose internal dynamics grow on this plant."""
        return tuple(n for n in self.internal if self.internal_verdict_of(n) == "unstable")

    @property
    def worst(self) -> float:
        return max(self.radius.values())

    @property
    def stable(self) -> bool:
        return all(rho <= self.limit.get(name, 1.0 + STABILITY_TOL) for name, rho in self.radius.items())

    def verdict_of(self, name: str) -> str:
        """"stable", "marginal" (within the band of the limit) or "unstable" for one scenario."""
        rho, limit = self.radius[name], self.limit.get(name, 1.0 + STABILITY_TOL)
        band = self.band.get(name, MARGINAL_BAND["rest"]) * limit
        return "stable" if rho < limit - band else "unstable" if not rho <= limit + band else "marginal"

    @property
    def verdict(self) -> str:
        """The worst verdict over the scenarios."""
        verdicts = {self.verdict_of(name) for name in self.radius}
        return next(v for v in ("unstable", "marginal", "stable") if v in verdicts or v == "stable")


@dataclass(frozen=True)
class Margin:
    """The interval of one uncertain parameter (the others nominal) over which the loop is stable;
    an end is None where the loop was still stable at the search limit (`reach`)."""
    parameter: str
    value: float
    declared: tuple[float, float]
    stable: tuple[float | None, float | None]
    reach: tuple[float, float]
    #: the least value the quantity can have (a lag's 0), where the search stopped at it
    floor: float | None = None

    @property
    def covered(self) -> bool:
        """Is the declared range inside the stable interval?"""
        lo, hi = self.stable
        return (lo is None or lo < self.declared[0]) and (hi is None or hi > self.declared[1])

    def text(self) -> str:
        lo, hi = self.stable
        left = (f"{self.floor:g}" if self.floor is not None else f"below {self.reach[0]:.4g}") if lo is None \
            else f"{lo:.4g}"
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
    #: those of `warnings` that the internal dynamics grow along the runs (where the model accepts
    #: them, the build's one line of `design.internal` says it)
    internal_warnings: tuple[str, ...] = field(default=())
    #: (scenario, why) of the scenarios whose nominal run fell back in most of its samples: their rho
    #: is the fallback's, not the law's (a build refuses them, analyze warns)
    fallen: tuple[tuple[str, str], ...] = field(default=())

    @property
    def nominal(self) -> LoopCase:
        return self.cases[0]

    @property
    def worst_declared(self) -> LoopCase:
        return max(self.cases, key=lambda c: c.worst)


def uncertain_parameters(model) -> list[Uncertain]:
    """The quantities of the plant (`plant_of(model)`) with a declared range: the parameters, then the
    inputs' lags and delays (`<input>.lag`, `<input>.delay`)."""
    model = plant_of(model)
    out = [Uncertain(p.name, p.value, p.min, p.max) for p in model.parameters if p.uncertain]
    out += [Uncertain(lag_name(u.name), u.lag.value, u.lag.min, u.lag.max, floor=0.0)
            for u in model.inputs if u.lag is not None and u.lag.uncertain]
    return out + [Uncertain(delay_name(u.name), u.delay.value, u.delay.min, u.delay.max, floor=0.0, discrete=True)
                  for u in model.inputs if u.delay is not None and u.delay.uncertain]

def _rk4_substep(plant, nx: int, nu: int, nd: int, n_dist: int, np_plant: int, h: float) -> ca.Function:
    """One RK4 substep of the plant with the command held and its directional derivative in one SX
    graph (the nominal stages are computed once and shared; a separate forward function would
    compute them again): (x, dx, u, du, d, p) -> (x_next, J (dx, du)); `nd` rows of d, of which
    the plant reads the first `n_dist`."""
    xs, us, ds, ps = (ca.SX.sym(n, k) for n, k in (("x", nx), ("u", nu), ("d", nd), ("p", np_plant)))
    d_in = ds[:n_dist] if n_dist else ca.SX(0, 1)
    k1 = plant(xs, us, d_in, ps)
    k2 = plant(xs + h / 2 * k1, us, d_in, ps)
    k3 = plant(xs + h / 2 * k2, us, d_in, ps)
    k4 = plant(xs + h * k3, us, d_in, ps)
    x_next = xs + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    dxs, dus = ca.SX.sym("dx", nx), ca.SX.sym("du", nu)
    return ca.Function("substep", [xs, dxs, us, dus, ds, ps],
                       [x_next, ca.jtimes(x_next, ca.vertcat(xs, us), ca.vertcat(dxs, dus))])


class _Loop:
    """One sample of the closed loop of a scenario (the plant RK4 over the sample with the command
    held, the law, the estimator) as CasADi MX, and its Jacobian-vector product J v compiled to C
    together with the drivers of `emit/plant/templates/loop_growth.c.j2`: the growth of a deviation along a
    whole trajectory is one C call, which releases the GIL, so plants run in parallel threads.
    The compiler starts when the loop is built and runs until the first evaluation."""

    def __init__(self, law: ControlLaw, runner, substeps: int):
        from synth.emit.casadi.function import plant_function
        m = law.model
        self.law, self.runner = law, runner
        nx, nu, nd = len(m.states), len(m.inputs), max(len(m.disturbances), 1)
        np_plant, np_ctrl = len(runner.plant.parameters), len(Interface.of(law).params)
        #: the inputs with a declared actuator lag: the plant receives each through a first-order
        #: lag acting inside the sample (as `synth simulate`'s plant: `simulate.lag_gains`), whose
        #: output is a state of the loop and whose per-substep gains (beta, gamma) follow the
        #: plant's parameters in its vector (`plant_vector`)
        self.lagged = [j for j, u in enumerate(m.inputs) if u.lag is not None]
        nlag = len(self.lagged)
        #: the inputs with a declared delay of up to D samples: the loop keeps their last D commands
        #: (states after the lags'), and the plant's vector, after the lags' gains, holds D + 1
        #: weights per input that pick the delayed one (one of them 1)
        self.delayed = [(j, u.delay.max) for j, u in enumerate(m.inputs) if u.delay is not None and u.delay.max > 0]
        nbuf = sum(d for _, d in self.delayed)
        period = runner.scenario.sample_time
        self.period, self.substeps = period, substeps
        substep = _rk4_substep(plant_function(runner.plant), nx, nu, nd, len(m.disturbances), np_plant,
                               period / substeps)
        X, D, PPL, PC = (ca.MX.sym(n, k) for n, k in (("x", nx), ("d", nd), ("pp", np_plant + 2 * nlag + nbuf + len(self.delayed)), ("pc", np_ctrl)))
        PPM = PPL[:np_plant] if np_plant else ca.MX(0, 1)
        self.sensors = runner.sensors is not None
        state, cmd, est_next, extra, gain, graph = self._controller(X, D, PPM, PC, np_ctrl)
        lag_at = state.shape[0]
        if nlag:
            LAG = ca.MX.sym("u_lag", nlag)
            state = ca.vertcat(state, LAG)
        buf_at = state.shape[0]
        if nbuf:
            BUF = ca.MX.sym("u_past", nbuf)
            state = ca.vertcat(state, BUF)
        self.size = state.shape[0]
        V = ca.MX.sym("v", self.size)
        # J v: the command's and the estimator's directional derivatives (forward mode through the law
        # and the estimator), then the plant over one sample with the command held, substep by substep
        dcmd = ca.jtimes(cmd, state, V)
        buf_next = []
        if nbuf:
            cmd, dcmd, buf_next = self._delayed_command(cmd, dcmd, BUF, V, PPL, buf_at, np_plant + 2 * nlag)
        xk, dxk = X, V[:nx]
        if nlag:
            # per substep, each lag's output a moves to c + (a - c) beta and the plant takes its mean
            # c + (a - c) gamma (the command c held); both linear, so is their derivative
            beta = [PPL[np_plant + 2 * i] for i in range(nlag)]
            gamma = [PPL[np_plant + 2 * i + 1] for i in range(nlag)]
            a = [LAG[i] for i in range(nlag)]
            da = [V[lag_at + i] for i in range(nlag)]
        for _ in range(substeps):
            u_in, du_in = cmd, dcmd
            if nlag:
                rows, drows = [cmd[j] for j in range(nu)], [dcmd[j] for j in range(nu)]
                for i, j in enumerate(self.lagged):
                    rows[j] = cmd[j] + (a[i] - cmd[j]) * gamma[i]
                    drows[j] = dcmd[j] + (da[i] - dcmd[j]) * gamma[i]
                    a[i] = cmd[j] + (a[i] - cmd[j]) * beta[i]
                    da[i] = dcmd[j] + (da[i] - dcmd[j]) * beta[i]
                u_in, du_in = ca.vertcat(*rows), ca.vertcat(*drows)
            xk, dxk = substep(xk, dxk, u_in, du_in, D, PPM)
        jv = dxk if est_next is None else ca.vertcat(dxk, ca.jtimes(est_next, state, V))
        if nlag:
            jv = ca.vertcat(jv, *da)
        if nbuf:
            jv = ca.vertcat(jv, *buf_next)
        self._compile(state, V, jv, extra, D, PPL, PC, nd, gain)
        self.surfaces, self.surface_parameters = _surfaces(law)
        #: the output's derivatives below the relative degree as functions of the plant's state:
        #: their Jacobian's kernel is the internal dynamics' directions (None: there are none)
        self.manifold = _manifold_jacobian(law)
        self._rows(graph, lag_at)

    def _controller(self, X, D, PPM, PC, np_ctrl):
        """The law on the states (full state) or the firmware step on the plant's readings: the loop's
        state so far, the command, the estimator's next state (None: none), the inputs that vary per
        sample, the EKF's frozen gain function (None: none) and the step's graph."""
        from synth.emit.casadi.function import StepGraph, control_function
        law, m = self.law, self.law.model
        REF = ca.MX.sym("ref", len(law.references))
        gain, graph = None, None
        if not self.sensors:
            DIST = ca.MX.sym("dist", max(len(law.disturbances), 1))
            cmd = control_function(law)(X, REF, DIST[:len(law.disturbances)] if law.disturbances else
                                        ca.MX(0, 1), PC)
            return X, cmd, None, [REF, DIST], None, None
        graph = StepGraph(law)
        n_est = graph.state_size
        EST = ca.MX.sym("est", n_est)
        meas = _measurement(graph.design, m, self.runner.plant, X, D, PPM)
        if graph.ekf is not None:
            # the EKF's gain and posterior covariance frozen along the run (a linearization holds
            # P, and with it K, at the run's values)
            nm = graph.ekf.nm
            K, PPOST = ca.MX.sym("K", n_est * nm), ca.MX.sym("Ppost", n_est * n_est)
            out = graph(EST, None, meas, REF, PC, frozen=(K, PPOST))
            extra = [REF, K, PPOST]
            Z, PF, PAR = ca.MX.sym("z", n_est), ca.MX.sym("P", n_est * n_est), ca.MX.sym("p", np_ctrl)
            gain = ca.Function("synth_gain", [Z, PF, PAR], list(graph.ekf.frozen_gain(Z, PF, PAR)))
            self.gain_sizes = (n_est, n_est * nm)
        else:
            out = graph(EST, None, meas, REF, PC)
            extra = [REF]
        return ca.vertcat(X, EST), out["u"], out["est_next"], extra, gain, graph

    def _delayed_command(self, cmd, dcmd, BUF, V, PPL, buf_at: int, k_w: int):
        """The command the plant gets: the weights' pick among this sample's and the D before, with
        its derivative, and the delay buffer's next derivative."""
        nu = cmd.shape[0]
        rows, drows, buf_next = [cmd[j] for j in range(nu)], [dcmd[j] for j in range(nu)], []
        k_buf = 0
        for j, dmax in self.delayed:
            past = [BUF[k_buf + i] for i in range(dmax)]
            dpast = [V[buf_at + k_buf + i] for i in range(dmax)]
            weights = [PPL[k_w + i] for i in range(dmax + 1)]
            rows[j] = weights[0] * cmd[j] + sum(w * b for w, b in zip(weights[1:], past))
            drows[j] = weights[0] * dcmd[j] + sum(w * b for w, b in zip(weights[1:], dpast))
            buf_next += [dcmd[j]] + dpast[:-1]
            k_buf, k_w = k_buf + dmax, k_w + dmax + 1
        return ca.vertcat(*rows), ca.vertcat(*drows), buf_next

    def _compile(self, state, V, jv, extra, D, PPL, PC, nd: int, gain) -> None:
        """The loop's J v and the drivers as C, its compilation started (`_library`)."""
        #: the inputs that change from sample to sample, stacked in one vector per sample
        self.sample_parts = [(e.name(), e.shape[0]) for e in extra] + [("d", nd)]
        SAMPLE = ca.MX.sym("sample", sum(k for _, k in self.sample_parts))
        parts = ca.vertsplit(SAMPLE, list(np.cumsum([0] + [k for _, k in self.sample_parts])))
        jvp = ca.Function("synth_loop_jvp", [state, V] + extra + [D, PPL, PC], [jv])
        loop = ca.Function("synth_loop", [state, V, SAMPLE, PPL, PC], [jvp(state, V, *parts, PPL, PC)])
        generator = ca.CodeGenerator("synth_loop.c", {"with_header": False})
        generator.add(loop)
        if gain is not None:
            generator.add(gain)
        self.source = generator.dump() + render("plant/loop_growth.c.j2", name="synth_loop",
                                                gain="synth_gain" if gain is not None else None)
        self.has_gain = gain is not None
        self.library = _library(self.source)

    def _rows(self, graph, lag_at: int) -> None:
        """What each row of the loop's state is: its typical magnitude, the copies of plant states,
        the estimated parameters."""
        m, nx = self.law.model, len(self.law.model.states)
        ekf = self.sensors and graph.ekf is not None
        #: each row's typical magnitude: a state's declared one, the EKF's scale of its own entries, an
        #: actuator's input span (1 where nothing is declared)
        self.typical = np.ones(self.size)
        self.typical[:nx] = [_scale(v, _anchors(m, v)) for v in m.states]
        if ekf:
            self.typical[nx:nx + graph.state_size] = graph.design.z_scale
        for i, j in enumerate(self.lagged):
            self.typical[lag_at + i] = _scale(m.inputs[j], ())
        # a declared range of 1e200 is no magnitude: deviations of that size would overflow the loop
        self.typical = np.where(np.isfinite(self.typical) & (self.typical <= TYPICAL_LIMIT), self.typical, 1.0)
        #: the rows of the loop state that copy a plant state (the EKF's estimate of it)
        self.copies = list(range(nx, 2 * nx)) if ekf else []
        #: (row of the loop state, index among the plant's parameters) of each estimated parameter
        self.estimated = []
        if ekf:
            names = [p.name for p in self.runner.plant.parameters]
            self.estimated = [(nx + i, names.index(name)) for name, i, _, _ in graph.design.parameters_estimated]

    def trajectory(self, result, plant_values: Mapping[str, float], controller_values) -> "_Trajectory":
        """What the loop is linearized along: a nominal run's states (and the estimator's state going
        into each sample), the inputs that vary per sample, and the controller's params."""
        runner = self.runner
        n = len(result.t)
        d = runner.dgrid[:n, 0, :]
        pc = np.ascontiguousarray(controller_values, dtype=float)
        away = self._away(result.x, plant_values)
        # the actuators' loop states going into sample k: each lag's output, each delayed input's last
        # D commands (0 before the first)
        past = [np.vstack([np.zeros((i, 1)), result.u[:n - i, j:j + 1]]) for j, dmax in self.delayed
                for i in range(1, dmax + 1)]
        actuator_in = np.hstack([result.u_lag[:, self.lagged]] + past)
        internal = self.internal_directions(result.x, runner.dist[:n], plant_values)
        if not self.sensors:
            dist = result.dist if result.dist.size else np.zeros((n, 1))
            return _Trajectory(np.hstack([result.x, actuator_in]), [result.ref, dist, d], pc, away, self, internal)
        sensors = runner.sensors
        states = result.step_state
        est_name = "z" if sensors.design.kind == "ekf" else "filt"
        est = sensors.member(states, est_name)
        # the estimator state going into sample k is what sample k - 1 left (the first: after _init)
        est_in = np.vstack([est[:1], est[:-1]])
        ref = sensors.member(states, "ref")
        if not self.has_gain:
            return _Trajectory(np.hstack([result.x, est_in, actuator_in]), [ref, d], pc, away, self, internal)
        cov = sensors.member(states, "P")
        cov_in = np.ascontiguousarray(np.vstack([cov[:1], cov[:-1]]))
        nz, nk = self.gain_sizes
        gain, p_post = np.zeros((n, nk)), np.zeros((n, nz * nz))
        z_in = np.ascontiguousarray(est_in)
        fn = self.library.function("synth_gain_batch")
        fn(n, nz, nk, len(pc), _p(z_in), _p(cov_in), _p(pc), _p(gain), _p(p_post))
        return _Trajectory(np.hstack([result.x, est_in, actuator_in]), [ref, gain, p_post, d], pc, away, self,
                           internal)

    def internal_directions(self, x: np.ndarray, signals: np.ndarray, plant_values: Mapping[str, float]):
        """Per sample, the directions of the internal dynamics in the loop state (n x size x m, actual
        units; None where the model has none): the plant's deviations that leave every output and its
        derivatives below the relative degree unchanged (the kernel of their Jacobian: the tangent of
        the tracking manifold), with the EKF's estimate of each state moving with it."""
        if self.manifold is None or not len(x):
            return None
        m = self.law.model
        n, nx = x.shape
        dim = nx - sum(self.law.analysis.relative_degrees)
        values = dict({p.name: p.value for p in m.parameters}, **plant_values)
        params = np.array([values[p.name] for p in m.parameters])
        rows = np.asarray(self.manifold.map(n)(x.T, signals.T.reshape(-1, n), params))   # (sum r) x (n nx)
        jac = np.moveaxis(rows.reshape(rows.shape[0], n, nx), 1, 0)                          # n x (sum r) x nx
        jac = np.nan_to_num(jac, nan=0.0, posinf=0.0, neginf=0.0)
        _, _, vt = np.linalg.svd(jac)
        kernel = np.transpose(vt[:, nx - dim:, :], (0, 2, 1))      # n x nx x dim
        out = np.zeros((n, self.size, dim))
        out[:, :nx] = kernel
        if self.copies:
            out[:, self.copies] = kernel
        return out

    def plant_vector(self, plant_values: Mapping[str, float], changes: Mapping[str, float]) -> np.ndarray:
        """The plant's vector of the loop's C: its parameters (`plant_values` with `changes`), then
        the per-substep gains of each declared lag (its value, or `<input>.lag` of `changes`), then
        each declared delay's one-hot pick (its value, or `<input>.delay`)."""
        from synth.sim.simulate import lag_gains
        m = self.law.model
        values = dict(plant_values, **changes)
        taus = {lag_name(u.name): values.get(lag_name(u.name), u.lag.value) for u in m.inputs if u.lag is not None}
        gains = lag_gains(m, taus, self.period / self.substeps)
        lags = [g for j in self.lagged for g in gains[2 * j:2 * j + 2]]
        picks = []
        for j, dmax in self.delayed:
            delay = int(round(values.get(delay_name(m.inputs[j].name), m.inputs[j].delay.value)))
            picks += [1.0 if i == delay else 0.0 for i in range(dmax + 1)]
        return np.array([values[p.name] for p in self.runner.plant.parameters] + lags + picks or [0.0])

    def _away(self, x: np.ndarray, plant_values: Mapping[str, float]) -> np.ndarray | None:
        """The samples away from the model's jumps in a state (None: every sample counts): where each
        switching surface g = 0 is farther than JUMP_BAND of the largest |g| along the trajectory."""
        if not self.surfaces:
            return None
        m = self.law.model
        values = dict({p.name: p.value for p in m.parameters}, **plant_values)
        args = [x[:, j] for j in range(len(m.states))] + [values[p.name] for p in self.surface_parameters]
        away = np.ones(len(x), dtype=bool)
        with np.errstate(all="ignore"):
            for fn in self.surfaces:
                g = np.abs(np.broadcast_to(np.asarray(fn(*args), dtype=float), (len(x),)))
                top = np.max(g[np.isfinite(g)], initial=0.0)
                away &= g > JUMP_BAND * top
        return away if away.any() else None


class _Trajectory:
    """A loop's linearization point along a run: per sample the loop state and the varying inputs
    (C-contiguous rows), the controller's params, the samples that count, the scale of each state
    (deviations are measured relative to each state's size along the run) and whether it rests."""

    def __init__(self, states: np.ndarray, varying: list[np.ndarray], pc: np.ndarray, away, loop: _Loop,
                 internal: np.ndarray | None = None):
        self.loop = loop
        self.states = np.ascontiguousarray(states, dtype=float)
        self.n = self.states.shape[0]
        self.samples = np.ascontiguousarray(np.hstack([np.asarray(v, dtype=float).reshape(self.n, -1)
                                                       for v in varying]))
        self.pc = pc
        self.away = away
        self.counted = np.ascontiguousarray(np.ones(self.n, dtype=np.uint8) if away is None
                                            else away.astype(np.uint8))
        held = {row for row, _ in loop.estimated}
        self.keep = [i for i in range(loop.size) if i not in held]
        size = np.max(np.abs(self.states[:, self.keep]), axis=0) if self.n else np.ones(len(self.keep))
        size = np.maximum(size, SCALE_FLOOR * loop.typical[self.keep])
        scale = np.ones(loop.size)
        scale[self.keep] = np.where(size > 0, size, 1.0)
        self.scale = np.ascontiguousarray(scale)
        self.held = np.ascontiguousarray([row for row, _ in loop.estimated], dtype=np.int64)
        self.at_rest = self.n > 0 and all(np.allclose(a, a[:1], rtol=1e-12, atol=0.0)
                                          for a in (self.states, self.samples))
        start = np.random.default_rng(0).standard_normal(len(self.keep))
        self.start = np.zeros(loop.size)
        self.start[self.keep] = start / np.linalg.norm(start)
        #: per sample an orthonormal basis (size x m, scaled coordinates) of the internal dynamics'
        #: directions; None where the model has none
        self.basis = None
        if internal is not None and internal.shape[2]:
            scaled = internal / self.scale[None, :, None]
            scaled[:, self.held] = 0.0
            q, _ = np.linalg.qr(scaled)
            self.basis = np.ascontiguousarray(q)

    def limit(self) -> float:
        """The rho up to which the loop counts as stable on this trajectory (see MARGINAL_GROWTH)."""
        n = self.n if self.away is None else int(np.sum(self.away))
        return 1.0 + STABILITY_TOL if self.at_rest else MARGINAL_GROWTH ** (1.0 / n)

    def band(self) -> float:
        return MARGINAL_BAND["rest" if self.at_rest else "moving"]

    def _held_values(self, pp: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray([pp[index] for _, index in self.loop.estimated], dtype=float)

    def rho(self, pp: np.ndarray, pc: np.ndarray | None = None, part: str = "loop") -> float:
        """The growth rate of a deviation per sample for the plant with parameters `pp` (and the
        controller's params `pc`): the spectral radius at rest, else the mean log growth per
        counted sample of a deviation carried from a fixed direction (the largest Lyapunov
        exponent along the run).  Where the model has internal dynamics, `part` "loop" is the
        growth on the quotient by their directions (the loop the poles set: the tracking error,
        the estimator, the actuators) and "internal" that of the internal dynamics alone; without
        them "internal" is 0."""
        pp = np.ascontiguousarray(pp, dtype=float)
        pc = self.pc if pc is None else np.ascontiguousarray(pc, dtype=float)
        if part == "internal" and self.basis is None:
            return 0.0
        if self.at_rest:
            return self._spectral_radius(pp, pc, part)
        v = self._start(part)
        total = ctypes.c_double(0.0)
        held_values = self._held_values(pp)
        nb, basis = (0, np.zeros(1)) if self.basis is None else (self.basis.shape[2], self.basis)
        status = self.loop.library.function("synth_loop_growth")(
            self.n, self.loop.size, self.samples.shape[1], _p(self.states), _p(self.samples), _p(pp), _p(pc),
            _p(self.scale), _p(self.counted), len(self.held), _p(self.held), _p(held_values), nb, _p(basis),
            1 if part == "loop" else 2, _p(v), ctypes.byref(total))
        if status == 2:
            raise RuntimeError("the sampled loop's C failed to evaluate")
        if status == 1:
            return math.inf
        return math.exp(total.value / int(np.sum(self.counted)))

    def _start(self, part: str) -> np.ndarray:
        """The deviation a growth starts from: the fixed direction, without (loop) or only along
        (internal) the first sample's internal directions."""
        v = self.start.copy()
        if self.basis is not None:
            q = self.basis[0]
            along = q @ (q.T @ v)
            v = along if part == "internal" else v - along
            if not np.linalg.norm(v) > 1e-12:
                v = q[:, 0].copy()
            v /= np.linalg.norm(v)
        return np.ascontiguousarray(v)

    def _spectral_radius(self, pp: np.ndarray, pc: np.ndarray, part: str) -> float:
        """At rest: the spectral radius of the one-sample Jacobian, on the quotient by the internal
        dynamics' directions (loop) or on them (internal)."""
        jac = self.jacobian(0, pp, pc)
        if not np.all(np.isfinite(jac)):
            return math.inf
        scaled = (jac * self.scale[None, :] / self.scale[:, None])[np.ix_(self.keep, self.keep)]
        if self.basis is not None:
            q = self.basis[0][self.keep]
            u, _, _ = np.linalg.svd(q, full_matrices=True)
            along, rest = u[:, :q.shape[1]], u[:, q.shape[1]:]
            on = along if part == "internal" else rest
            scaled = on.T @ scaled @ on
        if not scaled.size:
            return 0.0
        return float(np.max(np.abs(np.linalg.eigvals(scaled))))

    def jacobian(self, k: int, pp: np.ndarray, pc: np.ndarray | None = None) -> np.ndarray:
        """The loop's Jacobian over sample k (actual units; estimated parameters held at the plant's)."""
        pp = np.ascontiguousarray(pp, dtype=float)
        pc = self.pc if pc is None else np.ascontiguousarray(pc, dtype=float)
        size = self.loop.size
        jac = np.zeros((size, size))
        held_values = self._held_values(pp)
        status = self.loop.library.function("synth_loop_jacobian")(
            size, _p(self.states[k]), _p(self.samples[k]), _p(pp), _p(pc), len(self.held), _p(self.held),
            _p(held_values), _p(jac))
        if status:
            raise RuntimeError("the sampled loop's C failed to evaluate")
        return jac


def _manifold_jacobian(law: ControlLaw):
    """The Jacobian in the plant's state of the outputs and their derivatives below the relative
    degree, `(x, signals, p) -> d(y, ..., y^(r-1))/dx` (signals: the law's disturbance vector; p: the
    model's parameters), or None where the model has no internal dynamics."""
    an = law.analysis
    m = law.model
    if an.internal_dynamics_dim <= 0:
        return None
    from synth.emit.casadi.function import _arguments
    (x, sig, p), env = _arguments(("x", m.state_syms), ("sig", [s.sym for s in law.disturbances]),
                                ("p", [q.sym for q in m.parameters]))
    tr = Translator(env)
    tr.bind(list(an.definitions))
    phi = ca.vertcat(*[tr(e) for o in an.outputs for e in o.derivatives])
    return ca.Function("synth_manifold", [x, sig, p], [ca.jacobian(phi, x)])


@per_law(8)
def _surfaces(law: ControlLaw) -> tuple[list, tuple]:
    """The jump surfaces g(x, p) of the plant and of the controller's model (where it differs) as NumPy
    functions of the states and the parameters, and those parameters (the controller's model's,
    then the plant's own)."""
    from synth.model.model import inline_definitions
    from synth.symbolic.jumps import jump_surfaces
    m = law.model
    models = [m] if m.plant is None else [m, m.plant]
    parameters = tuple({p.name: p for model in models for p in model.parameters}.values())
    syms = [s.sym for s in m.states] + [p.sym for p in parameters]
    surfaces = []
    for model in models:
        inline = inline_definitions(model.definitions)
        surfaces += [g.xreplace(inline) for g in jump_surfaces(model)]
    unique = list(dict.fromkeys(surfaces))
    return [sympy.lambdify(syms, g, modules="numpy") for g in unique], parameters


def _p(array: np.ndarray) -> int:
    return array.ctypes.data


def _measurement(design, m, plant, X, D, PPL):
    """The plant's measurements without noise: the design's expressions on the plant's state,
    disturbances and parameters (a parameter of the controller's model only at its value)."""
    env = {s.sym: X[i] for i, s in enumerate(m.states)}
    env.update({d.sym: D[i] for i, d in enumerate(m.disturbances)})
    env.update({p.sym: ca.MX(p.value) for p in m.parameters})
    env.update({p.sym: PPL[i] for i, p in enumerate(plant.parameters)})
    tr = Translator(env)
    return ca.vertcat(*[tr(e) for e in design.meas_exprs])


class _Library:
    """A loop's C, compiled in the background (`-O2`: a design evaluates each loop thousands of times,
    -O2 runs a pneumatic cylinder's measured loop in 0.13 s where -O1 took 0.17 s, and costs a build
    of the hydraulic example 0.3 s) and loaded on first use; its functions typed for ctypes."""

    SIGNATURES = {
        "synth_loop_growth": [ctypes.c_long] * 3 + [ctypes.c_void_p] * 6 + [ctypes.c_long] + [ctypes.c_void_p] * 2
        + [ctypes.c_long, ctypes.c_void_p, ctypes.c_long] + [ctypes.c_void_p] * 2,
        "synth_loop_jacobian": [ctypes.c_long] + [ctypes.c_void_p] * 4 + [ctypes.c_long] + [ctypes.c_void_p] * 3,
        "synth_gain_batch": [ctypes.c_long] * 4 + [ctypes.c_void_p] * 5,
    }

    def __init__(self, source: str):
        self._dir = tempfile.TemporaryDirectory(prefix="synth-loop-")
        path = Path(self._dir.name) / "synth_loop.c"
        path.write_text(source, encoding="utf-8")
        self._pending = PendingLibrary(Path(self._dir.name), [path], "synth_loop", "the sampled loop",
                                       flags=("-O2",))
        self._functions: dict[str, ctypes._CFuncPtr] = {}
        self._lock = threading.Lock()

    def function(self, name: str):
        with self._lock:
            fn = self._functions.get(name)
            if fn is None:
                fn = getattr(self._pending.load(), name)
                fn.argtypes, fn.restype = self.SIGNATURES[name], ctypes.c_int
                self._functions[name] = fn
            return fn


_LIBRARIES: dict[str, _Library] = {}


def _library(source: str) -> _Library:
    """The compiled loop of this C text: one compile per content and process."""
    key = hashlib.sha256(source.encode()).hexdigest()
    if key not in _LIBRARIES:
        _LIBRARIES[key] = _Library(source)
    return _LIBRARIES[key]


class LoopRuns:
    """The scenarios of a law with their nominal closed-loop runs and linearized loops: rho of any
    plant (parameter changes) and any gains, along the trajectories of the runs (frozen: a change
    of gains moves the trajectory little; `retrace` runs them again).  Every scenario's runner and
    loop is built before any is run, so their C compiles at the same time."""

    def __init__(self, law: ControlLaw, controller: Mapping[str, float] | None = None,
                 substeps: int | None = None, progress=None):
        from synth.sim.simulate import SUBSTEPS, ScenarioRunner
        m = law.model
        self.law = law
        self.period = m.controller.sample_time
        self.substeps = substeps or SUBSTEPS
        self.progress = progress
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

    @property
    def internal(self) -> bool:
        """Does the model have internal dynamics (whose growth is judged apart from the loop's)?"""
        return self.law.analysis.internal_dynamics_dim > 0

    def retrace(self, controller: Mapping[str, float] | None = None) -> list:
        """Run the scenarios again with these controller fields (gains); returns the results."""
        from synth.sim.simulate import FALLBACK_LIMIT, FALLBACK_REASONS
        self.controller = dict(controller or {})
        results = []
        self.fallen = {}
        for run in self.runs:
            name, runner, loop, _ = run
            result = runner.run(controller=self.controller)
            run[3] = loop.trajectory(result, runner.plant_values, self._values(runner))
            results.append(result)
            if result.metrics["fallback_fraction"] > FALLBACK_LIMIT:
                why = ", ".join(f"{k} {v}" for k, v in result.metrics["status_counts"].items()
                                if k in FALLBACK_REASONS and v)
                self.fallen[name] = (f"the law fell back to the safe input in {100 * result.metrics['fallback_fraction']:.0f}% "
                                     f"of the samples of this scenario's nominal run ({why}): the sampled loop is "
                                     "verified along the law's run, and this run is not the law's, so no poles are "
                                     "verified on it (`synth simulate` shows the run)")
        return results

    def check_held(self) -> None:
        """Refuse (ScenarioError at the scenario) where the last runs fell back in most samples: a
        loop linearized along such a run is the fallback's, and its rho says nothing of the law."""
        from synth.errors import ScenarioError
        for name, message in self.fallen.items():
            raise ScenarioError(message, **self.law.model.where(f"scenarios.{name}"))

    def _values(self, runner, controller: Mapping[str, float] | None = None) -> np.ndarray:
        values = list(runner.field_values)
        for name, value in dict(self.controller, **(controller or {})).items():
            values[runner.fields.index(name)] = value
        return np.asarray(values, dtype=float)

    def limits(self) -> dict[str, float]:
        """Per scenario, the rho up to which its loop counts as stable."""
        return {name: traj.limit() for name, _, _, traj in self.runs}

    def bands(self) -> dict[str, float]:
        """Per scenario, the relative band around its limit where a rho is marginal."""
        return {name: traj.band() for name, _, _, traj in self.runs}

    def stable(self, radius: Mapping[str, float]) -> bool:
        limits = self.limits()
        return all(rho <= limits[name] for name, rho in radius.items())

    def radii(self, plants: list[Mapping[str, float]], controller: Mapping[str, float] | None = None,
              names=None, part: str = "loop") -> dict[str, list[float]]:
        """rho per scenario (all, or `names`) for each plant (parameter changes); `part` as in
        `pair_radii`."""
        pairs = [(name, changes) for name, *_ in self.runs if names is None or name in names for changes in plants]
        found = self.pair_radii(pairs, controller, part)
        out: dict[str, list[float]] = {}
        for (name, _), rho in zip(pairs, found):
            out.setdefault(name, []).append(rho)
        return out

    def pair_radii(self, pairs: list[tuple[str, Mapping[str, float]]],
                   controller: Mapping[str, float] | None = None, part: str = "loop") -> list[float]:
        """rho of each (scenario, plant changes) pair with these controller fields (of the loop the
        poles set, or with `part` "internal" of the internal dynamics: `_Trajectory.rho`); the pairs
        run in THREADS threads (the result does not depend on their number or order)."""
        by_name = {name: (runner, traj) for name, runner, _, traj in self.runs}
        tasks = []
        for name, changes in pairs:
            runner, traj = by_name[name]
            pc = self._values(runner, controller) if controller else None
            tasks.append((traj, traj.loop.plant_vector(runner.plant_values, changes), pc))
        if self.progress is not None and tasks:
            self.progress.expect(len(tasks))

        def evaluate(task):
            traj, pp, pc = task
            rho = float(traj.rho(pp, pc, part))
            if self.progress is not None:
                self.progress.advance()
            return rho
        if len(tasks) <= 1:
            return [evaluate(t) for t in tasks]
        with ThreadPoolExecutor(max_workers=THREADS) as pool:
            return list(pool.map(evaluate, tasks))


    def screen(self, candidates: list[Mapping[str, float]], pairs: list[tuple[str, Mapping[str, float]]],
               bound: float) -> list[tuple[float, int]]:
        """For each candidate (controller fields), its worst rho relative to its scenario's limit over
        `pairs`, evaluated in their order and stopped at the first above `bound` (then a lower bound
        of its worst), and how many pairs it passed (all of them: feasible).  The candidates run in
        THREADS threads, each pair after pair (the result does not depend on their number)."""
        by_name = {name: (runner, traj) for name, runner, _, traj in self.runs}
        limits = self.limits()
        vectors = [(name, by_name[name][1], by_name[name][1].loop.plant_vector(by_name[name][0].plant_values, c))
                   for name, c in pairs]

        def evaluate(candidate):
            worst, passed = 0.0, 0
            for name, traj, pp in vectors:
                worst = max(worst, float(traj.rho(pp, self._values(by_name[name][0], candidate))) / limits[name])
                if not worst < bound:
                    break
                passed += 1
            if self.progress is not None:
                self.progress.advance()
            return worst, passed
        if self.progress is not None and candidates:
            self.progress.expect(len(candidates))
        with ThreadPoolExecutor(max_workers=THREADS) as pool:
            return list(pool.map(evaluate, candidates))


def robustness(law: ControlLaw, controller: Mapping[str, float] | None = None, margins: bool = True,
               substeps: int | None = None, progress=None) -> Robustness | None:
    """The sampled-loop analysis of `law` (None without a sample time or scenarios).  `controller`
    overrides params fields (gains) of the controller, as `ScenarioRunner.run` takes them;
    `progress` (`synth.progress.Progress`) is told of every (scenario, plant) evaluated."""
    m = law.model
    if not (m.controller and m.controller.sample_time) or not m.scenarios:
        return None
    key = _content_key(law, controller, margins, substeps)
    if key not in _ANALYSED:
        _ANALYSED[key] = _robustness(law, controller, margins, substeps, progress)
    return _ANALYSED[key]


#: analyses done in this process, by the content of what they analysed (a test suite or an API user
#: that builds the same model again does not linearize it again)
_ANALYSED: dict[str, "Robustness"] = {}


def _content_key(law: ControlLaw, controller, margins: bool, substeps) -> str:
    """What a sampled-loop analysis depends on: the law's C (gains, parameters, estimator and its
    tuning), the model (plant, scenarios), the overrides."""
    from synth.emit.c.code import emit_c
    text = "".join(emit_c(law, "double").values())
    model = replace(law.model, source="", lines={})
    return hashlib.sha256(f"{text}\n{model!r}\n{sorted((controller or {}).items())}\n{margins}\n{substeps}"
                          .encode()).hexdigest()


def _robustness(law: ControlLaw, controller, margins: bool, substeps, progress) -> Robustness:
    m = law.model
    runs = LoopRuns(law, controller, substeps, progress)
    cases = declared_cases(runs)
    found = []
    searched = [p for p in uncertain_parameters(m) if not p.discrete]   # a delay's cases are its margin
    if margins and cases[0].stable and searched:
        # one search per parameter, each in its own thread (they share nothing but the loops, whose
        # C calls release the GIL): a search that refines one scenario leaves a core to another
        with ThreadPoolExecutor(max_workers=len(searched)) as pool:
            found = list(pool.map(lambda p: _margin(runs, p, cases), searched))
    warnings = []
    unstable = [c for c in cases if c.verdict == "unstable"]
    marginal = [c for c in cases if c.verdict == "marginal"]
    if unstable:
        worst = max(unstable, key=lambda c: c.worst)
        where = max(worst.radius, key=worst.radius.get)
        what = "the nominal plant" if worst.label == "nominal" else \
            f"declared plants ({len(unstable)} of {len(cases)})"
        warnings.append(f"the sampled loop (T = {runs.period:g} s) is unstable on {what}: worst {worst.label}, "
                        f"rho {worst.worst:.3f} in scenario {where} (deviations grow by that factor per sample)")
    if marginal:
        worst = max(marginal, key=lambda c: c.worst)
        where = max(worst.radius, key=worst.radius.get)
        warnings.append(f"the sampled loop (T = {runs.period:g} s) is marginal on {len(marginal)} of {len(cases)} "
                        f"declared plants (rho within {100 * MARGINAL_BAND['moving']:g} % of its limit: "
                        f"{worst.label}, rho {worst.worst:.6f} in scenario {where})")
    growing = [c for c in cases if c.internal_growing]
    internal = []
    if growing:
        worst = max(growing, key=lambda c: max(c.internal[n] for n in c.internal_growing))
        where = max(worst.internal_growing, key=worst.internal.get)
        zd = law.analysis.zero_dynamics
        coordinates = f" ({', '.join(zd.coordinates)})" if zd is not None and zd.coordinates else ""
        internal.append(f"the internal dynamics{coordinates} grow along the runs on {len(growing)} of {len(cases)} "
                        f"declared plants: worst {worst.label}, rho {worst.internal[where]:.4f} in scenario {where}; "
                        "they are what exact tracking of the outputs leaves to the plant (the zero dynamics): no "
                        "poles, sample time or observer tuning change them")
    notes = tuple(f"scenario {name}: its plant's acting limits and actuators are not part of the linearization"
                  for name, runner, *_ in runs.runs if runner.scenario.plant.limits or runner.scenario.plant.actuators)
    fallen = tuple(f"scenario {name}: {message}" for name, message in runs.fallen.items())
    return Robustness(runs.period, runs.names, tuple(cases), tuple(found), tuple(warnings + internal) + fallen,
                      runs.substeps, _poles(law), notes, tuple(internal), tuple(runs.fallen.items()))


def declared_plants(model) -> list[tuple[str, dict]]:
    """(label, parameter changes) of the plants the declared ranges allow: the nominal, each
    uncertain parameter at its bounds (a delay at every whole value of its range), and the corners
    of the box (a seeded sample of at most MAX_CORNERS of them)."""
    uncertain = uncertain_parameters(model)
    plants = [("nominal", {})]
    for p in uncertain:
        plants += [(f"{p.name} = {bound}", {p.name: getattr(p, bound)}) for bound in ("min", "max")]
        if p.discrete:     # a delay's every value between (rho need not be monotone in it)
            plants += [(f"{p.name} = {v}", {p.name: v}) for v in range(int(p.min) + 1, int(p.max))]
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


def declared_cases(runs: LoopRuns, controller: Mapping[str, float] | None = None,
                   internal: bool = True) -> list[LoopCase]:
    """rho of every declared plant on every scenario, and (unless `internal` is False: a search that
    judges the loop alone) of its internal dynamics where the model has them."""
    plants = declared_plants(runs.law.model)
    radii = runs.radii([c for _, c in plants], controller)
    internal = runs.radii([c for _, c in plants], controller, part="internal") if internal and runs.internal else {}
    limits, bands = runs.limits(), runs.bands()
    return [LoopCase(label, changes, {name: radii[name][i] for name in radii}, limits, bands,
                     {name: internal[name][i] for name in internal})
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
    if p.floor is not None:
        reach_lo = max(reach_lo, p.floor)  # a lag is never negative
    elif p.value > 0 and reach_lo <= 0:
        reach_lo = p.value * 1e-3          # a positive parameter stays positive
    reach_hi = p.value + MARGIN_REACH * half
    tol = MARGIN_RESOLUTION * max(abs(p.value), half)

    limits = runs.limits()

    def worst(value):
        """rho per scenario at `value`: the scenarios nearest their limit at the nearest known value
        first, THREADS at a time, until one is unstable (then the rest cannot make it stable)."""
        if value not in known:
            near = known[min(known, key=lambda v: abs(v - value))]
            order = sorted(runs.names, key=lambda n: -near.get(n, 0.0) / limits[n])
            found: dict[str, float] = {}
            for k in range(0, len(order), THREADS):
                chunk = order[k:k + THREADS]
                found.update(zip(chunk, runs.pair_radii([(n, {p.name: value}) for n in chunk])))
                if not runs.stable(found):
                    break
            known[value] = found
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
    return Margin(p.name, p.value, (p.min, p.max), (ends[0], ends[1]), (reach_lo, reach_hi),
                  p.floor if p.floor is not None and reach_lo == p.floor else None)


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




def _internal_data(r: Robustness) -> dict | None:
    """The internal dynamics' growth over the declared plants (None where the model has none): per
    scenario the worst plant's rho and its verdict, and the worst verdict."""
    if not r.cases or not r.cases[0].internal:
        return None
    worst = {n: max(r.cases, key=lambda c: c.internal[n]) for n in r.cases[0].internal}
    verdicts = {n: c.internal_verdict_of(n) for n, c in worst.items()}
    return {"worst": {n: _finite(c.internal[n]) for n, c in worst.items()},
            "worst_plant": {n: c.label for n, c in worst.items()}, "verdicts": verdicts,
            "verdict": next((v for v in ("unstable", "marginal") if v in verdicts.values()), "stable")}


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
                "one-sample Jacobian. Where the model has internal dynamics, rho is that of the loop the poles "
                "set (deviations along the tangent of the tracking manifold removed after every sample) and "
                "`internal` that of the internal dynamics alone (deviations along that tangent only). Stable "
                "where rho <= limit (1 + 1e-6 at rest, else a deviation growing at most tenfold over the "
                "scenario)",
        "cases": [{"label": c.label, "parameters": dict(c.parameters),
                   "radius": {n: _finite(v) for n, v in c.radius.items()}, "limit": dict(c.limit),
                   "worst": _finite(c.worst), "stable": c.stable, "verdict": c.verdict,
                   "verdicts": {n: c.verdict_of(n) for n in c.radius},
                   "internal": {n: _finite(v) for n, v in c.internal.items()},
                   "internal_verdicts": {n: c.internal_verdict_of(n) for n in c.internal}} for c in r.cases],
        "internal": _internal_data(r),
        "margins": [{"parameter": mg.parameter, "value": mg.value, "declared": list(mg.declared),
                     "stable": list(mg.stable), "searched": list(mg.reach), "covered": mg.covered,
                     "text": mg.text()} for mg in r.margins],
        "stable_on_declared": all(c.stable for c in r.cases),
        "verdict": next((v for v in ("unstable", "marginal") if any(c.verdict == v for c in r.cases)), "stable"),
        "marginal_band": dict(MARGINAL_BAND),
        "warnings": list(r.warnings),
        "notes": list(r.notes),
    }
