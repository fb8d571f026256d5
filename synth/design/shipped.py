"""The law a build ships: the poles recorded by `synth design` where the model has a current design
file, else the model's own.  Nothing is searched or simulated here: what is shipped is a function
of the model file and its design file only.

Example:
    >>> from synth import load_model
    >>> shipped = shipped_law(load_model("tests/models/uncertain_double_integrator.yaml"))
    >>> shipped.source, shipped.law.analysis.gains.coefficients
    ('given', ((6.0, 5.0),))
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Mapping

from synth.model.numbers import poles_line
from synth.design.record import DesignError, DesignRecord, design_path, read_record
from synth.errors import SynthError
from synth.symbolic.gains import coefficients_from_poles
from synth.symbolic.law import ControlLaw


@dataclass(frozen=True)
class Shipped:
    """The law a build ships and where its poles come from: `record` (a current design file) or the
    model itself; `path` is the design file (whether it exists or not; None without a model file);
    `stale` is the message of a design file made for another version of the model, where one was
    set aside (`shipped_law(..., stale="given")`)."""
    law: ControlLaw
    record: DesignRecord | None
    path: Path | None
    given: Mapping[str, tuple[complex, ...]] | None
    stale: str | None = None

    @property
    def source(self) -> str:
        """"recorded" (poles from the design file), "given" (the model's poles) or "coefficients"."""
        if self.record is not None:
            return "recorded"
        return "given" if self.given is not None else "coefficients"

    def poles_text(self) -> str:
        """The shipped poles, output by output."""
        return poles_text(self.law.analysis)

    def text(self) -> str:
        """Which poles are shipped and why, in one line."""
        return shipped_text(self.law.analysis, self.record, self.path, self.given)

    def data(self) -> dict[str, Any]:
        """The manifest's `design`: where the poles come from and, for a recorded design, what it
        verified (the design file's own table: the same bytes on every machine)."""
        def poles(ps):
            return None if ps is None else {n: [[p.real, p.imag] for p in v] for n, v in ps.items()}
        out: dict[str, Any] = {"source": self.source, "file": self.path.name if self.path else None,
                               "given_poles": poles(self.given)}
        gains = self.law.analysis.gains
        if gains is not None and gains.poles is not None:
            out["poles"] = poles({o.name: p for o, p in zip(self.law.analysis.outputs, gains.poles)})
        if gains is not None and gains.step_poles is not None:
            out["step_poles"] = poles({o.name: p for o, p in zip(self.law.analysis.outputs, gains.step_poles)})
        if gains is not None and gains.schedule_poles is not None:
            sc = self.law.model.controller.schedule
            out["schedule"] = {"over": list(sc.over),
                               "corners": [{"at": sc.corner_label(k),
                                            "poles": poles({o.name: p for o, p in zip(self.law.analysis.outputs, c)})}
                                           for k, c in enumerate(gains.schedule_poles)]}
        r = self.record
        if r is not None:
            out.update({"model_digest": r.model_digest, "synth": r.synth_version, "changed": r.changed,
                        "reason": r.reason, "sample_time": r.sample_time, "scenarios": list(r.scenarios),
                        "verified": [{"plant": c.label, "parameters": dict(c.parameters), "rho": dict(c.rho),
                                      "verdict": c.verdict} for c in r.cases],
                        "search": dict(r.search)})
        out["verification"] = ("every build verifies the shipped poles on every declared plant before it writes "
                               "(the sampled loop as it runs) and refuses poles unstable on one")
        return out


def poles_text(analysis) -> str:
    """The poles of an analysis, output by output (`y: [-89.5, -89+89j, -89-89j]`)."""
    poles = analysis.gains.poles if analysis.gains else None
    if poles is None:
        return "the model's coefficients"
    names = [o.name for o in analysis.outputs]

    def shown(sets):
        return poles_line(dict(zip(names, sets)))
    if analysis.gains.schedule_poles is not None:
        sc = analysis.model.controller.schedule
        corners = ", ".join(f"{shown(c)} at {sc.corner_label(k)}" for k, c in enumerate(analysis.gains.schedule_poles))
        return f"{shown(poles)} in _control (full state), in _step scheduled on {', '.join(sc.over)}: {corners}"
    if analysis.gains.step_poles is None:
        return shown(poles)
    return f"{shown(poles)} in _control (full state), {shown(analysis.gains.step_poles)} in _step (measurements)"


def shipped_text(analysis, record, path, given) -> str:
    """Which poles a build ships and why, in one line."""
    if record is not None:
        kept = "" if record.changed else ", the model's own"
        return f"poles {poles_text(analysis)}{kept} (recorded by `synth design` in {path})"
    return f"poles {poles_text(analysis)} (the model's own; no design recorded)" if given else \
        "the model's coefficients"


#: `shipped_law(record=...)` not given: the design file beside the model is read
_READ = object()


def shipped_law(model, stale: str = "error", record=_READ) -> Shipped:
    """The law of `model` with the poles a build ships.  A design file beside the model that was made
    for another version of it raises DesignError (`stale="error"`, what a build does) or is set aside
    with a message in `Shipped.stale` (`stale="given"`, what `synth analyze` does).  `record` is the
    design already read (a sweep's workers get it with the model's text), None for none."""
    path, record, given, message = _record_of(model, stale, record)
    if record is None:
        from synth.symbolic.analysis import analyze
        from synth.symbolic.law import derive_law
        return Shipped(derive_law(analyze(model)), record, path, given, message)
    return Shipped(designed_law(model, **_design_values(record, given)), record, path, given, message)


def shipped_model(model, stale: str = "error", record=_READ):
    """(the model with the poles a build ships, the design record or None, the design file's path,
    the model's own poles, the message of a stale record set aside): `shipped_law` before the law."""
    path, record, given, message = _record_of(model, stale, record)
    if record is not None:
        model = designed_model(model, **_design_values(record, given))
    return model, record, path, given, message


def _record_of(model, stale: str, record):
    """(the design file's path, its record that holds for `model` or None, the model's own poles, the
    message of a stale record set aside)."""
    path = design_path(model.source)
    ctl = model.controller
    given = dict(ctl.poles) if ctl is not None and ctl.poles is not None else None
    message = None
    if record is _READ:
        record = read_record(path) if path is not None and path.is_file() else None
    if record is not None:
        try:
            check_record(record, model)
        except DesignError as exc:
            if stale == "error" or not getattr(exc, "stale", False):
                raise
            record, message = None, str(exc)
    return path, record, given, message


def _design_values(record: DesignRecord, given) -> dict:
    """A record's values as `designed_model` takes them."""
    return {"poles": {n: tuple(record.poles[n]) for n in given},
            "step_poles": None if record.step_poles is None else {n: tuple(record.step_poles[n]) for n in given},
            "schedule": None if record.schedule is None else tuple({n: tuple(c[n]) for n in given}
                                                                    for _, c in record.schedule),
            "choices": record.controller_model, "process_noise": record.process_noise}


def designed_law(model, poles, step_poles=None, schedule=None, choices=None, process_noise=None, law=None):
    """The one way to give a law a design's values (the shipped law, the design's search, its
    record): the law of `designed_model(model, ...)`.  `law`, the law of `model` already derived,
    lets poles alone (no `_step` poles of their own, no schedule, no choices, no process noise, a law
    without step gains) patch its gains (`poles.with_poles`: the analysis does not depend on the
    poles, so the law is the same without analyzing again)."""
    own_step = step_poles is not None and dict(step_poles) != dict(poles)
    if law is not None and schedule is None and not choices and not process_noise and not own_step \
            and not law.step_gains:
        from synth.design.poles import with_poles
        return with_poles(law, poles)
    from synth.symbolic.analysis import analyze
    from synth.symbolic.law import derive_law
    return derive_law(analyze(designed_model(model, poles, step_poles if own_step else None, schedule,
                                             choices, process_noise)))


def designed_model(model, poles, step_poles=None, schedule=None, choices=None, process_noise=None):
    """The model with a design's values: its poles, `_step`'s own (None: the model's), the poles at
    each corner of the model's schedule (None: the model's), the controller's model's free parameters
    and the estimator's process noise it chose (by the state or disturbance they are declared
    under).  The one place a design reaches a model: `shipped_model` applies a record with it, the
    search a design it found."""
    ctl = model.controller
    ctl = replace(ctl, poles={n: tuple(p) for n, p in poles.items()},
                  step_poles=ctl.step_poles if step_poles is None else {n: tuple(p) for n, p in step_poles.items()},
                  schedule=ctl.schedule if schedule is None else replace(ctl.schedule, step_poles=tuple(schedule)))
    changes = {}
    if choices:
        spec = ctl.model
        ctl = replace(ctl, model=replace(spec, parameters=tuple((n, choices.get(n, v)) for n, v in spec.parameters)))
        changes["parameters"] = tuple(replace(p, value=choices[p.name]) if p.name in choices else p
                                      for p in model.parameters)
    if process_noise:
        est = model.estimator
        changes["estimator"] = replace(est, process_noise=dict(est.process_noise, **process_noise))
    return replace(model, controller=ctl, **changes)


def check_record(record: DesignRecord, model) -> None:
    """A design file applies to `model`: made for its digest, poles for its outputs, as many per
    output as the model gives, stable and in conjugate pairs (DesignError, located in the file)."""
    ctl = model.controller
    if ctl is None or ctl.poles is None:
        raise DesignError("the model gives no poles (controller.poles), so a design of its poles does not apply: "
                          f"give poles or delete {record.path}", **record.where("poles"))
    if record.model_digest != model.digest:
        exc = DesignError(f"this design was made for another version of {record.model_file} (the model changed "
                          f"since `synth design`): run `synth design {model.source}` again, or delete "
                          f"{record.path} to ship the model's own poles", **record.where("model_digest"))
        exc.stale = True
        raise exc
    sections = [("poles", record.poles)]
    if record.step_poles is not None:
        if not model.measurements:
            raise DesignError("step_poles are the gains of <name>_step, but the model has no measurements",
                              **record.where("step_poles"))
        sections.append(("step_poles", record.step_poles))
    if record.step_poles is not None and ctl.schedule is not None:
        raise DesignError("step_poles, but the model schedules the gains of <name>_step (controller.schedule): "
                          "run `synth design` again", **record.where("step_poles"))
    if record.schedule is not None:
        sc = ctl.schedule
        if sc is None:
            raise DesignError("a schedule, but the model gives none (controller.schedule): run `synth design` again",
                              **record.where("schedule"))
        if len(record.schedule) != sc.corners:
            raise DesignError(f"{len(record.schedule)} corners, the model's schedule over {', '.join(sc.over)} has "
                              f"{sc.corners}", **record.where("schedule"))
        for k, (at, poles) in enumerate(record.schedule):
            if dict(at) != sc.corner_at(k):
                raise DesignError(f"corner {k} is at {sc.corner_label(k)}, not "
                                  f"{', '.join(f'{n} {v}' for n, v in at.items())}", **record.where(f"schedule.{k}"))
            sections.append((f"schedule.{k}", poles))
    _check_choices(record, model)
    for key, poles in sections:
        if set(poles) != set(ctl.poles):
            raise DesignError(f"{key} for {', '.join(sorted(poles))}, but the model's outputs with poles are "
                              f"{', '.join(sorted(ctl.poles))}", **record.where(key))
        for name, values in poles.items():
            if len(values) != len(ctl.poles[name]):
                raise DesignError(f"{len(values)} poles for '{name}', the model gives {len(ctl.poles[name])}",
                                  **record.where(f"{key}.{name}"))
            try:
                coefficients_from_poles(values)
            except SynthError as exc:
                raise DesignError(exc.message, **record.where(f"{key}.{name}")) from None


def _check_choices(record: DesignRecord, model) -> None:
    """The record's controller_model values are the model's free choices, inside their ranges; its
    process_noise names the estimator's states and disturbances, each a positive number."""
    spec = model.controller.model
    ranges = {n: (lo, hi) for n, lo, hi in (spec.choices if spec is not None else ())}
    for name, value in record.controller_model.items():
        if name not in ranges:
            raise DesignError(f"'{name}' is not a parameter the model lets synth design choose (controller.model "
                              "with min and max): run `synth design` again", **record.where(f"controller_model.{name}"))
        lo, hi = ranges[name]
        if not lo <= value <= hi:
            raise DesignError(f"{value:g} is outside the model's range [{lo:g}, {hi:g}]",
                              **record.where(f"controller_model.{name}"))
    if record.process_noise and (model.estimator is None or not model.measurements):
        raise DesignError("process noise, but the model has no estimator", **record.where("process_noise"))
    names = {v.name for v in model.states} | {d.name for d in model.disturbances}
    for name, value in record.process_noise.items():
        if name not in names:
            raise DesignError(f"'{name}' is no state or disturbance of the model", **record.where(f"process_noise.{name}"))
        if not value > 0:
            raise DesignError("a process noise is positive", **record.where(f"process_noise.{name}"))
