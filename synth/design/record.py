"""The design file: the poles `synth design` chose, what it verified, and the model it was made for.

`synth design MODEL.yaml` writes `MODEL.design.yaml` beside the model (meant to be committed
with it); a build reads it and ships its poles while the digest it names is the model's
(`loader.document_digest`: comments and layout aside, the model file as it was designed).
Nothing in the file is recomputed by the build, so a build is a function of the files in the
repository: the C carries the recorded poles' exact gains, the report and manifest the recorded
table.  The file is YAML written by `record_text` (pure) and read back by `read_record`, with
every error located in it.

Example:
    >>> r = DesignRecord("m.yaml", "sha256:00", "0.1.0", {"y": (-2+0j, -3+0j)}, {"y": (-2+0j, -3+0j)},
    ...                  False, "kept", 0.1, ("rest",), (RecordedCase("nominal", {}, {"rest": 0.8361}, "stable"),))
    >>> read_record_text(record_text(r), "m.design.yaml") == r
    True
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from synth.model.numbers import key_text, number_text, pole_text, string_text
from synth.errors import SynthError
from synth.model.model import key_line

#: the suffix of a design file, beside its model: examples/hydraulic_cylinder.design.yaml
SUFFIX = ".design.yaml"
KEYS = ("design_of", "model_digest", "synth", "given_poles", "poles", "changed", "reason", "sample_time",
        "scenarios", "plants", "step_poles", "schedule", "controller_model", "process_noise", "search")
#: keys a design file may leave out
OPTIONAL = ("step_poles", "schedule", "controller_model", "process_noise", "search")
VERDICTS = ("stable", "marginal", "unstable")


class DesignError(SynthError):
    """A design file that is malformed, or made for another model."""


@dataclass(frozen=True)
class RecordedCase:
    """One declared plant as `synth design` verified it: rho per scenario (4 decimals) and the verdict."""
    label: str
    parameters: Mapping[str, float]
    rho: Mapping[str, float | None]
    verdict: str


@dataclass(frozen=True)
class DesignRecord:
    """The content of a design file (`path` and `lines` say where it was read from)."""
    model_file: str
    model_digest: str
    synth_version: str
    given: Mapping[str, tuple[complex, ...]]
    poles: Mapping[str, tuple[complex, ...]]
    changed: bool
    reason: str
    sample_time: float
    scenarios: tuple[str, ...]
    cases: tuple[RecordedCase, ...]
    search: Mapping[str, float] = field(default_factory=dict)
    #: the poles of `<name>_step` where they differ from the full-state configuration's (None: `poles`)
    step_poles: Mapping[str, tuple[complex, ...]] | None = None
    #: a model with controller.schedule: per corner, in its order, ({parameter: "min" | "max"}, the
    #: poles of `<name>_step` there)
    schedule: tuple[tuple[Mapping[str, str], Mapping[str, tuple[complex, ...]]], ...] | None = None
    #: the values the design chose for the controller's model's free parameters (controller.model)
    controller_model: Mapping[str, float] = field(default_factory=dict)
    #: the estimator's process noise the design chose, by the state or disturbance it is declared under
    process_noise: Mapping[str, float] = field(default_factory=dict)
    path: str = field(default="", compare=False)
    lines: Mapping[str, int] = field(default_factory=dict, compare=False, repr=False)

    def where(self, key: str) -> dict[str, Any]:
        return {"file": self.path or None, "line": key_line(self.lines, key), "key": key}


def design_path(model_source: str) -> Path | None:
    """Where the design file of a model file lives (None for a model that has no file)."""
    if not model_source or model_source.startswith("<"):
        return None
    path = Path(model_source)
    stem = path.name[:-len(path.suffix)] if path.suffix in (".yaml", ".yml") else path.name
    return path.with_name(stem + SUFFIX)


def _number(v: float | None) -> str:
    return "null" if v is None or not math.isfinite(v) else number_text(v)


def _shown(text: str) -> str:
    """Text for a comment line: as `string_text` escapes it, without the quotes."""
    return string_text(text)[1:-1]


def _poles(poles: Mapping[str, tuple[complex, ...]], indent: str) -> list[str]:
    return [f"{indent}{key_text(name)}: [{', '.join(pole_text(p) for p in values)}]" for name, values in poles.items()]


def _flow(mapping: Mapping[str, Any]) -> str:
    return "{" + ", ".join(f"{key_text(k)}: {_number(v) if not isinstance(v, str) else string_text(v)}"
                           for k, v in mapping.items()) + "}"


def record_text(r: DesignRecord) -> str:
    """The design file's text (deterministic: the same record, the same bytes)."""
    lines = [
        f"# The design of {_shown(r.model_file)}: the poles `synth {_shown(r.model_file)}` ships, chosen by",
        f"# `synth design {_shown(r.model_file)}` (synth {_shown(r.synth_version)}).  Commit this file beside "
        "the model.",
        "# A build ships these poles while model_digest is the model's (comments and layout do not",
        "# count); after a change to the model, run `synth design` again.  Every build verifies the",
        "# poles on every declared plant itself; `plants` is what the design verified.",
        f"design_of: {string_text(r.model_file)}",
        f"model_digest: {string_text(r.model_digest)}",
        f"synth: {string_text(r.synth_version)}",
        "given_poles:", *_poles(r.given, "  "),
        "poles:", *_poles(r.poles, "  "),
        f"changed: {'true' if r.changed else 'false'}",
        f"reason: {string_text(r.reason)}",
        f"sample_time: {_number(r.sample_time)}",
        f"scenarios: [{', '.join(string_text(s) for s in r.scenarios)}]",
        "plants:",
    ]
    for c in r.cases:
        lines += [f"  - plant: {string_text(c.label)}",
                  f"    parameters: {_flow(c.parameters)}",
                  f"    rho: {_flow(c.rho)}",
                  f"    verdict: {c.verdict}"]
    if r.step_poles is not None:
        lines += ["step_poles:", *_poles(r.step_poles, "  ")]
    if r.schedule is not None:
        lines.append("schedule:")
        for at, poles in r.schedule:
            lines += [f"  - at: {{{', '.join(f'{key_text(k)}: {v}' for k, v in at.items())}}}", *_poles(poles, "    ")]
    if r.controller_model:
        lines.append(f"controller_model: {_flow(r.controller_model)}")
    if r.process_noise:
        lines.append(f"process_noise: {_flow(r.process_noise)}")
    if r.search:
        lines.append(f"search: {_flow(r.search)}")
    return "\n".join(lines) + "\n"


def read_record(path: str | Path) -> DesignRecord:
    """The design file at `path` (DesignError, located, where it cannot be read or is malformed)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc)
        raise DesignError(f"cannot read the design file: {reason}", file=str(path), line=1, key="file") from None
    return read_record_text(text, str(path))


def read_record_text(text: str, file: str) -> DesignRecord:
    """A design file's text as a DesignRecord; every error names the line of the key."""
    from synth.model.loader import parse_document
    from synth.model.model import pole_value
    try:
        data, lines = parse_document(text, file, "the design file")
    except SynthError as exc:
        raise DesignError(exc.message, file=exc.file, line=exc.line, key=exc.key) from None

    def err(key: str) -> dict[str, Any]:
        return {"file": file, "line": key_line(lines, key) or 1, "key": key}

    for k in data:
        if k not in KEYS:
            raise DesignError(f"unknown key '{k}' (allowed: {', '.join(KEYS)})", **err(k))
    for k in KEYS:
        if k not in data and k not in OPTIONAL:
            raise DesignError(f"the design file has no '{k}' (write it again with `synth design`)", **err(k))

    def text_of(key: str) -> str:
        if not isinstance(data[key], str):
            raise DesignError("expected a string", **err(key))
        return data[key]

    def number(value, key: str, allow_none: bool = False) -> float | None:
        if value is None and allow_none:
            return None
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise DesignError(f"{value!r} is not a finite number", **err(key))
        return float(value)

    def poles(key: str, raw=None) -> dict[str, tuple[complex, ...]]:
        raw = data[key] if raw is None else raw
        if not isinstance(raw, dict) or not raw:
            raise DesignError("expected a mapping output -> list of poles", **err(key))
        out = {}
        for name, values in raw.items():
            if not isinstance(values, list) or not values:
                raise DesignError("expected a non-empty list of poles", **err(f"{key}.{name}"))
            try:
                out[name] = tuple(pole_value(v, err(f"{key}.{name}.{i}")) for i, v in enumerate(values))
            except SynthError as exc:
                raise DesignError(exc.message, file=exc.file, line=exc.line, key=exc.key) from None
        return out

    def flow(value, key: str, allow_none: bool = False) -> dict[str, float | None]:
        if not isinstance(value, dict):
            raise DesignError("expected a mapping", **err(key))
        return {str(k): number(v, f"{key}.{k}", allow_none) for k, v in value.items()}

    if not isinstance(data["changed"], bool):
        raise DesignError("expected true or false", **err("changed"))
    scenarios = data["scenarios"]
    if not isinstance(scenarios, list) or not all(isinstance(s, str) for s in scenarios):
        raise DesignError("expected a list of scenario names", **err("scenarios"))
    if not isinstance(data["plants"], list):
        raise DesignError("expected a list of plants", **err("plants"))
    cases = []
    for i, c in enumerate(data["plants"]):
        key = f"plants.{i}"
        if not isinstance(c, dict) or set(c) != {"plant", "parameters", "rho", "verdict"}:
            raise DesignError("expected plant, parameters, rho and verdict", **err(key))
        if c["verdict"] not in VERDICTS:
            raise DesignError(f"verdict must be one of {', '.join(VERDICTS)}", **err(f"{key}.verdict"))
        if not isinstance(c["plant"], str):
            raise DesignError("expected a string", **err(f"{key}.plant"))
        cases.append(RecordedCase(c["plant"], flow(c["parameters"], f"{key}.parameters"),
                                  flow(c["rho"], f"{key}.rho", allow_none=True), c["verdict"]))
    search = flow(data.get("search") or {}, "search")
    controller_model = flow(data.get("controller_model") or {}, "controller_model")
    process_noise = flow(data.get("process_noise") or {}, "process_noise")
    schedule = None
    if "schedule" in data:
        if not isinstance(data["schedule"], list) or not data["schedule"]:
            raise DesignError("expected a list of corners, each {at: {parameter: min|max}, <output>: [poles]}",
                              **err("schedule"))
        schedule = []
        for i, c in enumerate(data["schedule"]):
            key = f"schedule.{i}"
            at = c.get("at") if isinstance(c, dict) else None
            if not isinstance(at, dict) or not at or not all(v in ("min", "max") for v in at.values()):
                raise DesignError("expected at: {parameter: min|max, ...} and the poles per output", **err(key))
            schedule.append(({str(k): v for k, v in at.items()},
                             poles(key, {k: v for k, v in c.items() if k != "at"})))
        schedule = tuple(schedule)
    sample_time = number(data["sample_time"], "sample_time")
    if sample_time <= 0:
        raise DesignError("sample_time must be positive", **err("sample_time"))
    return DesignRecord(text_of("design_of"), text_of("model_digest"), text_of("synth"), poles("given_poles"),
                        poles("poles"), data["changed"], text_of("reason"), sample_time, tuple(scenarios),
                        tuple(cases), search, poles("step_poles") if "step_poles" in data else None,
                        schedule, controller_model, process_noise, path=file, lines=lines)


def write_record(record: DesignRecord, path: str | Path) -> Path:
    """Write the design file all or nothing (a temporary file beside it, then a rename)."""
    from synth.files import staged
    path = Path(path)
    try:
        with staged(path) as tmp:
            tmp.write_text(record_text(record), encoding="utf-8", newline="\n")
    except OSError as exc:
        raise DesignError(f"cannot write the design file: {exc.strerror or exc}", file=str(path), line=1,
                          key="output") from None
    return path
