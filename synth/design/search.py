"""`synth design`: poles that keep the sampled loop stable on every declared plant, found once and recorded.

Where the model's poles are already stable on every declared plant (the nominal, each
uncertain parameter at its bounds, the corners of the box: `sim.sampled_loop`) and every
scenario, they are kept.  Otherwise poles are chosen for the worst case over the declared set:

1. the cases with the largest rho (up to CRITICAL pairs of plant and scenario) are the critical
   set; rho of a candidate on it is evaluated along the frozen nominal trajectories (a new
   linearization costs a C call per pair, no simulation); the given real poles and pairs are
   scaled by a grid of factors (GRID), and the candidate stable on the critical set (rho below
   RHO_SEARCH) with the smallest simulated worst case (below) is the start, and its worst declared
   plant in each scenario joins the simulated set (the given poles' worst plants say little about
   poles far from them);
2. from there, Nelder-Mead over the pole family of `synth tune` (a real pole -a per odd order,
   pairs -b e^(+-jt)) minimizes the simulated worst case (max|e| relative to the given design's
   nominal run of that scenario, plus 10 x the saturated and 100 x the fallback fraction, 1000 if
   diverged) over the critical scenarios on the nominal and the critical plants, subject to
   rho < RHO_SEARCH on the critical set;
3. the poles are rounded to three significant digits and checked on every declared plant and
   scenario, with the scenarios run again at the new gains; a plant that is still unstable joins
   the critical set, each scenario's new worst plant the simulated set, and the search continues
   (at most ROUNDS times), else `synth design` refuses.  A stable round is followed by another
   where that sweep over every declared plant costs more than SWEEP_GAP times what the round's
   simulated set showed (the set lacked a scenario's worst plant; the next round sees it); of the
   stable rounds, the one with the smallest sweep is kept.

Where the model has scenarios on the full state (`<name>_control`) and on sensors (`<name>_step`)
and gives no step_poles, the set found for every scenario is then refined for each configuration
on its own scenarios (`configurations`): the same search from that set, each scenario's worst case
there a bound the objective penalizes, the result kept only where the mean improves and no
scenario's worst case grows; the record then carries `step_poles` where they differ.

Where the model schedules `_step`'s gains (controller.schedule), the measurements' configuration is
one set for every corner until then; each corner is then refined in turn on the measured scenarios
with the others held (the same free choice), or kept where the model gives its corners and they are
stable; the record carries the corners (`schedule`).

A candidate is judged by rho, the loop as it runs, not by the error ODE as an integrator chain under a
zero-order hold (exact only for a plant that is such a chain, where rho finds the same).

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

import itertools
import math
from dataclasses import dataclass, field, replace
from typing import Mapping

import numpy as np

from synth.design.families import Choice, bandwidth_bounds, choice_grid, family_grid, scaled_grid
from synth.design.internal import check_internal
from synth.design.poles import decode_poles, encode_poles, gain_fields, pole_parameters, poles_of, round_poles
from synth.design.record import DesignRecord, RecordedCase
from synth.errors import BuildError
from synth.sim.sampled_loop import THREADS, LoopCase, LoopRuns, declared_cases, declared_plants, uncertain_parameters
from synth.symbolic.gains import coefficients_from_poles
from synth.symbolic.law import ControlLaw, gain_symbol, schedule_namer, step_gain_symbol

#: (plant, scenario) pairs the search watches
CRITICAL = 4
#: rho the search keeps the critical set below (the trajectories are frozen during the search): 1 %
#: per RHO_SEARCH_PERIOD of the model's time unit, and never more than 1 % per sample (a loop sampled
#: at 1 kHz decays by 0.25 % per sample at the rate a 4 ms loop decays by 1 %); see `rho_search`
RHO_SEARCH = 0.99
RHO_SEARCH_PERIOD = 0.004
#: the thinner margin (relative to each scenario's limit) a start from the pole families may keep where
#: none keeps rho_search's
RHO_STABLE_SEARCH = 0.99999


def rho_search(sample_time: float) -> float:
    """The rho per sample the search keeps the critical set below at this sample time.

    Example:
        >>> rho_search(0.004), rho_search(0.1), round(rho_search(0.001), 5)
        (0.99, 0.99, 0.99749)
    """
    return RHO_SEARCH ** min(1.0, sample_time / RHO_SEARCH_PERIOD)
#: objective evaluations of one search round
MAX_EVALUATIONS = 30
#: the first step of the search in a choice's coordinate (the logit of its position in its range)
CHOICE_STEP = 1.0
#: search rounds (a round adds the plants the check still finds unstable)
ROUNDS = 3
#: feasible start candidates whose simulated cost is compared
START_RUNS = 6
#: candidates of the family grid (the least rho on the screening pairs first) whose choices are varied
#: and that the estimator's tunings screen again
RANKED = 6
#: times a start from the family grid is verified on every declared plant (a failing plant joins the
#: critical set and the grid is screened again)
START_ROUNDS = 3
#: a box of at most this many uncertain quantities is screened at every corner (beyond: its two
#: diagonal corners and each lag at its max)
SCREEN_CORNERS = 3
#: evaluations of the joint search of poles and process noise where no tuning of the grid is enough
JOINT_EVALUATIONS = 40
#: factors on the process noise of the estimator's states that no sensor measures and of the tops of
#: its disturbance chains, tried in this order where no poles keep the critical plants stable with
#: the estimator as tuned (a model the controller cancels badly, a friction, needs its velocity
#: trusted less; an observer that chases noise needs a slower disturbance)
#: (unmeasured states, measured states, disturbances); the measured states' model, trusted less, lets
#: the readings carry what an unmodelled valve lag does to the pressures (a rotary actuator behind
#: a 3 ms spool)
TUNING_FACTORS = ((10.0, 1.0, 1.0), (100.0, 1.0, 1.0), (1.0, 1.0, 0.1), (10.0, 1.0, 0.1), (100.0, 1.0, 0.1),
                  (1.0, 1.0, 10.0), (10.0, 1.0, 10.0), (10.0, 10.0, 1.0), (10.0, 10.0, 10.0), (10.0, 100.0, 10.0),
                  (100.0, 100.0, 1.0), (10.0, 100.0, 1.0), (1.0, 100.0, 1.0), (1.0, 10.0, 1.0))
#: another round follows a stable one where the sweep over every declared plant costs more than this
#: factor times what the round's simulated set showed (the set lacked a scenario's worst plant)
SWEEP_GAP = 1.1
#: factors on the observer's process noise (the tops of the disturbance chains) a design found from the
#: pole families also tries (`_observer_choice`), and by how much the mean simulated worst case must fall
OBSERVER_FACTORS = (10.0,)
OBSERVER_GAIN = 1.05
#: ... where a scenario on sensors tracks more than this factor worse on the nominal plant than every
#: scenario on the full state (the estimator, not the poles, limits; the rotary actuator 5.7, the
#: pneumatic cylinder 1.8)
OBSERVER_LIMITS = 3.0
#: the weight of a scenario's worst case above its bound (a free choice of poles gives no scenario away)
BOUND_WEIGHT = 10.0


@dataclass(frozen=True)
class RobustDesign:
    """What the design did to the poles and why, with the worst declared case before and after.
    For a model with scenarios on the full state and on measurements, `poles` are those of
    `<name>_control` (verified on the full-state scenarios) and `step_poles` those of `<name>_step`
    (on the measured ones); None where one set serves every scenario."""
    changed: bool
    given: Mapping[str, tuple[complex, ...]]
    poles: Mapping[str, tuple[complex, ...]]
    reason: str
    before: LoopCase
    after: LoopCase
    cases: tuple[LoopCase, ...]
    evaluations: int = 0
    step_given: Mapping[str, tuple[complex, ...]] | None = None
    step_poles: Mapping[str, tuple[complex, ...]] | None = None
    #: (simulated cost before, after) per set searched: "joint" (one set for every scenario; with
    #: one configuration, the only one), "poles" and "step_poles" (a configuration on its own)
    costs: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    #: the one set for every scenario that each configuration's gains were refined from (None where
    #: the configurations were not designed apart)
    joint: Mapping[str, tuple[complex, ...]] | None = None
    #: a model with controller.schedule: the poles at each corner (in its order) the design gives
    #: `<name>_step`, and those it started from (the model's, or one set for every corner)
    schedule: tuple[Mapping[str, tuple[complex, ...]], ...] | None = None
    schedule_given: tuple[Mapping[str, tuple[complex, ...]], ...] | None = None
    #: the corners in words ("E_oil min")
    schedule_labels: tuple[str, ...] = ()
    #: the values the design chose for the controller's model's free parameters (controller.model)
    choices: Mapping[str, float] = field(default_factory=dict)
    #: the estimator's process noise the design chose, by the state or disturbance it is declared
    #: under (estimator.process_noise), where it had to change it
    process_noise: Mapping[str, float] = field(default_factory=dict)

    def law(self, law: ControlLaw) -> ControlLaw:
        """`law` (of the model designed) with these poles, and `_step`'s own where the design chose them."""
        from synth.design.shipped import designed_law
        return designed_law(law.model, self.poles, self.step_poles,
                            None if self.schedule is None else tuple(dict(c) for c in self.schedule),
                            self.choices, self.process_noise, law=law)

    def text(self) -> str:
        def shown(given, poles):
            return "; ".join(f"{name}: {_poles_text(given[name])} -> {_poles_text(p)}" for name, p in poles.items())
        if not self.changed:
            return f"poles kept ({self.reason})"
        if self.schedule is not None:
            corners = "; ".join(f"at {label} {shown(g, c)}" for label, g, c in
                                zip(self.schedule_labels, self.schedule_given, self.schedule))
            return f"full state (_control) {shown(self.given, self.poles)}; _step's schedule {corners} ({self.reason})"
        if self.step_poles is None:
            return f"{shown(self.given, self.poles)} ({self.reason})"
        return (f"full state (_control) {shown(self.given, self.poles)}; on the measurements (_step) "
                f"{shown(self.step_given, self.step_poles)} ({self.reason})")


def _label(changes) -> str:
    return ", ".join(f"{k} = {v:g}" for k, v in changes.items()) or "the nominal plant"


def _poles_text(poles) -> str:
    return "[" + ", ".join(f"{p.real:.4g}" if abs(p.imag) < 1e-12 else f"{p.real:.4g}{p.imag:+.4g}j"
                           for p in poles) + "]"


#: the configurations of the firmware a design chooses gains for: (controller section, what it is)
CONFIGURATIONS = (("poles", "full state (_control)"), ("step_poles", "on the measurements (_step)"))


def configurations(model) -> dict[str, tuple[str, ...]]:
    """The scenarios each set of gains is verified on: {"poles": the full-state scenarios (those
    `<name>_control` runs), "step_poles": those on sensors (`<name>_step`)}; where the model gives
    no step_poles and its scenarios are of one kind, {"poles": all} (one set serves both)."""
    full = tuple(sc.name for sc in model.scenarios if not sc.sensors)
    measured = tuple(sc.name for sc in model.scenarios if sc.sensors)
    if model.controller.step_poles is None and not (full and measured):
        return {"poles": full + measured}
    return {k: v for k, v in (("poles", full), ("step_poles", measured)) if v}


def _part(case: LoopCase, names) -> LoopCase:
    """The case on these scenarios only."""
    return replace(case, radius={n: v for n, v in case.radius.items() if n in names})


def _fields(poles, namers) -> dict[str, float]:
    """The params fields of these poles under each of `namers` (the gains and/or _step's)."""
    return {k: v for namer in namers for k, v in gain_fields(poles, namer).items()}


def robust_design(law: ControlLaw, progress=None) -> RobustDesign:
    """The poles to record for `law` (its model must give poles, a sample time and scenarios);
    raises BuildError where no poles keep every declared plant stable.  Where the model has
    scenarios on the full state and on measurements and gives no step_poles, one set is designed
    for all of them, as for a model with one kind, and then each configuration of the firmware
    refines it on its own scenarios (a free choice: kept only where the mean simulated worst
    case improves and no scenario's worst case grows).  Where it gives step_poles, each set is
    kept where stable on its own scenarios and searched where not.  `progress` hears of every
    sampled-loop evaluation."""
    m = law.model
    ctl = m.controller
    if ctl is None or ctl.poles is None or not ctl.sample_time or not m.scenarios:
        raise BuildError("synth design needs poles and a sample time (controller.poles, controller.sample_time) "
                         "and scenarios to verify them on", **m.where("controller"))
    outputs = [(o.name, o.relative_degree) for o in law.analysis.outputs]
    parts = configurations(m)
    given = {"poles": {name: tuple(complex(p) for p in ctl.poles[name]) for name, _ in outputs}}
    if ctl.step_poles is not None:
        given["step_poles"] = {name: tuple(complex(p) for p in ctl.step_poles[name]) for name, _ in outputs}
    apart = "step_poles" in parts and "poles" in parts
    sched = ctl.schedule
    if apart and not law.step_gains and sched is None:  # the law with fields for _step's own gains, to design them apart
        from synth.symbolic.analysis import analyze
        from synth.symbolic.law import derive_law
        law = derive_law(analyze(replace(m, controller=replace(ctl, step_poles=ctl.poles))))
    namers, corner_namers = _namers(law, sched, apart)
    check_internal(law, (), m.where("controller"))      # unstable at an equilibrium: no design decides them
    runs = LoopRuns(law, progress=progress)
    nominal_results = {r.scenario.name: r for r in runs.retrace()}
    cases = declared_cases(runs)
    check_internal(law, cases, m.where("controller"))   # growing along the given poles' runs: the same
    before = max(cases, key=lambda c: c.worst)
    chosen = dict(given)
    reasons, costs, evaluations, joint, extras = {}, {}, 0, None, {}
    if apart and ctl.step_poles is None:
        # one set for every scenario, then each configuration's own refinement of it
        joint, extras, evaluations = _joint_then_apart(runs, outputs, cases, nominal_results, namers, parts,
                                                       given["poles"], (chosen, reasons, costs),
                                                       m.where("controller.poles"))
    else:
        for section, names in parts.items():
            if extras:        # the first configuration's choices and tuning, held for the next
                runs.retrace(dict(runs.controller, **extras))
            chosen[section], reasons[section], costs["joint" if len(parts) == 1 else section], n, found = _one(
                runs, outputs, cases, nominal_results, names, namers[section], given[section], False,
                m.where(f"controller.{section}"), free_model=not extras)
            extras.update({k: v for k, v in found.items() if k != _FROM_FAMILIES})
            evaluations += n
    schedule = schedule_given = None
    if sched is not None and any(sc.sensors for sc in m.scenarios):
        schedule_given, schedule, n = _schedule(runs, outputs, nominal_results, chosen, corner_namers, sched, m,
                                                reasons, costs, extras)
        evaluations += n
    costs = {k: v for k, v in costs.items() if v is not None}
    changed = any(dict(chosen[k]) != dict(given.get(k, given["poles"])) for k in chosen) or bool(extras)
    changed = changed or (schedule is not None and schedule != schedule_given) or \
        (schedule is not None and sched.step_poles is None and any(dict(c) != dict(given["poles"]) for c in schedule))
    reason = _reason(reasons)
    labels = tuple(sched.corner_label(k) for k in range(sched.corners)) if sched is not None else ()
    if schedule is not None:
        chosen.pop("step_poles", None)     # the schedule is what _step runs
    if not changed:
        runs.check_held()          # the given poles' runs, along which every case was judged
        return RobustDesign(False, given["poles"], given["poles"], reason, before, before, tuple(cases),
                            step_given=given.get("step_poles"), step_poles=given.get("step_poles"), joint=joint,
                            schedule=schedule, schedule_given=schedule_given, schedule_labels=labels)
    fields = dict(extras)
    for section in chosen:
        fields.update(_fields(chosen[section], (gain_symbol,) if schedule is not None else namers[section]))
    for k, corner in enumerate(schedule or ()):
        fields.update(_fields(corner, (corner_namers[k],)))
    runs.retrace(fields)
    runs.check_held()              # the chosen poles' runs
    checked = declared_cases(runs)
    check_internal(law, checked, m.where("controller"))
    after = max(checked, key=lambda c: c.worst)
    step_poles = chosen.get("step_poles") if law.step_gains else None
    choices, noise = _extras(law, extras)
    return RobustDesign(True, given["poles"], chosen["poles"], reason, before, after, tuple(checked), evaluations,
                        given.get("step_poles", given["poles"]) if step_poles else None, step_poles, costs, joint,
                        schedule, schedule_given, labels, choices, noise)


def _joint_then_apart(runs, outputs, cases, nominal_results, namers, parts, given, tables, where):
    """One set for every scenario (with the controller model's choices and, where it came from the
    pole families, the observer's), then each configuration's own refinement of it (a free choice);
    fills `tables` (chosen, reasons, costs) per section and "joint"; returns (the one set, the
    extras chosen with it, evaluations)."""
    chosen, reasons, costs = tables
    both = namers["poles"] + namers["step_poles"]
    joint, reasons["joint"], costs["joint"], evaluations, extras = _one(
        runs, outputs, cases, nominal_results, runs.names, both, given, False, where, free_model=True)
    from_families = extras.pop(_FROM_FAMILIES, None) is not None
    if from_families:
        joint, reasons["joint"], costs["joint"], n, extras = _observer_choice(
            runs, outputs, nominal_results, both, (joint, reasons["joint"], costs["joint"], extras), where)
        evaluations += n
    refined = None
    for section, names in parts.items():
        if from_families:
            # found from the pole families: the margins are thin where no poles near the given ones
            # hold, and a configuration's own refinement costs the design as much again
            chosen[section], reasons[section], costs[section] = joint, (
                "the poles for every scenario, not refined apart (they were found from the pole families: "
                "`synth tune` refines one configuration)"), None
            continue
        runs.retrace(dict(extras, **_fields(joint, both)))     # each refinement starts from the one set's runs
        refined = refined or declared_cases(runs, internal=False)
        chosen[section], reasons[section], costs[section], n, _ = _one(
            runs, outputs, refined, nominal_results, names, namers[section], joint, True, where)
        evaluations += n
    return joint, extras, evaluations


def _namers(law: ControlLaw, sched, apart: bool):
    """The gain fields each configuration's poles set (per section: the namers of its coefficients)
    and those of a schedule's corners; until its corners are designed apart, the schedule is one set
    for every corner."""
    namers = {"poles": (gain_symbol,), "step_poles": (step_gain_symbol,) if law.step_gains else (gain_symbol,)}
    corner_namers = ()
    if sched is not None:
        corner_namers = tuple(schedule_namer(k) for k in range(sched.corners))
        if apart:
            namers["step_poles"] = corner_namers
        else:
            namers["poles"] += corner_namers
    return namers, corner_namers


#: the key `_one` marks its extras with where its start came from the pole families
_FROM_FAMILIES = "synth__from_families"


def _extras(law, extras: Mapping[str, float]) -> tuple[dict[str, float], dict[str, float]]:
    """The fields a search chose beside the gains as (the controller's model's parameters, the
    estimator's process noise by the name it is declared under)."""
    from synth.symbolic.estimator import estimator_of
    names = {p.name for p in law.model.parameters}
    choices = {k: v for k, v in extras.items() if k in names}
    noise = {}
    if len(choices) < len(extras):
        design = estimator_of(law)
        owners = {m.name for m in law.model.states}
        for (f, _), z_name in zip(design.process_noise, design.z_names):
            if f in extras:
                owner = z_name if z_name in owners else z_name.rsplit("_", 1)[0]
                noise[owner] = extras[f]
    return choices, noise


def _schedule(runs, outputs, nominal_results, chosen, corner_namers, sched, m, reasons, costs, extras):
    """(the corners' poles started from, the corners' poles chosen, evaluations) of a schedule: from
    the model's corners (kept where stable on every declared plant) or, where it gives none, from
    the set the measurements' configuration was given above for every corner, each corner refined in
    turn on the measured scenarios with the others held (the same search; a free choice, so kept only
    where the mean simulated worst case improves and no scenario's worst case grows)."""
    names = tuple(sc.name for sc in m.scenarios if sc.sensors)
    base = dict(chosen.get("step_poles", chosen["poles"]))
    start = tuple(dict(c) for c in sched.step_poles) if sched.step_poles else (base,) * sched.corners
    corners = list(start)
    evaluations = 0
    for k in range(sched.corners):
        fields = dict(extras, **_fields(chosen["poles"], (gain_symbol,)))
        for j, corner in enumerate(corners):
            fields.update(_fields(corner, (corner_namers[j],)))
        runs.retrace(fields)
        corners[k], reason, cost, n, _ = _one(runs, outputs, declared_cases(runs, internal=False), nominal_results, names,
                                           (corner_namers[k],), corners[k], sched.step_poles is None,
                                           m.where("controller.schedule"))
        reasons[f"schedule{k}"] = f"{sched.corner_label(k)}: {reason}"
        costs[f"schedule{k}"] = cost
        evaluations += n
    return start, tuple(corners), evaluations


def _reason(reasons: dict[str, str]) -> str:
    """The reasons of the sets designed, in one text."""
    if list(reasons) == ["poles"]:
        return reasons["poles"]
    parts = [f"for every scenario: {reasons['joint']}"] if "joint" in reasons else []
    parts += [f"{what}: {reasons[section]}" for section, what in CONFIGURATIONS if section in reasons]
    parts += [f"_step at the schedule's corner {text}" for key, text in reasons.items() if key.startswith("schedule")]
    return "; ".join(parts)


def _observer_choice(runs, outputs, nominal_results, namers, found, where):
    """For a set for every scenario found from the pole families (no poles near the given ones held:
    the estimator as its user first tuned it is a suspect) whose nominal runs say the estimator
    limits (`_estimation_limits`), `found` (poles, reason, costs, extras) or the design searched
    again with a faster disturbance observer where that does better: for each
    of OBSERVER_FACTORS, the process noise of the tops of the EKF's disturbance chains (the
    observer's bandwidth; `_noise_groups`) times the factor is held and the poles (and the other
    process noise, as the first search) are searched again from the given ones; the result is kept
    where its simulated worst case over every declared plant, on the first search's scale, is smaller
    by OBSERVER_GAIN.  A disturbance observer slower than the loop can carry leaves a load's error
    to the loop (the rotary actuator's load torque: 24.6 mrad, with the observer 10 x faster 16.6).
    Returns (poles, reason, costs, evaluations, extras)."""
    poles, reason, costs, extras = found
    chains = _noise_groups(runs.law).get("disturbances", {})
    if not chains or costs is None or not _estimation_limits(runs.retrace(dict(extras, **_fields(poles, namers)))):
        return poles, reason, costs, 0, extras
    given = {name: tuple(complex(p) for p in runs.law.model.controller.poles[name]) for name, _ in outputs}
    evaluations, best = 0, None
    for factor in OBSERVER_FACTORS:
        tuning = {f: v * factor for f, v in chains.items()}
        runs.retrace(tuning)       # the given poles' runs, with that observer
        cases = declared_cases(runs, internal=False)
        try:
            tried, why, cost, n, chosen = _one(runs, outputs, cases, nominal_results, runs.names, namers, given,
                                               False, where, free_model=True)
        except BuildError:      # no poles carry that observer
            continue
        evaluations += n
        chosen = {k: v for k, v in chosen.items() if k != _FROM_FAMILIES}
        if cost is not None and cost[1] < (best[2][1] if best else costs[1] / OBSERVER_GAIN):
            best = (tried, why, cost, dict(tuning, **chosen), factor)
    runs.retrace(dict(best[3] if best else extras, **_fields(best[0] if best else poles, namers)))
    if best is None:
        return poles, reason, costs, evaluations, extras
    tried, why, cost, chosen, factor = best
    noise = ", ".join(f"{f} = {chosen[f]:.3g}" for f in chains)
    return tried, (f"with the disturbance observer {factor:g} x faster ({noise}; its simulated worst case "
                   f"{cost[1]:.3g} against {costs[1]:.3g} with the model's): {why}"), (costs[0], cost[1]), \
        evaluations, chosen


def _estimation_limits(results) -> bool:
    """Do these nominal runs say the estimator limits: an output's largest max|e| over the scenarios on
    sensors more than OBSERVER_LIMITS times its largest over the scenarios on the full state (what the
    poles do with the state known)?"""
    worst: dict[bool, dict[str, float]] = {True: {}, False: {}}
    for r in results:
        side = worst[bool(r.scenario.sensors)]
        for name, value in r.metrics["max_abs_error"].items():
            side[name] = max(side.get(name, 0.0), value)
    return any(value > OBSERVER_LIMITS * worst[False][name] for name, value in worst[True].items()
               if worst[False].get(name, 0.0) > 0)


def _one(runs, outputs, cases, nominal_results, names, namers, given, free, where, free_model=False):
    """(poles, reason, (cost before, cost after) or None, evaluations, extras) of one set of gains on
    the scenarios `names`: kept where stable on all declared plants (unless `free`), else searched.
    With `free_model`, the search also chooses the controller's model's free parameters and, where
    no poles are enough, the estimator's process noise; `extras` are the params fields it chose for
    them (empty where it chose none)."""
    part = [_part(c, names) for c in cases]
    unstable = [c for c in part if not c.stable]
    if not unstable and not free:
        worst = max(part, key=lambda c: c.worst)
        return dict(given), (f"the sampled loop is stable on all {len(part)} declared plants: worst rho "
                             f"{worst.worst:.3f} ({worst.label})"), None, 0, {}
    search = _Search(runs, outputs, part, nominal_results, names, namers, free_model)
    poles, reason, costs = _search(search, runs, outputs, given, part, unstable, namers, names, where)
    return poles, reason, costs, search.evaluations, dict(search.extras, **({_FROM_FAMILIES: 1.0} if search.ranked
                                                                             else {}))


def _search(search, runs, outputs, given, cases, unstable, namers, names, where):
    """(poles, reason, (cost before, cost after)) of one search: from unstable given poles, the
    best stable ones found; from stable ones (a free choice), better ones that give no scenario
    away, or the given."""
    before = max(cases, key=lambda c: c.worst)
    cost_before = search.sweep(_fields(given, namers))
    if not unstable:      # a free choice gives no scenario away
        search.bounds = dict(search.swept)
    start = search.start(given)
    if not unstable:      # a refinement may start where it is
        here = np.concatenate([encode_poles(pole_parameters(given[name]), r) for name, r in outputs]
                              + [search.choice_start])
        if start is None or search.objective(here) <= search.objective(start):
            start = here
    if start is None:
        start = search.family_start()
    if start is None:
        from synth.design.diagnosis import what_limits
        raise BuildError(what_limits(search, before), **where)
    if unstable:      # the start's worst declared plants, which the given poles' sweep may not have had
        search.sweep(search._fields_of(start))
    z = start
    verified = search.ranked and unstable     # a start from the families was verified on every declared plant
    best, stable = None, False
    for attempt in range(ROUNDS + (1 if verified else 0)):
        # the last attempt of a verified start is that start itself, where no round found better that holds
        if attempt == ROUNDS and best is not None:
            break
        z = search.minimize(z) if attempt < ROUNDS else start
        poles = {name: round_poles(poles_of(v, r)) for (name, r), v in zip(outputs, search.split(z))}
        chosen = search.chosen(z)
        fields = dict(_fields(poles, namers), **chosen)
        runs.retrace(dict(search.held, **fields))      # the other configuration's gains held
        checked = [_part(c, names) for c in declared_cases(runs, internal=False)]
        simulated = list(search.simulated)      # what the round saw (the sweep adds its worst plants)
        cost_after = search.sweep(fields)       # every scenario on every declared plant
        seen = search.cost(fields, simulated, search.swept_runs)
        if not all(c.stable for c in checked):
            search.watch(checked)
            continue
        stable = True
        # a free choice gives no scenario away
        kept = unstable or (cost_after < cost_before and not any(search.swept[n] > search.bounds[n]
                                                                  for n in search.bounds))
        if kept and (best is None or cost_after < best[0]):
            best = (cost_after, poles, chosen, max(checked, key=lambda c: c.worst), fields)
        if not cost_after > SWEEP_GAP * seen:
            break       # the simulated set held (nearly) every scenario's worst declared plant
        # the sweep found worse plants than the round saw (they joined the simulated set): the next sees them
    if best is None:
        if unstable:
            after = max(checked, key=lambda c: c.worst)
            raise BuildError(f"no poles found that keep the sampled loop stable on every declared plant (still rho "
                             f"{after.worst:.3f} at {after.label} after {search.evaluations} evaluations): narrow the "
                             "ranges, shorten the sample time or estimate the parameters online", **where)
        search.extras = {}
        runs.retrace(search.held)
        return dict(given), ((f"the poles for every scenario, kept: the search found none with a smaller simulated "
                              f"worst case ({cost_before:.3g}) that is no worse in any scenario") if stable else
                             "the poles for every scenario, kept: the search found none stable on every declared "
                             "plant that does better"), (cost_before, cost_before)
    cost_after, poles, chosen, after, kept_fields = best
    if kept_fields != fields:
        runs.retrace(dict(search.held, **kept_fields))
    if unstable:
        head = (f"the sampled loop of the given poles was unstable on {len(unstable)} of {len(cases)} declared "
                f"plants, worst {before.label} with rho {before.worst:.3f} in scenario "
                f"{max(before.radius, key=before.radius.get)}")
    else:
        head = "refined from the poles for every scenario, no scenario's worst case larger"
    search.extras = dict(search.tuning, **chosen)
    reason = (f"{head}; with these{search.extras_text()}, the worst is rho {after.worst:.3f} "
              f"({after.label}), and the simulated worst case over the declared plants (max|e| relative to the "
              f"given design's nominal run, penalties added; the mean over the scenarios) went from "
              f"{cost_before:.3g} to {cost_after:.3g}")
    return poles, reason, (cost_before, cost_after)


def design_record(model, design: RobustDesign, version: str) -> DesignRecord:
    """What `synth design` writes for `design` of `model` (rho to 4 decimals, for reading)."""
    from pathlib import Path
    scenarios = tuple(design.cases[0].radius)
    cases = tuple(RecordedCase(c.label, dict(c.parameters),
                               {n: (round(v, 4) if np.isfinite(v) else None) for n, v in c.radius.items()}, c.verdict)
                  for c in design.cases)
    search = {}
    if design.changed:
        search = {"evaluations": design.evaluations}
        keys = [("joint", ""), ("poles", "full_state_"), ("step_poles", "step_")]
        keys += [(k, f"{k}_") for k in design.costs if k.startswith("schedule")]
        for key, prefix in keys:
            if key in design.costs:
                search[f"{prefix}simulated_cost_before"] = round(design.costs[key][0], 4)
                search[f"{prefix}simulated_cost_after"] = round(design.costs[key][1], 4)
    return DesignRecord(Path(model.source).name, model.digest, version, dict(design.given), dict(design.poles),
                        design.changed, design.reason, model.controller.sample_time, scenarios, cases, search,
                        step_poles=None if design.step_poles is None or dict(design.step_poles) == dict(design.poles)
                        else dict(design.step_poles),
                        schedule=None if design.schedule is None else
                        tuple((dict(at), dict(c)) for at, c in zip(_corner_at(model), design.schedule)),
                        controller_model=dict(design.choices), process_noise=dict(design.process_noise))


def _corner_at(model) -> list[dict[str, str]]:
    """Each corner of the model's schedule as {parameter: "min" or "max"}."""
    sc = model.controller.schedule
    return [sc.corner_at(k) for k in range(sc.corners)]

class _Search:
    """The objective of the search: critical (scenario, plant) pairs, rho along the frozen
    trajectories, the simulated worst case from runs of the critical scenarios.  A candidate z is
    each output's poles (`design.poles` coordinates), then each free choice of the controller's model
    (`families.Choice`); the estimator's tuning, where the search had to change it, is held in
    `tuning` (params fields) like the other configuration's gains."""

    def __init__(self, runs: LoopRuns, outputs, cases, nominal_results, names, namers=(gain_symbol,),
                 free_model: bool = False):
        self.runs, self.outputs, self.names, self.namers = runs, outputs, tuple(names), tuple(namers)
        self.scale = {name: max(r.metrics["max_abs_error"].values()) or 1.0 for name, r in nominal_results.items()}
        self.critical: list[tuple[str, dict]] = []
        self.evaluations = 0
        self.rho_search = rho_search(runs.period)
        self.sizes = [r for _, r in outputs]      # an output's poles have r coordinates
        #: the fields every run of this search holds (the other configuration's gains; the estimator's
        #: tuning once `family_start` chose one)
        self.held = dict(runs.controller)
        m = runs.law.model
        spec = m.controller.model if free_model else None
        self.choices = tuple(Choice(n, lo, hi) for n, lo, hi in spec.choices) if spec is not None else ()
        values = {p.name: p.value for p in m.parameters}
        self.choice_start = [c.encode(values[c.name]) for c in self.choices]
        #: the estimator's process noise fields this search may scale (by group), and what it chose
        self.noise = _noise_groups(runs.law) if free_model else {}
        self.tuning: dict[str, float] = {}
        #: the params fields the search chose beside the poles (choices and tuning; set at its end)
        self.extras: dict[str, float] = {}
        #: the candidates of the family grid by their least worst rho on the critical set, and the
        #: estimator tunings tried (for what_limits)
        self.ranked: list[tuple[float, np.ndarray]] = []
        #: screening pairs that stopped the most candidates, most recent first
        self.first_pairs: list[tuple[str, dict]] = []
        self.tried: list[tuple[dict, float]] = []
        #: per scenario, the simulated worst case no candidate may exceed unpenalized (a free choice:
        #: its value at the start), and the worst cases of the last sweep
        self.bounds: dict[str, float] = {}
        self.swept: dict[str, float] = {}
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
        worst, runs = {}, {}
        for name, runner, *_ in self.runs.runs:
            if name not in self.names:
                continue
            costs = [(self._run_cost(runner, fields, changes), label, changes)
                     for label, changes in declared_plants(self.runs.law.model)]
            runs.update({(name, _plant_key(changes)): value for value, _, changes in costs})
            top = max(costs, key=lambda t: t[0])
            worst[name] = top[0]
            for pair in ((name, {}), (name, top[2])):
                if pair not in self.simulated:
                    self.simulated.append(pair)
        self.swept = worst
        #: each (scenario, plant key) run's cost in that sweep
        self.swept_runs = runs
        return float(np.mean(list(worst.values())))

    def _run_cost(self, runner, fields, changes) -> float:
        metrics = runner.run(controller=dict(self.held, **fields), plant=changes).metrics
        value = (max(metrics["max_abs_error"].values()) / self.scale[runner.scenario.name]
                 + 10 * metrics["saturated_fraction"] + 100 * metrics["fallback_fraction"] + 1000 * metrics["diverged"])
        return value if np.isfinite(value) else 1e6

    def split(self, z):
        out, k = [], 0
        for size, (_, r) in zip(self.sizes, self.outputs):
            out.append(decode_poles(z[k:k + size], r))
            k += size
        return out

    def chosen(self, z) -> dict[str, float]:
        """The choices of candidate z, rounded to three significant digits (as a record ships them)."""
        k = sum(self.sizes)
        return {c.name: c.rounded(c.decode(v)) for c, v in zip(self.choices, z[k:k + len(self.choices)])}

    def extras_text(self) -> str:
        """The choices and tuning the search made, for its reason (empty where it made none)."""
        if not self.extras:
            return ""
        return " (" + ", ".join(f"{k} = {v:.3g}" for k, v in self.extras.items()) + ")"

    def rho(self, fields) -> float:
        """The largest rho over the critical set, relative to each scenario's stability limit."""
        found = self.runs.pair_radii(self.critical, dict(self.held, **fields))
        return max(rho / self.limits[name] for (name, _), rho in zip(self.critical, found))

    def _wide_rho(self, fields) -> float:
        """For a search that started from the pole families (far from the given poles, whose critical
        plants say little about its own): the largest rho relative to its limit over every screening
        pair, THREADS pairs at a time, stopped once above rho_search."""
        pairs = self.screening_pairs()
        worst = 0.0
        for k in range(0, len(pairs), THREADS):
            part = pairs[k:k + THREADS]
            found = self.runs.pair_radii(part, dict(self.held, **fields))
            worst = max([worst] + [rho / self.limits[name] for (name, _), rho in zip(part, found)])
            if not worst < self.rho_search:
                break
        return worst

    def cost(self, fields, pairs=None, known=None) -> float:
        """The mean over the scenarios of each one's simulated worst case over its part of the simulated
        set (the nominal plant and the declared plants that were its worst in a sweep; or `pairs`),
        plus BOUND_WEIGHT x the excess of each over its bound (`bounds`: a free choice).  `known`
        (a sweep's `swept_runs` at these fields) gives the runs it has."""
        runners = {name: runner for name, runner, *_ in self.runs.runs}
        worst: dict[str, float] = {}
        for name, changes in self.simulated if pairs is None else pairs:
            value = (known or {}).get((name, _plant_key(changes)))
            if value is None:
                value = self._run_cost(runners[name], fields, changes)
            worst[name] = max(worst.get(name, 0.0), value)
        excess = sum(max(0.0, w - self.bounds[name]) for name, w in worst.items() if name in self.bounds)
        return float(np.mean(list(worst.values()))) + BOUND_WEIGHT * excess

    def _fields_of(self, z):
        """The params fields of candidate z: its gains and its choices.  Not filtered by the error
        ODE's sampled integrator chain (`gains.sampled_loop_stable`): that is exact only for a plant
        that is such a chain (where rho, the loop as it runs, finds the same).  For the hydraulic
        example it refused 70 of the 146 candidates the search evaluates, whose loop as it runs (rho on
        the critical plants, and after the search on every declared plant) is what decides, and the
        search's path to -42.7, -81 +- 255j for `_control` (bell's worst declared plant 0.68 mm where
        the filtered search stopped at 0.75) runs through them."""
        fields = {}
        for (name, r), values in zip(self.outputs, self.split(z)):
            coefficients = coefficients_from_poles(poles_of(values, r))
            fields.update({str(namer(name, j)): c for namer in self.namers for j, c in enumerate(coefficients)})
        k = sum(self.sizes)
        fields.update({c.name: c.decode(v) for c, v in zip(self.choices, z[k:k + len(self.choices)])})
        return fields

    def objective(self, z) -> float:
        self.evaluations += 1
        fields = self._fields_of(z)
        rho = self._wide_rho(fields) if self.ranked else self.rho(fields)
        if not rho < self.rho_search:
            return 1e3 * (1.0 + min(rho, 10.0))
        return self.cost(fields)

    def start(self, given):
        """The best start among the given poles with their real poles and their pairs slowed or sped up
        (`families.scaled_grid`), the choices where they start: the feasible candidate (rho below
        rho_search on the critical set) with the smallest simulated worst case; None where none is."""
        # the fastest first, until START_RUNS are feasible: `_best` simulates the fastest START_RUNS
        # feasible ones, so the rest need not be screened (the same start as screening them all)
        grid = sorted(scaled_grid(given, self.outputs, self.choice_start), key=self._speed)
        feasible = []
        for k in range(0, len(grid), 2 * THREADS):
            part = grid[k:k + 2 * THREADS]
            found = self.runs.screen([dict(self.held, **self._fields_of(z)) for z in part], self.critical,
                                     self.rho_search)
            feasible += [z for (_, passed), z in zip(found, part) if passed == len(self.critical)]
            if len(feasible) >= START_RUNS:
                break
        return self._best(feasible)

    def _speed(self, z) -> float:
        """Minus the sum of the log pole magnitudes of candidate z (the fastest first when sorted)."""
        return -sum(np.log(np.abs(poles_of(v, r))).sum() for v, (_, r) in zip(self.split(z), self.outputs))

    def _best(self, feasible):
        """Of feasible candidates, the fastest START_RUNS (largest pole magnitudes: the tracking they
        promise) are simulated; the best of them, or None."""
        if not feasible:
            return None
        fastest = sorted(feasible, key=self._speed)[:START_RUNS]
        costs = [self.objective(z) for z in fastest]
        return fastest[int(np.argmin(costs))]

    def family_start(self):
        """Where no scaling of the given poles is feasible: pole families over the bandwidths the loop
        can carry (`families.family_grid`).  Where the search has scenarios of both kinds, the
        families are screened on the full-state pairs first (the poles the plant and the law carry,
        whatever the estimator), and those that pass go on; then, for the estimator as tuned and, where
        none is feasible with it, for each of TUNING_FACTORS in turn (its process noise scaled by group:
        the states no sensor measures, the tops of the disturbance chains; the runs traced again
        with it), `_verified_start` screens them on every screening pair, varies the choices of the
        best and verifies one on every declared plant.  The first tuning that gives a verified
        candidate is kept (`tuning`, held from then on).  The verified candidate, or None (the runs
        and held fields as they were; `ranked` and `tried` say what came closest)."""
        m = self.runs.law.model
        lags = [u.lag.max for u in m.inputs if u.lag is not None]
        bounds = bandwidth_bounds(m.controller.sample_time, max(lags, default=0.0),
                                  min(sc.duration for sc in m.scenarios if sc.name in self.names))
        grid = family_grid(self.outputs, bounds, self.choice_start)
        measured = {sc.name for sc in m.scenarios if sc.sensors}
        full = [p for p in self.screening_pairs() if p[0] not in measured]
        if full and len(full) < len(self.screening_pairs()):
            carried = [z for _, passed, z in self._screened(grid, full) if passed == len(full)]
            grid = carried or grid
        base = dict(self.held)
        tunings = [{}]
        if measured & set(self.names):
            for factors in TUNING_FACTORS:
                tuning = {f: v * k for group, k in zip(("states", "measured", "disturbances"), factors)
                          for f, v in self.noise.get(group, {}).items() if k != 1}
                if tuning and tuning not in [t for _, t in tunings[1:]]:
                    tunings.append((factors, tuning))
        for entry in tunings:
            if entry:
                factors, tuning = entry
                self.held = dict(base, **tuning)
                self.runs.retrace(dict(self.held, **self._fields_of(grid[0])))
                self.limits = self.runs.limits()
            best = self._verified_start(grid)
            if best is not None:
                self.tuning = entry[1] if entry else {}
                return best
            if entry:
                self.tried.append((dict(zip(("states", "measured", "disturbances"), factors)), self.ranked[0][0]))
        if self.tried:
            best = self._joint_tuning(base)
            if best is not None:
                return best
        self.held = base
        self.runs.retrace(base)
        self.limits = self.runs.limits()
        return None

    def _joint_tuning(self, base):
        """Where no tuning of TUNING_FACTORS gives a feasible start: the poles, the choices and the
        estimator's process noise by group (log10 factors) moved together, from the tuning and the
        family candidate that came closest, by Nelder-Mead on the largest rho over the screening
        pairs (the runs traced again at each point: the noise shapes the gains frozen along them),
        JOINT_EVALUATIONS at most; the point found is then verified as a start.  None where it is
        not feasible."""
        from scipy.optimize import minimize
        groups = [g for g in ("states", "measured", "disturbances") if self.noise.get(g)]
        start_factors, _ = min(self.tried, key=lambda t: t[1])
        z0 = np.concatenate([self.ranked[0][1], [math.log10(start_factors[g]) for g in groups]])
        n = len(z0) - len(groups)

        def tuning_of(z):
            return {f: v * 10.0 ** z[n + k] for k, g in enumerate(groups) for f, v in self.noise[g].items()}

        def worst(z):
            self.evaluations += 1
            self.held = dict(base, **tuning_of(z))
            fields = self._fields_of(z[:n])
            self.runs.retrace(dict(self.held, **fields))
            self.limits = self.runs.limits()
            pairs = self.screening_pairs()
            found = self.runs.pair_radii(pairs, dict(self.held, **fields))
            return max(rho / self.limits[name] for (name, _), rho in zip(pairs, found))
        simplex = [z0] + [z0 + np.eye(len(z0))[k] * (0.5 if k >= n else 0.05 * (abs(z0[k]) or 1.0))
                          for k in range(len(z0))]
        result = minimize(worst, z0, method="Nelder-Mead",
                          options={"maxfev": JOINT_EVALUATIONS, "initial_simplex": np.array(simplex),
                                   "xatol": 1e-3, "fatol": 1e-5})
        if not result.fun < max(self.rho_search, RHO_STABLE_SEARCH):
            self.tried.append(({g: 10.0 ** result.x[n + k] for k, g in enumerate(groups)}, float(result.fun)))
            return None
        tuning = tuning_of(result.x)
        self.held = dict(base, **tuning)
        if self.rho_search < RHO_STABLE_SEARCH and not result.fun < self.rho_search:
            self.rho_search = RHO_STABLE_SEARCH
        if not self._verified(result.x[:n]):
            return None
        self.tuning = tuning
        return result.x[:n]

    def _verified_start(self, grid):
        """The best candidate of `grid` feasible on the screening pairs and verified on every declared
        plant (see `family_start`): `grid` is screened in its order until START_RUNS candidates pass
        every pair; where none does, the choices of the best RANKED are varied (`choice_grid`).
        Screened against RHO_STABLE_SEARCH: where none keeps the margin of rho_search, the search goes
        on with the thinner one (`rho_search` lowered to it: a plant whose loop decays slowly at rest,
        a friction holding a piston, has no faster mode to give)."""
        margin = self.rho_search
        for _ in range(START_ROUNDS):
            self.rho_search = max(margin, RHO_STABLE_SEARCH)
            ranked = self._screened(grid, enough=START_RUNS)
            complete = len(self.screening_pairs())
            if self.choices and not any(passed == complete for _, passed, _ in ranked):
                top = [z for *_, z in ranked[:RANKED]]
                ranked = self._ranked(ranked + self._screened(choice_grid(top, sum(self.sizes), self.choices,
                                                                          self._choice_values()), enough=START_RUNS))
            self.ranked = [(ratio, z) for ratio, _, z in ranked]
            feasible = [(ratio, z) for ratio, passed, z in ranked if passed == complete]
            comfortable = [z for ratio, z in feasible if ratio < margin]
            self.rho_search = margin if comfortable or not feasible else RHO_STABLE_SEARCH
            best = self._best(comfortable or [z for _, z in feasible])
            if best is None or self._verified(best):
                return best
        self.rho_search = margin
        return None

    @staticmethod
    def _ranked(found):
        """Candidates that passed more screening pairs first, then the least worst rho."""
        return sorted(found, key=lambda t: (-t[1], t[0]))

    def _screened(self, grid, pairs=None, enough: int | None = None) -> list[tuple[float, int, np.ndarray]]:
        """(worst rho relative to its limit, screening pairs passed, candidate) of each, best first
        (`LoopRuns.screen`: a candidate stops at its first pair above rho_search) on `pairs` (default:
        `screening_pairs`); with `enough`, in chunks in the grid's order until that many passed every
        pair (the rest not evaluated).  The pair that stopped most of them is screened first from
        then on."""
        pairs = pairs if pairs is not None else self.screening_pairs()
        found, evaluated = [], []
        chunk = len(grid) if enough is None else 2 * THREADS
        for k in range(0, len(grid), chunk):
            part = grid[k:k + chunk]
            found += self.runs.screen([dict(self.held, **self._fields_of(z)) for z in part], pairs, self.rho_search)
            evaluated += part
            if enough is not None and sum(passed == len(pairs) for _, passed in found) >= enough:
                break
        grid = evaluated
        stops = [pairs[passed] for _, passed in found if passed < len(pairs)]
        if stops:
            first = max(pairs, key=lambda p: (stops.count(p), -pairs.index(p)))
            self.first_pairs = [first] + [p for p in self.first_pairs if p != first]
        return self._ranked([(ratio, passed, z) for (ratio, passed), z in zip(found, grid)])

    def screening_pairs(self) -> list[tuple[str, dict]]:
        """The pairs that stopped the most candidates of earlier screenings, the critical pairs, then
        each of the search's scenarios on the plants at the box's extremes: every uncertain quantity
        at its min, at its max, and each declared lag at its max alone (a start far from the given
        poles meets other limits than they did: faster poles the lag, slower ones a friction)."""
        uncertain = uncertain_parameters(self.runs.law.model)
        if len(uncertain) <= SCREEN_CORNERS:      # a small box: every corner
            extremes = [dict(zip([p.name for p in uncertain], values))
                        for values in itertools.product(*[(p.min, p.max) for p in uncertain])]
        else:
            extremes = [{p.name: p.min for p in uncertain}, {p.name: p.max for p in uncertain}]
        extremes += [{p.name: p.max} for p in uncertain if p.floor is not None and not p.discrete]
        pairs = []
        for pair in list(self.first_pairs) + list(self.critical) + [(n, c) for n in self.names for c in extremes]:
            if pair[1] is not None and pair not in pairs:
                pairs.append(pair)
        return pairs

    def _verified(self, z) -> bool:
        """Is candidate z stable on every declared plant of the search's scenarios, with the runs traced
        again at it?  Where not, the worst failing pairs join the critical set."""
        self.runs.retrace(dict(self.held, **self._fields_of(z)))
        self.limits = self.runs.limits()
        cases = [_part(c, self.names) for c in declared_cases(self.runs, internal=False)]
        self.watch(cases)      # stable or not, its worst pairs are where the search must look
        return all(c.stable for c in cases)

    def _choice_values(self):
        values = {p.name: p.value for p in self.runs.law.model.parameters}
        return [values[c.name] for c in self.choices]

    def minimize(self, z0):
        """Nelder-Mead from z0 (MAX_EVALUATIONS), kept where it improves: the initial simplex is SciPy's
        own for the poles (5 % of each coordinate) and a step of CHOICE_STEP for each choice (SciPy's
        would barely move a choice that starts at the middle of its range, logit 0)."""
        from scipy.optimize import minimize
        best = self.objective(z0)
        simplex = [np.asarray(z0, dtype=float)]
        for k in range(len(z0)):
            y = np.array(z0, dtype=float)
            if k >= sum(self.sizes):
                y[k] += CHOICE_STEP
            else:
                y[k] = 1.05 * y[k] if y[k] != 0 else 0.00025
            simplex.append(y)
        result = minimize(self.objective, z0, method="Nelder-Mead",
                          options={"maxfev": MAX_EVALUATIONS, "xatol": 1e-2, "fatol": 1e-3,
                                   "initial_simplex": np.array(simplex)})
        return result.x if result.fun <= best else z0


def _plant_key(changes: Mapping[str, float]) -> tuple:
    """A declared plant's parameter changes as a dictionary key."""
    return tuple(sorted(changes.items()))


def _noise_groups(law) -> dict[str, dict[str, float]]:
    """The EKF's process noise fields the design may scale, by group: "states" (those no sensor
    measures directly: the model is all that carries them), "measured" (the others) and
    "disturbances" (the top of each
    chain: the observer's bandwidth); empty without an EKF."""
    from synth.symbolic.estimator import estimator_of
    design = estimator_of(law) if law.model.measurements else None
    if design is None or design.kind != "ekf":
        return {}
    nx = len(law.model.states)
    estimated = {i for _, i, _, _ in design.parameters_estimated}
    states = {f: v for i, (f, v) in enumerate(design.process_noise[:nx]) if design.z_from_meas[i] is None and v > 0}
    lagged = {i for _, i, _ in design.lags}
    chains = {f: v for i, (f, v) in enumerate(design.process_noise)
              if i >= nx and i not in estimated and i not in lagged and v > 0}
    measured = {f: v for i, (f, v) in enumerate(design.process_noise[:nx]) if design.z_from_meas[i] is not None
                and v > 0}
    return {k: v for k, v in (("states", states), ("measured", measured), ("disturbances", chains)) if v}
