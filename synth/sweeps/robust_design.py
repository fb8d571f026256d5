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
   scenario, with the scenarios run again at the new gains, rho and simulation; a plant that is
   still unstable joins the critical set, each scenario's new worst plant the simulated set, and
   the search continues (at most ROUNDS times), else the build refuses.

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
#: feasible start candidates whose simulated cost is compared
START_RUNS = 6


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
    cost_before = search.sweep(_fields(given))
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
        poles = {name: tuple(_round(poles_of(v, r))) for (name, r), v in zip(outputs, search.split(z))}
        fields = _fields(poles)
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
        self.simulated: list[tuple[str, dict]] = []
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

    def sweep(self, fields) -> float:
        """The objective of these gains with every scenario on every declared plant; the worst plant of
        each scenario joins the set the search simulates."""
        from synth.sim.sampled_loop import declared_plants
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
        return self.model.worst(fields)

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
        feasible, tried = [], set()
        for real in GRID_REAL:
            for pair in GRID_PAIR:
                z = np.concatenate([encode_poles(_scaled(v, r, real, pair), r) for v, (_, r) in zip(values, self.outputs)])
                if tuple(z) in tried:       # no real pole (an even order): the real factor changes nothing
                    continue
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


#: factors the start of the search applies to the given real poles and, separately, to the pairs: a
#: slower real pole with faster pairs is where a sampled hydraulic loop finds its margin
GRID_REAL = (0.25, 0.35, 0.5, 0.7, 1.0)
GRID_PAIR = (0.25, 0.35, 0.5, 0.7, 1.0, 1.4, 2.0, 2.8)


def _scaled(values: list[float], r: int, real: float, pair: float) -> list[float]:
    """The pole parameters with the real pole's magnitude and the pairs' magnitudes scaled (angles kept)."""
    out, k = [], 0
    if r % 2:
        out.append(values[0] * real)
        k = 1
    for b, t in zip(values[k::2], values[k + 1::2]):
        out += [b * pair, t]
    return out




def shipped_law(model, law: ControlLaw | None = None) -> tuple[ControlLaw, RobustDesign | None]:
    """The law a build ships for `model`: with the robust design's poles where it changed them
    (`robust_design`), else the model's own.  The design is remembered per model and synth version
    (in this process, and on disk under SYNTH_CACHE, else $XDG_CACHE_HOME/synth or ~/.cache/synth),
    so `synth simulate` and `synth sweep` run what `synth MODEL.yaml` wrote without designing again."""
    from synth.symbolic.analysis import analyze
    from synth.symbolic.law import derive_law
    law = law or derive_law(analyze(model))
    key = _cache_key(model)
    if key in _MEMORY:
        design = _MEMORY[key]
    else:
        found, design = _load(key)
        if not found:
            design = robust_design(law)
            _store(key, design)
        _MEMORY[key] = design
    if design is not None and design.changed:
        law = with_poles(law, design.poles)
    return law, design


_MEMORY: dict = {}
_DIGEST: list = []
#: stands for "nothing declared uncertain" in the cache
_NONE = "none"


def _source_digest() -> str:
    """A hash of synth's own code and templates: a cached design is valid for this code only."""
    if not _DIGEST:
        import hashlib
        from pathlib import Path
        root = Path(__file__).resolve().parents[1]
        h = hashlib.sha256()
        for path in sorted(list(root.rglob("*.py")) + list((root.parent / "templates").glob("*"))):
            if path.is_file():
                h.update(str(path.relative_to(root.parent)).encode())
                h.update(path.read_bytes())
        _DIGEST.append(h.hexdigest())
    return _DIGEST[0]


def _cache_key(model) -> str:
    import hashlib
    from dataclasses import replace as _replace
    text = repr(_replace(model, source="", lines={}))
    return hashlib.sha256((_source_digest() + text).encode()).hexdigest()


def _cache_dir():
    import os
    from pathlib import Path
    base = os.environ.get("SYNTH_CACHE")
    if base:
        return Path(base)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "synth"


def _case_data(c: LoopCase) -> dict:
    """A case for JSON: a rho that overflowed is null."""
    radius = {n: (v if math.isfinite(v) else None) for n, v in c.radius.items()}
    return {"label": c.label, "parameters": dict(c.parameters), "radius": radius, "limit": dict(c.limit)}


def _case_of(data: dict) -> LoopCase:
    radius = {n: (math.inf if v is None else v) for n, v in data["radius"].items()}
    return LoopCase(data["label"], data["parameters"], radius, data["limit"])


def design_data(d: RobustDesign) -> dict:
    """The design as JSON-ready data (the manifest's `robust_design`)."""
    def poles(ps):
        return {name: [[p.real, p.imag] for p in values] for name, values in ps.items()}
    return {"changed": d.changed, "given_poles": poles(d.given), "poles": poles(d.poles), "reason": d.reason,
            "worst_before": _case_data(d.before), "worst_after": _case_data(d.after),
            "cases": [_case_data(c) for c in d.cases], "simulated_cost_before": d.cost_before,
            "simulated_cost_after": d.cost_after, "evaluations": d.evaluations}


def _design_of(data: dict) -> RobustDesign:
    def poles(ps):
        return {name: tuple(complex(re, im) for re, im in values) for name, values in ps.items()}
    return RobustDesign(data["changed"], poles(data["given_poles"]), poles(data["poles"]), data["reason"],
                        _case_of(data["worst_before"]), _case_of(data["worst_after"]),
                        tuple(_case_of(c) for c in data["cases"]), data["simulated_cost_before"],
                        data["simulated_cost_after"], data["evaluations"])


def _load(key: str) -> tuple[bool, RobustDesign | None]:
    """(found, the design) from the disk cache."""
    import json
    path = _cache_dir() / "robust" / f"{key}.json"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        return True, (None if data == _NONE else _design_of(data))
    except (OSError, ValueError, KeyError, TypeError):
        return False, None


def _store(key: str, design) -> None:
    import json
    import os
    import tempfile
    folder = _cache_dir() / "robust"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump(_NONE if design is None else design_data(design), fh)
        os.replace(tmp, folder / f"{key}.json")
    except OSError:
        pass      # no cache: the next run designs again


__all__ = ["RobustDesign", "design_data", "robust_design", "shipped_law", "with_poles"]
