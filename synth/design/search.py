"""`synth design`: poles that keep the sampled loop stable on every declared plant, found once and recorded.

Where the model's poles are already stable on every declared plant (the nominal, each
uncertain parameter at its bounds, the corners of the box: `sim.sampled_loop`) and every
scenario, they are kept.  Otherwise poles are chosen for the worst case over the declared set:

1. the cases with the largest rho (up to CRITICAL pairs of plant and scenario) are the critical
   set; rho of a candidate on it is evaluated along the frozen nominal trajectories (a new
   linearization costs a C call per pair, no simulation); the given real poles and pairs are
   scaled by a grid of factors (GRID), and the candidate stable on the critical set (rho below
   RHO_SEARCH) with the smallest simulated worst case (below) is the start;
2. from there, Nelder-Mead over the pole family of `synth tune` (a real pole -a per odd order,
   pairs -b e^(+-jt)) minimizes the simulated worst case (max|e| relative to the given design's
   nominal run of that scenario, plus 10 x the saturated and 100 x the fallback fraction, 1000 if
   diverged) over the critical scenarios on the nominal and the critical plants, subject to
   rho < RHO_SEARCH on the critical set;
3. the poles are rounded to three significant digits and checked on every declared plant and
   scenario, with the scenarios run again at the new gains; a plant that is still unstable joins
   the critical set, each scenario's new worst plant the simulated set, and the search continues
   (at most ROUNDS times), else `synth design` refuses.

The search is numerical and its last bits follow the machine it runs on; that is why its result
is recorded (`design.record`) and never recomputed by a build.

Example:
    >>> from synth import analyze, derive_law, load_model
    >>> law = derive_law(analyze(load_model("tests/models/uncertain_double_integrator.yaml")))
    >>> design = robust_design(law)
    >>> design.changed, round(design.after.worst, 3)
    (False, 0.875)
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from synth.design.poles import decode_poles, encode_poles, gain_fields, pole_parameters, poles_of, round_poles
from synth.design.record import DesignRecord, RecordedCase
from synth.errors import BuildError
from synth.sim.sampled_loop import LoopCase, LoopRuns, declared_cases, declared_plants
from synth.symbolic.gains import coefficients_from_poles, sampled_loop_stable
from synth.symbolic.law import ControlLaw, gain_symbol

#: (plant, scenario) pairs the search watches
CRITICAL = 4
#: rho the search keeps the critical set below (the trajectories are frozen during the search)
RHO_SEARCH = 0.99
#: objective evaluations of one search round
MAX_EVALUATIONS = 30
#: search rounds (a round adds the plants the check still finds unstable)
ROUNDS = 3
#: feasible start candidates whose simulated cost is compared
START_RUNS = 6
#: factors the start of the search applies to the given real poles and, separately, to the pairs: a
#: slower real pole with faster pairs is where a sampled hydraulic loop finds its margin
GRID_REAL = (0.25, 0.35, 0.5, 0.7, 1.0)
GRID_PAIR = (0.25, 0.35, 0.5, 0.7, 1.0, 1.4, 2.0, 2.8)
#: angles (degrees from the negative real axis) the start also gives the pairs besides their own: a
#: sampled loop with a lagging actuator keeps its margin at fast, lightly damped pairs (the
#: hydraulic example's 45 degrees are unstable at twice the speed, 65-70 degrees are not)
GRID_ANGLE = (30.0, 55.0, 70.0)


@dataclass(frozen=True)
class RobustDesign:
    """What the design did to the poles and why, with the worst declared case before and after."""
    changed: bool
    given: Mapping[str, tuple[complex, ...]]
    poles: Mapping[str, tuple[complex, ...]]
    reason: str
    before: LoopCase
    after: LoopCase
    cases: tuple[LoopCase, ...]
    cost_before: float | None = None
    cost_after: float | None = None
    evaluations: int = 0

    def text(self) -> str:
        shown = "; ".join(f"{name}: {_poles_text(self.given[name])} -> {_poles_text(p)}"
                          for name, p in self.poles.items())
        return f"{shown} ({self.reason})" if self.changed else f"poles kept ({self.reason})"


def _label(changes) -> str:
    return ", ".join(f"{k} = {v:g}" for k, v in changes.items()) or "the nominal plant"


def _poles_text(poles) -> str:
    return "[" + ", ".join(f"{p.real:.4g}" if abs(p.imag) < 1e-12 else f"{p.real:.4g}{p.imag:+.4g}j"
                           for p in poles) + "]"


def robust_design(law: ControlLaw, progress=None) -> RobustDesign:
    """The poles to record for `law` (its model must give poles, a sample time and scenarios);
    raises BuildError where no poles keep every declared plant stable.  `progress` hears of every
    sampled-loop evaluation."""
    m = law.model
    ctl = m.controller
    if ctl is None or ctl.poles is None or not ctl.sample_time or not m.scenarios:
        raise BuildError("synth design needs poles and a sample time (controller.poles, controller.sample_time) "
                         "and scenarios to verify them on", **m.where("controller"))
    outputs = [(o.name, o.relative_degree) for o in law.analysis.outputs]
    given = {name: tuple(complex(p) for p in ctl.poles[name]) for name, _ in outputs}
    runs = LoopRuns(law, progress=progress)
    nominal_results = {r.scenario.name: r for r in runs.retrace()}
    cases = declared_cases(runs)
    before = max(cases, key=lambda c: c.worst)
    unstable = [c for c in cases if not c.stable]
    if not unstable:
        return RobustDesign(False, given, given, f"the sampled loop is stable on all {len(cases)} declared plants: "
                            f"worst rho {before.worst:.3f} ({before.label})", before, before, tuple(cases))
    search = _Search(runs, outputs, cases, nominal_results)
    cost_before = search.sweep(gain_fields(given))
    start = search.start(given)
    if start is None:
        pairs = ", ".join(f"{name} on {_label(changes)}" for name, changes in search.critical)
        raise BuildError(f"no poles near the given ones (their real poles scaled by {GRID_REAL[0]:g}..{GRID_REAL[-1]:g}, "
                         f"their pairs by {GRID_PAIR[0]:g}..{GRID_PAIR[-1]:g}) keep the sampled loop stable on the critical declared plants "
                         f"({pairs}; worst {before.label}, rho {before.worst:.3f}): where no pole helps, the estimator's "
                         "loop is the unstable one (less process noise on a disturbance slows the observer); else "
                         "narrow the ranges, shorten the sample time or estimate the parameters online",
                         **m.where("controller.poles"))
    z = start
    for _ in range(ROUNDS):
        z = search.minimize(z)
        poles = {name: round_poles(poles_of(v, r)) for (name, r), v in zip(outputs, search.split(z))}
        fields = gain_fields(poles)
        runs.retrace(fields)
        checked = declared_cases(runs)
        after = max(checked, key=lambda c: c.worst)
        cost_after = search.sweep(fields)       # every scenario on every declared plant
        if all(c.stable for c in checked):
            reason = (f"the sampled loop of the given poles was unstable on {len(unstable)} of {len(cases)} declared "
                      f"plants, worst {before.label} with rho {before.worst:.3f} in scenario "
                      f"{max(before.radius, key=before.radius.get)}; with these, the worst is rho {after.worst:.3f} "
                      f"({after.label}), and the simulated worst case over the declared plants (max|e| relative to the "
                      f"given design's nominal run, penalties added; the mean over the scenarios) went from "
                      f"{cost_before:.3g} to {cost_after:.3g}")
            return RobustDesign(True, given, poles, reason, before, after, tuple(checked), cost_before, cost_after,
                                search.evaluations)
        search.watch(checked)
    raise BuildError(f"no poles found that keep the sampled loop stable on every declared plant (still rho "
                     f"{after.worst:.3f} at {after.label} after {search.evaluations} evaluations): narrow the ranges, "
                     "shorten the sample time or estimate the parameters online", **m.where("controller.poles"))


def design_record(model, design: RobustDesign, version: str) -> DesignRecord:
    """What `synth design` writes for `design` of `model` (rho to 4 decimals, for reading)."""
    from pathlib import Path
    scenarios = tuple(design.cases[0].radius)
    cases = tuple(RecordedCase(c.label, dict(c.parameters),
                               {n: (round(v, 4) if np.isfinite(v) else None) for n, v in c.radius.items()}, c.verdict)
                  for c in design.cases)
    search = {}
    if design.changed:
        search = {"evaluations": design.evaluations, "simulated_cost_before": round(design.cost_before, 4),
                  "simulated_cost_after": round(design.cost_after, 4)}
    return DesignRecord(Path(model.source).name, model.digest, version, dict(design.given), dict(design.poles),
                        design.changed, design.reason, model.controller.sample_time, scenarios, cases, search)


class _Search:
    """The objective of the search: critical (scenario, plant) pairs, rho along the frozen
    trajectories, the simulated worst case from runs of the critical scenarios."""

    def __init__(self, runs: LoopRuns, outputs, cases, nominal_results):
        self.runs, self.outputs = runs, outputs
        self.scale = {name: max(r.metrics["max_abs_error"].values()) or 1.0 for name, r in nominal_results.items()}
        self.critical: list[tuple[str, dict]] = []
        self.evaluations = 0
        self.fields = [str(gain_symbol(name, j)) for name, r in outputs for j in range(r)]
        self.sizes = None
        self.simulated: list[tuple[str, dict]] = []
        self.watch(cases)

    def watch(self, cases) -> None:
        """Add the worst (scenario, plant) pairs of `cases` (each plant at most twice) to the critical set."""
        pairs = sorted(((rho / c.limit[name], name, c.parameters) for c in cases for name, rho in c.radius.items()),
                       key=lambda t: -t[0])
        added = 0
        for excess, name, changes in pairs:
            if added >= CRITICAL or excess <= 1.0 and added:
                break
            if (name, changes) in self.critical or sum(c == changes for _, c in self.critical) >= 2:
                continue
            self.critical.append((name, dict(changes)))
            added += 1
        self.limits = self.runs.limits()

    def sweep(self, fields) -> float:
        """The objective of these gains with every scenario on every declared plant; the worst plant of
        each scenario joins the set the search simulates."""
        worst = []
        for name, runner, *_ in self.runs.runs:
            costs = [(self._run_cost(runner, fields, changes), label, changes)
                     for label, changes in declared_plants(self.runs.law.model)]
            top = max(costs, key=lambda t: t[0])
            worst.append(top[0])
            for pair in ((name, {}), (name, top[2])):
                if pair not in self.simulated:
                    self.simulated.append(pair)
        return float(np.mean(worst))

    def _run_cost(self, runner, fields, changes) -> float:
        metrics = runner.run(controller=fields, plant=changes).metrics
        value = (max(metrics["max_abs_error"].values()) / self.scale[runner.scenario.name]
                 + 10 * metrics["saturated_fraction"] + 100 * metrics["fallback_fraction"] + 1000 * metrics["diverged"])
        return value if np.isfinite(value) else 1e6

    def split(self, z):
        out, k = [], 0
        for size, (_, r) in zip(self.sizes, self.outputs):
            out.append(decode_poles(z[k:k + size], r))
            k += size
        return out

    def rho(self, fields) -> float:
        """The largest rho over the critical set, relative to each scenario's stability limit."""
        found = self.runs.pair_radii(self.critical, fields)
        return max(rho / self.limits[name] for (name, _), rho in zip(self.critical, found))

    def cost(self, fields) -> float:
        """The mean over the scenarios of each one's simulated worst case over its part of the simulated
        set (the nominal plant and the declared plants that were its worst in a sweep)."""
        runners = {name: runner for name, runner, *_ in self.runs.runs}
        worst: dict[str, float] = {}
        for name, changes in self.simulated:
            worst[name] = max(worst.get(name, 0.0), self._run_cost(runners[name], fields, changes))
        return float(np.mean(list(worst.values())))

    def _fields_of(self, z):
        fields = {}
        for (name, r), values in zip(self.outputs, self.split(z)):
            coefficients = coefficients_from_poles(poles_of(values, r))
            if not sampled_loop_stable(coefficients, self.runs.period):
                return None
            fields.update({str(gain_symbol(name, j)): c for j, c in enumerate(coefficients)})
        return fields

    def objective(self, z) -> float:
        self.evaluations += 1
        fields = self._fields_of(z)
        if fields is None:
            return 1e6
        rho = self.rho(fields)
        if not rho < RHO_SEARCH:
            return 1e3 * (1.0 + min(rho, 10.0))
        return self.cost(fields)

    def start(self, given):
        """The best start: the given poles with their real poles and their pairs slowed or sped up
        (a grid of factors), the feasible candidate (rho below RHO_SEARCH on the critical set) with the
        smallest simulated worst case, encoded; None where no candidate is feasible."""
        values = [pole_parameters(given[name]) for name, _ in self.outputs]
        self.sizes = [len(encode_poles(v, r)) for v, (_, r) in zip(values, self.outputs)]
        feasible, tried = [], set()
        for angle in (None,) + GRID_ANGLE:
            for real in GRID_REAL:
                for pair in GRID_PAIR:
                    z = np.concatenate([encode_poles(_scaled(v, r, real, pair, angle), r)
                                        for v, (_, r) in zip(values, self.outputs)])
                    if tuple(z) not in tried:   # no real pole (an even order): the real factor changes nothing
                        tried.add(tuple(z))
                        fields = self._fields_of(z)
                        if fields is not None and self.rho(fields) < RHO_SEARCH:
                            feasible.append(z)
        if not feasible:
            return None
        # the fastest feasible candidates (largest pole magnitudes: the tracking they promise) are
        # the ones simulated
        fastest = sorted(feasible, key=lambda z: -sum(np.log(np.abs(poles_of(v, r))).sum()
                                                      for v, (_, r) in zip(self.split(z), self.outputs)))[:START_RUNS]
        costs = [self.objective(z) for z in fastest]
        return fastest[int(np.argmin(costs))]

    def minimize(self, z0):
        from scipy.optimize import minimize
        best = self.objective(z0)
        result = minimize(self.objective, z0, method="Nelder-Mead",
                          options={"maxfev": MAX_EVALUATIONS, "xatol": 1e-2, "fatol": 1e-3})
        return result.x if result.fun <= best else z0


def _scaled(values: list[float], r: int, real: float, pair: float, angle: float | None = None) -> list[float]:
    """The pole parameters with the real pole's magnitude and the pairs' magnitudes scaled, the pairs at
    `angle` degrees from the negative real axis (None: their own)."""
    out, k = [], 0
    if r % 2:
        out.append(values[0] * real)
        k = 1
    for b, t in zip(values[k::2], values[k + 1::2]):
        out += [b * pair, t if angle is None else math.radians(angle)]
    return out
