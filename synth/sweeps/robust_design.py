"""Robust gains by default: the poles a build ships keep the sampled loop stable on every declared plant.

Where the model declares uncertain parameters (min/max), gives poles, a sample time and
scenarios, `robust_design` checks the model's poles with the sampled-loop analysis
(`sim/sampled_loop`) on every declared plant (the nominal, each bound, the corners of the box)
and every scenario.  Stable on all of them: the poles are kept.  Otherwise poles are chosen for
the worst case over the declared set:

1. the cases with the largest rho (up to CRITICAL pairs of plant and scenario) are the critical
   set; along the frozen nominal trajectories their loop Jacobians are affine in the gains, so rho
   of any candidate costs no new linearization; the given real poles and pairs are scaled by a
   grid of factors (GRID), and the candidate stable on the critical set (rho below RHO_SEARCH)
   with the smallest simulated worst case (below) is the start;
2. from there, Nelder-Mead over the pole family of `synth tune` (a real pole -a per odd order,
   pairs -b e^(+-jt)) minimizes the simulated worst case of `synth tune` (max|e| relative to the
   given design's nominal run of that scenario, plus 10 x the saturated and 100 x the fallback
   fraction, 1000 if diverged) over the critical scenarios on the nominal and the critical plants,
   subject to rho < RHO_SEARCH on the critical set;
3. the poles are rounded to three significant digits and checked on every declared plant and
   scenario, with the scenarios run again at the new gains; a plant that is still unstable joins
   the critical set and the search continues (at most ROUNDS times), else the build refuses.

The report says what changed and why.

Example:
    >>> from synth import analyze, derive_law, load_model
    >>> law = derive_law(analyze(load_model("tests/models/uncertain_double_integrator.yaml")))
    >>> design = robust_design(law)
    >>> design.changed, round(design.after.worst, 3)
    (False, 0.875)
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Mapping

import numpy as np

from synth.errors import BuildError
from synth.sim.sampled_loop import LoopCase, LoopRuns, declared_cases, uncertain_parameters
from synth.sweeps.tune import decode_poles, encode_poles, pole_parameters, poles_of
from synth.symbolic.gains import coefficients_from_poles, sampled_eigenvalue_magnitudes
from synth.symbolic.law import ControlLaw, gain_symbol

#: (plant, scenario) pairs the search watches
CRITICAL = 4
#: rho the search keeps the critical set below (the trajectories are frozen during the search)
RHO_SEARCH = 0.99
#: objective evaluations of one search round
MAX_EVALUATIONS = 30
#: search rounds (a round adds the plants the check still finds unstable)
ROUNDS = 3


@dataclass(frozen=True)
class RobustDesign:
    """What the build did to the poles and why, with the worst declared case before and after."""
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


def with_poles(law: ControlLaw, poles: Mapping[str, tuple[complex, ...]]) -> ControlLaw:
    """The law with these poles: its gain values, the analysis' gains and the model's controller."""
    a = law.analysis
    names = [o.name for o in a.outputs]
    coefficients = tuple(coefficients_from_poles(poles[n]) for n in names)
    period = a.gains.sample_time
    sampled = None if period is None else tuple(tuple(sampled_eigenvalue_magnitudes(c, period))
                                                for c in coefficients)
    gains = replace(a.gains, coefficients=coefficients, poles=tuple(tuple(poles[n]) for n in names),
                    sampled_magnitudes=sampled)
    model = replace(a.model, controller=replace(a.model.controller, poles={n: tuple(poles[n]) for n in names}))
    analysis = replace(a, model=model, gains=gains)
    values = {(n, j): c for n, cs in zip(names, coefficients) for j, c in enumerate(cs)}
    return replace(law, analysis=analysis, gains=tuple(replace(g, value=values[(g.output, g.order)]) for g in law.gains))


def _fields(poles: Mapping[str, tuple[complex, ...]]) -> dict[str, float]:
    return {str(gain_symbol(n, j)): c for n, p in poles.items() for j, c in enumerate(coefficients_from_poles(p))}


def _round(poles: list[complex]) -> list[complex]:
    def sig(v: float) -> float:
        return 0.0 if v == 0 else float(f"{v:.3g}")
    return [complex(sig(p.real), sig(p.imag)) for p in poles]


def robust_design(law: ControlLaw) -> RobustDesign | None:
    """The poles to ship (None where nothing is declared uncertain or the law has no poles, sample
    time or scenarios); raises BuildError where no poles keep every declared plant stable."""
    m = law.model
    ctl = m.controller
    if not uncertain_parameters(m) or ctl is None or ctl.poles is None or not ctl.sample_time or not m.scenarios:
        return None
    outputs = [(o.name, o.relative_degree) for o in law.analysis.outputs]
    given = {name: tuple(complex(p) for p in ctl.poles[name]) for name, _ in outputs}
    runs = LoopRuns(law)
    nominal_results = {r.scenario.name: r for r in runs.retrace()}
    cases = declared_cases(runs)
    before = max(cases, key=lambda c: c.worst)
    unstable = [c for c in cases if not c.stable]
    if not unstable:
        return RobustDesign(False, given, given, f"the sampled loop is stable on all {len(cases)} declared plants: "
                            f"worst rho {before.worst:.3f} ({before.label})", before, before, tuple(cases))
    search = _Search(runs, outputs, cases, nominal_results)
    start = search.start(given)
    if start is None:
        pairs = ", ".join(f"{name} on {_label(changes)}" for name, changes in search.critical)
        raise BuildError(f"no poles near the given ones (their real poles and pairs each scaled by "
                         f"{GRID[0]:g}..{GRID[-1]:g}) keep the sampled loop stable on the critical declared plants "
                         f"({pairs}; worst {before.label}, rho {before.worst:.3f}): where no pole helps, the estimator's "
                         "loop is the unstable one (less process noise on a disturbance slows the observer); else "
                         "narrow the ranges, shorten the sample time or estimate the parameters online",
                         **m.where("controller.poles"))
    z = start
    cost_before = search.cost(_fields(given))
    for _ in range(ROUNDS):
        z = search.minimize(z)
        poles = {name: tuple(_round(poles_of(v, r))) for (name, r), v in zip(outputs, search.split(z))}
        fields = _fields(poles)
        runs.retrace(fields)
        checked = declared_cases(runs)
        after = max(checked, key=lambda c: c.worst)
        if all(c.stable for c in checked):
            cost_after = search.cost(fields)
            reason = (f"the sampled loop of the given poles was unstable on {len(unstable)} of {len(cases)} declared "
                      f"plants, worst {before.label} with rho {before.worst:.3f} in scenario "
                      f"{max(before.radius, key=before.radius.get)}; with these, the worst is rho {after.worst:.3f} "
                      f"({after.label}), and the simulated worst case (max|e| relative to the given design's "
                      f"nominal run, penalties added) went from {cost_before:.3g} to {cost_after:.3g}")
            return RobustDesign(True, given, poles, reason, before, after, tuple(checked), cost_before, cost_after,
                                search.evaluations)
        search.watch(checked)
    raise BuildError(f"no poles found that keep the sampled loop stable on every declared plant (still rho "
                     f"{after.worst:.3f} at {after.label} after {search.evaluations} evaluations): narrow the ranges, "
                     "shorten the sample time or estimate the parameters online", **m.where("controller.poles"))


class _Search:
    """The objective of the search: critical (scenario, plant) pairs, rho from a gain model along the
    frozen trajectories, the simulated worst case from runs of the critical scenarios."""

    def __init__(self, runs: LoopRuns, outputs, cases, nominal_results):
        self.runs, self.outputs = runs, outputs
        self.scale = {name: max(r.metrics["max_abs_error"].values()) or 1.0 for name, r in nominal_results.items()}
        self.critical: list[tuple[str, dict]] = []
        self.evaluations = 0
        self.fields = [str(gain_symbol(name, j)) for name, r in outputs for j in range(r)]
        self.sizes = None
        self.watch(cases)

    def watch(self, cases) -> None:
        """Add the worst (scenario, plant) pairs of `cases` (each plant at most twice) to the critical
        set, and model rho of the set as a function of the gains."""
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
        self.model = self.runs.gain_model(self.critical, self.fields)
        scenarios = sorted({n for n, _ in self.critical})
        self.simulated = [(n, c) for n in scenarios for c in [{}] + [c for m, c in self.critical if m == n]]

    def split(self, z):
        out, k = [], 0
        for size, (_, r) in zip(self.sizes, self.outputs):
            out.append(decode_poles(z[k:k + size], r))
            k += size
        return out

    def rho(self, fields) -> float:
        """The largest rho over the critical set, relative to each scenario's stability limit."""
        return self.model.worst(fields)

    def cost(self, fields) -> float:
        """The simulated worst case over the critical scenarios on the nominal and the critical plants."""
        worst = 0.0
        runners = {name: runner for name, runner, *_ in self.runs.runs}
        for name, changes in self.simulated:
            metrics = runners[name].run(controller=fields, plant=changes).metrics
            value = (max(metrics["max_abs_error"].values()) / self.scale[name] + 10 * metrics["saturated_fraction"]
                     + 100 * metrics["fallback_fraction"] + 1000 * metrics["diverged"])
            worst = max(worst, value if np.isfinite(value) else 1e6)
        return worst

    def _fields_of(self, z):
        fields = {}
        for (name, r), values in zip(self.outputs, self.split(z)):
            coefficients = coefficients_from_poles(poles_of(values, r))
            if max(sampled_eigenvalue_magnitudes(coefficients, self.runs.period)) >= 1.0:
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
        feasible = []
        for real in GRID:
            for pair in GRID:
                z = np.concatenate([encode_poles(_scaled(v, r, real, pair), r) for v, (_, r) in zip(values, self.outputs)])
                fields = self._fields_of(z)
                if fields is not None and self.rho(fields) < RHO_SEARCH:
                    feasible.append(z)
        if not feasible:
            return None
        costs = [self.objective(z) for z in feasible]
        return feasible[int(np.argmin(costs))]

    def minimize(self, z0):
        from scipy.optimize import minimize
        best = self.objective(z0)
        result = minimize(self.objective, z0, method="Nelder-Mead",
                          options={"maxfev": MAX_EVALUATIONS, "xatol": 1e-2, "fatol": 1e-3})
        return result.x if result.fun <= best else z0


#: factors the start of the search applies to the given real poles and, separately, to the pairs
GRID = (0.25, 0.35, 0.5, 0.7, 1.0, 1.4, 2.0)


def _scaled(values: list[float], r: int, real: float, pair: float) -> list[float]:
    """The pole parameters with the real pole's magnitude and the pairs' magnitudes scaled (angles kept)."""
    out, k = [], 0
    if r % 2:
        out.append(values[0] * real)
        k = 1
    for b, t in zip(values[k::2], values[k + 1::2]):
        out += [b * pair, t]
    return out


