"""Loader: model.yaml text -> Model, with every error located by file, line and key.

The YAML is composed into nodes (not loaded straight to Python objects) so that
each key keeps its line; the schema below is strict: unknown sections and keys
are errors, except `check_*` keys in state and disturbance mappings.

Example:
    >>> text = '''
    ... name: lag
    ... states: {x: position}
    ... inputs: {u: {min: -1, max: 1}}
    ... outputs: {y: x}
    ... parameters: {a: 2.0}
    ... dynamics: {x: -a*x + u}
    ... '''
    >>> load_model_text(text, "lag.yaml").dynamics
    (-a*x + u,)
"""
from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import sympy
import yaml

from synth.errors import ModelError, SynthError
from synth.model.expressions import parse_expression, symbol
from synth.model.dimensions import check_units
from synth.model.mechanics import check_mass_matrix, lagrange_accelerations, sample_coordinates, solve_mass_matrix
from synth.model.units import UnitError, is_quantity, parse_unit, quantity_value, split_quantity
from synth.model.schema import keys
from synth.model.model import (Actuator, ControllerModel, DeclaredRange, EstimatorSpec, InputFallback, Limit,
                               Measurement, Model, Named,
                               Parameter, Plant, Scenario, Sensor, Variable, check_identifier, check_model,
                               controller_from_mapping, inline_definitions, key_line, order_definitions,
                               parameter_value, pole_value)

# the keys each section accepts: model.schema, which says what each means (the docs' reference)
TOP_KEYS = keys("")
REQUIRED = ("name", "inputs", "outputs")
MECHANICS_KEYS = keys("mechanics")
VARIABLE_KEYS = keys("states.<name>")
SCENARIO_KEYS = keys("scenarios.<name>")
INPUT_KEYS = keys("inputs.<name>")
FALLBACK_KEYS = keys("inputs.<name>.fallback")
FALLBACK_ACTIONS = ("hold", "close", "rate")
RANGE_KEYS = keys("inputs.<name>.lag")
PARAMETER_KEYS = keys("parameters.<name>")
MEASUREMENT_KEYS = keys("measurements.<name>")
ESTIMATOR_KEYS = keys("estimator")
SENSOR_KEYS = keys("scenarios.<name>.sensors.<name>")


_PLAIN_TAGS = {f"tag:yaml.org,2002:{t}" for t in ("map", "seq", "str", "int", "float", "bool", "null")}


#: limits of a model file, each with its own message
MAX_FILE_BYTES = 1_000_000
MAX_NESTING = 64
#: the key of errors about the file as a whole (its encoding, its YAML, its top level)
DOCUMENT = "document"


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _join(base: str, part) -> str:
    return f"{base}.{part}" if base else str(part)


#: UTF-16 surrogates: YAML's "\\uXXXX" escape can write them, but they are not characters
_SURROGATE = re.compile("[\ud800-\udfff]")


def _surrogate_message(value: str, at: int) -> str:
    """Say which escape wrote a surrogate and what to write instead (a pair names one character)."""
    high, low = value[at], value[at + 1] if at + 1 < len(value) else ""
    text = f"the escape \\u{ord(high):04x} is a UTF-16 surrogate, not a character"
    if "\ud800" <= high <= "\udbff" and "\udc00" <= low <= "\udfff":
        code = 0x10000 + ((ord(high) - 0xD800) << 10) + (ord(low) - 0xDC00)
        text += (f" (\\u{ord(high):04x}\\u{ord(low):04x} is the pair of U+{code:X};"
                 f" write \\U{code:08x} or the character itself)")
    else:
        text += "; write the character with \\U and 8 hex digits, or the character itself"
    return text


def _scan(text: str, file: str) -> None:
    """Parse the YAML as events (no recursion): syntax errors and nesting depth, with the key path.

    Composing nodes recurses once per level; a file nested 1,500 deep would end in a
    RecursionError there, so depth is checked here first.
    """
    stack: list[dict] = []

    def child(top) -> str:
        if top is None:
            return ""
        return _join(top["path"], top["key"] if top["kind"] == "map" else top["index"])

    def here() -> str:
        top = stack[-1] if stack else None
        if top is None:
            return DOCUMENT
        if top["kind"] == "map" and top["key"] is None:
            return top["path"] or DOCUMENT
        return child(top) or DOCUMENT

    def value_done() -> None:
        if stack:
            top = stack[-1]
            if top["kind"] == "map":
                top["expect_key"] = not top["expect_key"]
            else:
                top["index"] += 1
    try:
        for event in yaml.parse(text, Loader=yaml.SafeLoader):
            top = stack[-1] if stack else None
            if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
                kind = "map" if isinstance(event, yaml.MappingStartEvent) else "seq"
                stack.append({"kind": kind, "path": child(top), "key": None, "expect_key": True, "index": 0})
                if len(stack) > MAX_NESTING:
                    raise ModelError(f"the YAML is nested more than {MAX_NESTING} levels deep", file=file,
                                     line=event.start_mark.line + 1, key=here())
            elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
                stack.pop()
                value_done()
            elif isinstance(event, (yaml.ScalarEvent, yaml.AliasEvent)):
                value = getattr(event, "value", "")
                surrogate = _SURROGATE.search(value)
                if surrogate:
                    if top is not None and top["kind"] == "map" and top["expect_key"]:
                        top["key"] = "?"
                    raise ModelError(_surrogate_message(value, surrogate.start()), file=file,
                                     line=event.start_mark.line + 1, key=here())
                if top is not None and top["kind"] == "map" and top["expect_key"]:
                    top["key"] = _one_line(value)[:60] or "?"
                value_done()
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        raise ModelError(f"YAML syntax error: {_one_line(exc.problem or exc.context)}", file=file,
                         line=mark.line + 1 if mark else 1, key=here()) from None
    except yaml.reader.ReaderError as exc:
        line = text[:exc.position].count("\n") + 1
        char = exc.character if isinstance(exc.character, str) else chr(exc.character)
        raise ModelError(f"the character {char!r} (U+{ord(char):04X}) is not allowed in YAML", file=file,
                         line=line, key=here()) from None
    except yaml.YAMLError as exc:
        raise ModelError(f"YAML error: {_one_line(exc)}", file=file, line=1, key=here()) from None


class _Doc:
    """Plain data from YAML nodes plus the line of every dotted key path."""

    def __init__(self, file: str):
        self.file = file
        self.lines: dict[str, int] = {}
        #: values written with a unit and converted: (key, as written, value, unit)
        self.conversions: list[tuple[str, str, float, str]] = []
        #: a Lagrangian's energies, (key, expression), for the dimensional check
        self.energies: list[tuple[str, sympy.Expr]] = []
        self._constructor = yaml.constructor.SafeConstructor()
        self._seen: set[int] = set()

    def _error(self, message: str, node: yaml.Node, path: str) -> ModelError:
        return ModelError(message, file=self.file, line=node.start_mark.line + 1, key=path or DOCUMENT)

    def _scalar(self, node: yaml.Node, path: str) -> Any:
        if node.tag == "tag:yaml.org,2002:merge":
            raise self._error("YAML merge keys (<<) are not supported", node, path)
        if node.tag not in _PLAIN_TAGS:
            raise self._error(f"YAML tag '{node.tag}' is not allowed", node, path)
        try:
            return self._constructor.construct_object(node)
        except (KeyError, IndexError):
            # PyYAML's constructors for explicit tags index the text: !!bool maybe, !!int ''
            tag = node.tag.rsplit(":", 1)[-1]
            raise self._error(f"invalid value {_one_line(node.value)[:40]!r}: not a valid !!{tag}",
                              node, path) from None
        except (yaml.YAMLError, ValueError, OverflowError, TypeError) as exc:
            reason = _one_line(getattr(exc, "problem", None) or exc)
            raise self._error(f"invalid value {_one_line(node.value)[:40]!r}: {reason[:120]}", node, path) from None

    def convert(self, node: yaml.Node, path: str) -> Any:
        if node.tag not in _PLAIN_TAGS:
            raise self._error(f"YAML tag '{node.tag}' is not allowed", node, path)
        if isinstance(node, (yaml.MappingNode, yaml.SequenceNode)):
            if id(node) in self._seen:
                # An alias would be expanded again at every use ("billion laughs").
                raise self._error("YAML anchors and aliases are not supported", node, path)
            self._seen.add(id(node))
        if isinstance(node, yaml.MappingNode):
            out: dict[str, Any] = {}
            for key_node, value_node in node.value:
                if not isinstance(key_node, yaml.ScalarNode):
                    raise self._error("a key must be a name, not a mapping or list", key_node, path)
                key = self._scalar(key_node, path)
                if not isinstance(key, (str, int, float)) or isinstance(key, bool):
                    raise self._error(f"key {_one_line(key_node.value)[:40]!r} must be a name", key_node, path)
                key = str(key)
                sub = f"{path}.{key}" if path else key
                if key in out:
                    raise self._error("duplicate key", key_node, sub)
                self.lines[sub] = key_node.start_mark.line + 1
                out[key] = self.convert(value_node, sub)
            return out
        if isinstance(node, yaml.SequenceNode):
            items = []
            for i, v in enumerate(node.value):
                self.lines[f"{path}.{i}"] = v.start_mark.line + 1
                items.append(self.convert(v, f"{path}.{i}"))
            return items
        return self._scalar(node, path)

    def err(self, key: str) -> dict[str, Any]:
        return {"file": self.file, "line": key_line(self.lines, key) or 1, "key": key}


def load_model(path: str | Path) -> Model:
    """Read and check a model file (UTF-8 YAML, at most MAX_FILE_BYTES).

    Example:
        >>> load_model("examples/hydraulic_cylinder.yaml").name  # doctest: +SKIP
        'hydraulic_cylinder'
    """
    path = Path(path)
    where = {"file": str(path), "line": 1, "key": "file"}
    try:
        if path.stat().st_size > MAX_FILE_BYTES:
            raise ModelError(f"the model file is larger than {MAX_FILE_BYTES // 1000} kB", **where)
        data = path.read_bytes()
    except OSError as exc:
        raise ModelError(f"cannot read model file: {_one_line(exc.strerror or exc)}", **where) from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise ModelError(f"the file is not UTF-8 text (byte 0x{data[exc.start]:02x} cannot start a character)",
                         file=str(path), line=line, key="file") from None
    return load_model_text(text, str(path))


def load_model_text(text: str, file: str = "<string>") -> Model:
    """Parse model YAML text; `file` names it in error messages."""
    data, doc = _document(text, file, "the model file")
    try:
        model = _build(data, doc)
    except SynthError as exc:
        raise exc.located(file=file)
    return dataclasses.replace(model, digest=document_digest(data))


def parse_document(text: str, file: str, what: str = "the file") -> tuple[dict[str, Any], dict[str, int]]:
    """A YAML mapping of plain data with the same checks a model file gets (size, characters,
    nesting, no tags, anchors or duplicate keys), and the line of every dotted key path."""
    data, doc = _document(text, file, what)
    return data, doc.lines


def _document(text: str, file: str, what: str) -> tuple[dict[str, Any], "_Doc"]:
    if len(text) > MAX_FILE_BYTES:
        raise ModelError(f"{what} is larger than {MAX_FILE_BYTES // 1000} kB", file=file, line=1,
                         key="file")
    _scan(text, file)
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        raise ModelError(f"YAML syntax error: {_one_line(exc.problem or exc.context)}", file=file,
                         line=mark.line + 1 if mark else 1, key=DOCUMENT) from None
    except yaml.YAMLError as exc:
        raise ModelError(f"YAML error: {_one_line(exc)}", file=file, line=1, key=DOCUMENT) from None
    doc = _Doc(file)
    data = doc.convert(node, "") if node is not None else None
    if not isinstance(data, dict):
        raise ModelError(f"{what} must be a mapping of sections", file=file, line=1, key=DOCUMENT)
    return data, doc


def document_digest(data: Mapping[str, Any]) -> str:
    """The digest of a parsed model document: SHA-256 of its canonical JSON (sorted keys, numbers as
    Python writes them).  Comments, layout and quoting do not change it; any value does.

    Example:
        >>> document_digest({"b": 1.0, "a": [1, "x"]}) == document_digest({"a": [1, "x"], "b": 1.0})
        True
    """
    import hashlib
    import json
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), ensure_ascii=True, default=str)
    return "sha256:" + hashlib.sha256(text.encode("ascii")).hexdigest()


def _mapping(value: Any, doc: _Doc, key: str, required: bool = False) -> dict[str, Any]:
    if value is None and not required:
        return {}
    if not isinstance(value, dict):
        raise ModelError("expected a mapping", **doc.err(key))
    if required and not value:
        raise ModelError("must not be empty", **doc.err(key))
    return value


def _unknown(given: Mapping[str, Any], allowed: set[str], doc: _Doc, key: str,
             allow_check: bool = False) -> None:
    for k in given:
        if k in allowed or (allow_check and k.startswith("check_")):
            continue
        raise ModelError(f"unknown key '{k}' (allowed: {', '.join(sorted(allowed))})",
                         **doc.err(f"{key}.{k}" if key else k))


def _bound(value: Any, doc: _Doc, key: str) -> float | None:
    if value is None:
        return None
    try:
        return parameter_value(value, doc.err(key))
    except ModelError:
        raise ModelError(f"bound {value!r} is not a finite number", **doc.err(key)) from None


def _variables(section: str, raw: dict[str, Any], doc: _Doc, allow_check: bool) -> tuple[Variable, ...]:
    out = []
    for name, spec in raw.items():
        key = f"{section}.{name}"
        check_identifier(name, doc.err(key))
        if spec is None or isinstance(spec, str):
            out.append(Variable(name, spec or ""))
            continue
        if not isinstance(spec, dict):
            raise ModelError("expected a description string or a mapping", **doc.err(key))
        _unknown(spec, INPUT_KEYS if section == "inputs" else VARIABLE_KEYS, doc, key, allow_check)
        unit = spec.get("unit")
        if unit is not None and not isinstance(unit, str):
            raise ModelError(f"a unit is written as text (quote it), not {unit!r}", **doc.err(f"{key}.unit"))
        unit = str(unit or "")
        # a limit or nominal value may be written with its unit ("500 mm"), converted into the quantity's
        var = Variable(name, str(spec.get("description") or ""), unit,
                       *(_quantity(spec.get(b), unit, doc, f"{key}.{b}", lambda raw, b=b: _bound(raw, doc, f"{key}.{b}"))
                         for b in ("min", "max", "nominal")))
        if var.min is not None and var.max is not None and not var.min < var.max:
            # here, not only in check_model: a mechanics section samples its coordinates' ranges first
            raise ModelError(f"min ({var.min:g}) must be below max ({var.max:g})", **doc.err(f"{key}.min"))
        if section == "inputs" and ("overlap" in spec or "overlap_band" in spec):
            var = _overlap(var, spec, doc, key)
        if section == "inputs" and spec.get("on_singular") is not None:
            try:
                start = parameter_value(spec["on_singular"], doc.err(f"{key}.on_singular"))
            except ModelError as exc:   # the message of a parameter, said of this key
                exc.message = exc.message.replace("parameter value", "on_singular", 1)
                raise
            var = dataclasses.replace(var, on_singular=start)
        if section == "inputs" and "lag" in spec:
            var = dataclasses.replace(var, lag=_lag(spec["lag"], doc, f"{key}.lag"))
        if section == "inputs" and "delay" in spec:
            var = dataclasses.replace(var, delay=_delay(spec["delay"], doc, f"{key}.delay"))
        if section == "inputs" and "fallback" in spec:
            var = dataclasses.replace(var, fallback=_fallback(spec["fallback"], var, doc, f"{key}.fallback"))
        out.append(var)
    return tuple(out)


def _fallback(raw: Any, var: Variable, doc: _Doc, key: str) -> InputFallback:
    """An input's fallback: `{after: 100 ms, then: hold | close | rate, rate: <per s>, sensors: [...]}`
    (the sensors checked against the measurements in `_check_fallbacks`)."""
    if not isinstance(raw, dict):
        raise ModelError("a fallback is a mapping, e.g. {after: 100 ms, then: close}", **doc.err(key))
    _unknown(raw, FALLBACK_KEYS, doc, key)
    if "after" not in raw:
        raise ModelError("a fallback needs its time-out `after` (e.g. 100 ms): how long a watched sensor may "
                         "go without a fused reading", **doc.err(key))
    after = _quantity(raw["after"], "s", doc, f"{key}.after", lambda r: parameter_value(r, doc.err(f"{key}.after")))
    if not after > 0:
        raise ModelError(f"the time-out must be positive (got {after:g} s)", **doc.err(f"{key}.after"))
    then = raw.get("then")
    if then not in FALLBACK_ACTIONS:
        raise ModelError(f"then must be one of {', '.join(FALLBACK_ACTIONS)} (hold the last command, command 0, "
                         "or move toward the law's command at most `rate` per second)", **doc.err(f"{key}.then" if "then" in raw else key))
    rate = None
    if then == "rate":
        if "rate" not in raw:
            raise ModelError("then: rate needs `rate`, the most the command may move per second", **doc.err(key))
        per_second = f"({var.unit})/s" if var.unit else "1/s"
        rate = _quantity(raw["rate"], per_second, doc, f"{key}.rate", lambda r: parameter_value(r, doc.err(f"{key}.rate")))
        if not rate > 0:
            raise ModelError(f"the rate must be positive (got {rate:g})", **doc.err(f"{key}.rate"))
    elif "rate" in raw:
        raise ModelError(f"rate is the limit of then: rate (this fallback is then: {then})", **doc.err(f"{key}.rate"))
    if then == "close" and not ((var.min is None or var.min <= 0.0) and (var.max is None or var.max >= 0.0)):
        raise ModelError(f"then: close commands 0, outside {var.name}'s limits [{var.min:g}, {var.max:g}]",
                         **doc.err(f"{key}.then"))
    sensors = raw.get("sensors")
    if sensors is not None:
        if not isinstance(sensors, list) or not sensors or not all(isinstance(n, str) for n in sensors):
            raise ModelError("sensors is a list of measurement names", **doc.err(f"{key}.sensors"))
        for i, n in enumerate(sensors):
            if n in sensors[:i]:
                raise ModelError(f"'{n}' is listed twice", **doc.err(f"{key}.sensors"))
        sensors = tuple(sensors)
    return InputFallback(after, then, rate, sensors)


def _check_fallbacks(inputs, measurements, states, doc: _Doc) -> None:
    """Each input's fallback watches measurements of the model, each of a state as it is; the model has
    them."""
    direct = {mm.name for mm in measurements if mm.expr in {s.sym for s in states}}
    for u in inputs:
        if u.fallback is None:
            continue
        key = f"inputs.{u.name}.fallback"
        if not direct:
            raise ModelError("a fallback watches the sensors of states measured as they are, and the model has none "
                             "(measurements: a state's expr)", **doc.err(key))
        for n in u.fallback.sensors or ():
            if n not in {mm.name for mm in measurements}:
                raise ModelError(f"no measurement '{n}' (the model's: {', '.join(mm.name for mm in measurements)})",
                                 **doc.err(f"{key}.sensors"))
            if n not in direct:
                raise ModelError(f"'{n}' does not measure a state as it is (a fallback watches those: "
                                 f"{', '.join(sorted(direct))})", **doc.err(f"{key}.sensors"))


def _delay(raw: Any, doc: _Doc, key: str) -> DeclaredRange:
    """An input's transport delay in whole samples: a number, or its range {min, max, value}."""
    def samples(v, k):
        value = parameter_value(v, doc.err(k))
        if value != int(value) or not 0 <= value <= 1000:
            raise ModelError("a delay is a whole number of samples, 0 to 1000", **doc.err(k))
        return int(value)
    return DeclaredRange(*_declared_range(raw, doc, key, samples, "delay", "samples", "{max: 1}"))


def _lag(raw: Any, doc: _Doc, key: str) -> DeclaredRange:
    """An input's actuator lag: a time constant in s (a number or "5 ms"), or its range {min, max, value}."""
    def seconds(v, k):
        value = _quantity(v, "s", doc, k, lambda r: parameter_value(r, doc.err(k)))
        if not value >= 0:
            raise ModelError(f"a lag must not be negative (got {value:g} s)", **doc.err(k))
        return value
    return DeclaredRange(*_declared_range(raw, doc, key, seconds, "lag", "s", "{max: 0.005}"))


def _declared_range(raw: Any, doc: _Doc, key: str, read, what: str, unit: str, example: str) -> tuple:
    """(value, min, max) of an actuator's declared quantity: one number (known: all three), or
    {min, max, value} with min 0 and value min unless given; `read(raw, key)` reads and checks one."""
    if not isinstance(raw, dict):
        value = read(raw, key)
        return value, value, value
    _unknown(raw, RANGE_KEYS, doc, key)
    if "max" not in raw and "value" not in raw:
        raise ModelError(f"a {what}'s range needs its max (in {unit}), e.g. {example}", **doc.err(key))
    lo = read(raw.get("min", 0), f"{key}.min")
    value = read(raw["value"], f"{key}.value") if "value" in raw else lo
    hi = read(raw["max"], f"{key}.max") if "max" in raw else value
    if not lo <= value <= hi:
        raise ModelError(f"the {what}'s value {value:g} must lie in [min, max] = [{lo:g}, {hi:g}] {unit}",
                         **doc.err(key))
    return value, lo, hi


def _overlap(var: Variable, spec: dict, doc: _Doc, key: str) -> Variable:
    """An input's valve overlap (compensated by `<name>_step`) and its linear band around 0 (a tenth
    of the overlap unless given); check_model checks both against the input's range."""
    overlap = parameter_value(spec.get("overlap", 0.0), doc.err(f"{key}.overlap"))
    band = parameter_value(spec.get("overlap_band", overlap / 10.0), doc.err(f"{key}.overlap_band"))
    return Variable(var.name, var.description, var.unit, var.min, var.max, var.nominal, overlap, band)


def _parameters(raw: dict[str, Any], doc: _Doc) -> tuple[Parameter, ...]:
    out = []
    for name, spec in raw.items():
        key = f"parameters.{name}"
        check_identifier(name, doc.err(key))
        value_key = f"{key}.value"
        if not isinstance(spec, dict):       # `name: number` (or `name: "80 bar"`)
            spec, value_key = {"value": spec}, key
        _unknown(spec, PARAMETER_KEYS, doc, key)
        if "value" not in spec:
            raise ModelError("missing key 'value'", **doc.err(key))
        unit = spec.get("unit")
        if unit is not None and not isinstance(unit, str):
            raise ModelError(f"a unit is written as text (quote it), not {unit!r}", **doc.err(f"{key}.unit"))
        unit = str(unit or "")
        if not unit and is_quantity(spec["value"]):      # "80 bar" alone: the parameter is in bar
            unit = split_quantity(spec["value"])[1]
        value = _quantity(spec["value"], unit, doc, value_key, lambda raw: parameter_value(raw, doc.err(value_key)))
        bounds = [_quantity(spec.get(b), unit, doc, f"{key}.{b}", lambda raw, b=b: _bound(raw, doc, f"{key}.{b}"))
                  for b in ("min", "max")]
        out.append(Parameter(name, value, unit, str(spec.get("description") or ""), *bounds))
    return tuple(out)


def _quantity(raw: Any, unit: str, doc: _Doc, key: str, plain) -> float:
    """A number, or a quantity with its unit (`"80 bar"`) converted exactly into `unit` (the
    conversion recorded for the report)."""
    if not is_quantity(raw):
        return plain(raw)
    if not unit:
        raise ModelError(f"{raw!r} has a unit, but the quantity declares none: give its unit", **doc.err(key))
    try:
        exact = quantity_value(raw, parse_unit(unit))
    except UnitError as exc:
        raise ModelError(str(exc), **doc.err(key)) from None
    value = float(exact)
    if not math.isfinite(value):
        raise ModelError(f"{raw!r} is beyond double precision in {unit}", **doc.err(key))
    doc.conversions.append((key, str(raw).strip(), value, unit))
    return value


def _parse(text: Any, names: Mapping[str, sympy.Basic], doc: _Doc, key: str):
    try:
        return parse_expression(text, names)
    except SynthError as exc:
        raise exc.located(**doc.err(key))


def _build(data: dict[str, Any], doc: _Doc) -> Model:
    _unknown(data, TOP_KEYS, doc, "")
    for key in REQUIRED:
        if key not in data:
            raise ModelError(f"missing section '{key}'", file=doc.file, line=1, key=key)
    name = data["name"]
    check_identifier(name, doc.err("name"))
    mech = _mapping(data.get("mechanics"), doc, "mechanics", "mechanics" in data)
    for key in ("states", "dynamics"):
        if key not in data and not mech:
            raise ModelError(f"missing section '{key}' (or a 'mechanics' section)", file=doc.file, line=1, key=key)
    time_text = data.get("time_unit", "s")
    mech_states = _mechanical_states(mech, doc, time_text if isinstance(time_text, str) else "s") if mech else ()
    states = mech_states + _variables("states", _mapping(data.get("states"), doc, "states", not mech), doc, True)
    inputs = _variables("inputs", _mapping(data["inputs"], doc, "inputs", True), doc, False)
    disturbances = _variables("disturbances", _mapping(data.get("disturbances"), doc, "disturbances"),
                              doc, True)
    parameters = _parameters(_mapping(data.get("parameters"), doc, "parameters"), doc)
    raw_defs = _mapping(data.get("definitions"), doc, "definitions")
    raw_outputs = _mapping(data["outputs"], doc, "outputs", True)
    raw_dynamics = _mapping(data.get("dynamics"), doc, "dynamics", not mech)

    names: dict[str, sympy.Basic] = {}
    sections = (("states", states), ("inputs", inputs), ("disturbances", disturbances),
                ("parameters", parameters))
    for section, items in sections:
        for item in items:
            if item.name in names:
                raise ModelError(f"name '{item.name}' is declared twice", **doc.err(f"{section}.{item.name}"))
            names[item.name] = symbol(item.name)
    for dname in raw_defs:
        check_identifier(dname, doc.err(f"definitions.{dname}"))
        if dname in names:
            raise ModelError(f"name '{dname}' is declared twice", **doc.err(f"definitions.{dname}"))
        names[dname] = symbol(dname)
    definitions = order_definitions(
        [Named(d, _parse(t, names, doc, f"definitions.{d}")) for d, t in raw_defs.items()],
        lambda d: doc.err(f"definitions.{d}"))
    for d in definitions:   # before anything writes one into another (a mechanics section inlines them)
        if not isinstance(d.expr, sympy.Expr):
            raise ModelError("expected a numeric expression, got a condition", **doc.err(f"definitions.{d.name}"))
    outputs = []
    for oname, text in raw_outputs.items():
        check_identifier(oname, doc.err(f"outputs.{oname}"))
        if oname in names:
            raise ModelError(f"name '{oname}' is declared twice", **doc.err(f"outputs.{oname}"))
        outputs.append(Named(oname, _parse(text, names, doc, f"outputs.{oname}")))
    with_outputs = dict(names, **{o.name: o.expr for o in outputs})
    state_names = [s.name for s in states]
    mech_names = {s.name for s in mech_states}
    for dname in raw_dynamics:
        if dname not in state_names or dname in mech_names:
            what = "is given by the mechanics section" if dname in mech_names else "is not a declared state"
            raise ModelError(f"dynamics entry '{dname}' {what}", **doc.err(f"dynamics.{dname}"))
    for sname in state_names:
        if sname not in raw_dynamics and sname not in mech_names:
            raise ModelError(f"state '{sname}' has no dynamics entry", **doc.err(f"states.{sname}"))
    given = _mechanical_dynamics(mech, mech_states, with_outputs, definitions, parameters, doc) if mech else {}
    given.update({s: _parse(raw_dynamics[s], with_outputs, doc, f"dynamics.{s}")
                  for s in state_names if s not in mech_names})
    dynamics = tuple(given[s] for s in state_names)
    controller = None
    if data.get("controller") is not None:
        controller = controller_from_mapping(_mapping(data["controller"], doc, "controller"),
                                             doc.lines, doc.file)
    measurements = _measurements(_mapping(data.get("measurements"), doc, "measurements", "measurements" in data),
                                 names, doc)
    _check_fallbacks(inputs, measurements, states, doc)
    estimator = _estimator(data.get("estimator"), doc) if "estimator" in data else None
    if estimator is not None and not measurements:
        raise ModelError("an estimator needs a 'measurements' section", **doc.err("estimator"))
    if controller is not None and controller.step_poles is not None and not measurements:
        raise ModelError("step_poles are the gains of <name>_step, which runs on measurements: the model "
                         "has no 'measurements' section", **doc.err("controller.step_poles"))
    if controller is not None and controller.schedule is not None:
        _check_schedule(controller.schedule, estimator, parameters, doc)
    ref_filter = _reference_filter(data["reference_filter"], outputs, doc) if "reference_filter" in data else None
    model = Model(name=name, description=str(data.get("description") or ""), states=states,
                  inputs=inputs, disturbances=disturbances, outputs=tuple(outputs),
                  parameters=parameters, definitions=definitions, dynamics=dynamics,
                  controller=controller, measurements=measurements, estimator=estimator,
                  reference_filter=ref_filter, source=doc.file, lines=dict(doc.lines))
    check_model(model)
    time_unit = data.get("time_unit", "s")
    if not isinstance(time_unit, str):
        raise ModelError(f"a unit is written as text (quote it), not {time_unit!r}", **doc.err("time_unit"))
    units = check_units(model, doc.energies, (), time_unit)
    scenarios = _scenarios(_mapping(data.get("scenarios"), doc, "scenarios"), model, doc)
    if scenarios:
        model = Model(**{**model.__dict__, "scenarios": scenarios})
    model = dataclasses.replace(model, units=dataclasses.replace(units, conversions=tuple(doc.conversions)))
    raw_controller = data.get("controller") or {}
    if isinstance(raw_controller, Mapping) and raw_controller.get("model") is not None:
        model = _controller_model(raw_controller["model"], model, names, doc, time_unit)
    return model


def _reference_filter(raw: Any, outputs, doc: _Doc) -> dict:
    """The `reference_filter:` section: per output a corner [rad/s] (all poles there) or its poles
    (negative real parts, conjugate pairs); every output needs one."""
    raw = _mapping(raw, doc, "reference_filter", True)
    _unknown(raw, {o.name for o in outputs}, doc, "reference_filter")
    ref_filter = {}
    for oname, spec in raw.items():
        rkey = f"reference_filter.{oname}"
        if isinstance(spec, list):
            if not spec:
                raise ModelError("expected a corner [rad/s] or a list of poles", **doc.err(rkey))
            poles = tuple(pole_value(v, doc.err(rkey)) for v in spec)
            if any(not z.real < 0 for z in poles):
                raise ModelError("the poles of a reference filter need negative real parts", **doc.err(rkey))
            if sorted((z.real, z.imag) for z in poles) != sorted((z.real, -z.imag) for z in poles):
                raise ModelError("complex poles of a reference filter come in conjugate pairs", **doc.err(rkey))
            ref_filter[oname] = poles
            continue
        value = parameter_value(spec, doc.err(rkey))
        if not value > 0:
            raise ModelError("the corner of a reference filter is a positive frequency [rad/s]", **doc.err(rkey))
        ref_filter[oname] = value
    missing = [o.name for o in outputs if o.name not in ref_filter]
    if missing:
        raise ModelError(f"every output needs a corner (missing: {', '.join(missing)})",
                         **doc.err("reference_filter"))
    return ref_filter


CONTROLLER_MODEL_KEYS = keys("controller.model")


def _controller_model(raw: Any, plant: Model, names: Mapping[str, sympy.Basic], doc: _Doc, time_unit: str) -> Model:
    """The model the controller is made from where `controller.model` makes it differ from the plant:
    the plant's parameters with the controller's values (and the controller's own parameters), its
    definitions with the controller's expressions; the plant as written is its `plant`."""
    where = "controller.model"
    raw = _mapping(raw, doc, where, True)
    _unknown(raw, CONTROLLER_MODEL_KEYS, doc, where)
    if not raw:
        raise ModelError("expected 'parameters' and/or 'definitions': where the controller's model differs "
                         "from the plant's", **doc.err(where))
    by_name = {p.name: p for p in plant.parameters}
    parameters = list(plant.parameters)
    values, choices = [], []
    names = dict(names)
    for name, spec in _mapping(raw.get("parameters"), doc, f"{where}.parameters").items():
        key = f"{where}.parameters.{name}"
        check_identifier(name, doc.err(key))
        given = by_name.get(name)
        if given is None and name in names:
            raise ModelError(f"'{name}' is not a parameter of the plant (a parameter of the controller's model "
                             "only needs a name of its own)", **doc.err(key))
        value_key = f"{key}.value" if isinstance(spec, dict) else key
        spec = dict(spec) if isinstance(spec, dict) else {"value": spec}
        _unknown(spec, RANGE_KEYS | ({"unit", "description"} if given is None else set()), doc, key)
        unit = given.unit if given is not None else str(spec.get("unit") or "")
        if given is None and not unit and is_quantity(spec.get("value")):
            unit = split_quantity(spec["value"])[1]
        lo, hi = (_quantity(spec.get(b), unit, doc, f"{key}.{b}", lambda v, b=b: _bound(v, doc, f"{key}.{b}"))
                  for b in ("min", "max"))
        if (lo is None) != (hi is None):
            raise ModelError("give both min and max (the range synth design chooses the controller's value in) "
                             "or neither", **doc.err(key))
        if lo is not None and not lo < hi:
            raise ModelError(f"min ({lo:g}) must be below max ({hi:g})", **doc.err(key))
        if "value" in spec:
            value = _quantity(spec["value"], unit, doc, value_key, lambda v: parameter_value(v, doc.err(value_key)))
        elif lo is None:
            raise ModelError("missing key 'value' (or min and max for synth design to choose it in)", **doc.err(key))
        else:           # until synth design has chosen: the middle of the range (geometric where positive)
            value = math.sqrt(lo * hi) if lo > 0 else (lo + hi) / 2
        if lo is not None:
            if not lo <= value <= hi:
                raise ModelError(f"the value {value:g} is outside [{lo:g}, {hi:g}]", **doc.err(key))
            choices.append((name, lo, hi))
        values.append((name, value))
        if given is not None:
            parameters[parameters.index(given)] = dataclasses.replace(given, value=value)
        else:
            parameters.append(Parameter(name, value, unit, str(spec.get("description") or "")))
            names[name] = symbol(name)
    plant_defs = {d.name: d for d in plant.definitions}
    replaced = {}
    for name, text in _mapping(raw.get("definitions"), doc, f"{where}.definitions").items():
        key = f"{where}.definitions.{name}"
        if name not in plant_defs:
            raise ModelError(f"'{name}' is not a definition of the plant (the controller's model replaces "
                             "definitions; it adds none)", **doc.err(key))
        replaced[name] = Named(name, _parse(text, names, doc, key))
    lines = dict(doc.lines)
    for name in replaced:
        lines[f"definitions.{name}"] = lines.get(f"{where}.definitions.{name}", lines.get(where))
    definitions = order_definitions([replaced.get(d.name, d) for d in plant.definitions],
                                    lambda d: doc.err(f"{where}.definitions.{d}" if d in replaced else
                                                      f"definitions.{d}"))
    spec = ControllerModel(tuple(values), tuple(replaced), tuple(choices))
    controller = dataclasses.replace(plant.controller, model=spec)
    plant = dataclasses.replace(plant, controller=controller)
    model = dataclasses.replace(plant, parameters=tuple(parameters), definitions=definitions, lines=lines,
                                plant=plant)
    try:
        check_model(model)
        units = check_units(model, doc.energies, (), time_unit)
    except ModelError as exc:
        if exc.key in {f"definitions.{n}" for n in replaced}:
            exc.key = f"{where}.{exc.key}"
        raise
    return dataclasses.replace(model, units=dataclasses.replace(units, conversions=tuple(doc.conversions)))


def _measurements(raw: dict[str, Any], names: Mapping[str, sympy.Basic], doc: _Doc) -> tuple[Measurement, ...]:
    """The `measurements:` section: name -> expression, or a mapping with expr, unit, description, noise."""
    out = []
    for mname, spec in raw.items():
        key = f"measurements.{mname}"
        check_identifier(mname, doc.err(key))
        meta: dict[str, Any] = {}
        if isinstance(spec, dict):
            _unknown(spec, MEASUREMENT_KEYS, doc, key)
            if "expr" not in spec:
                raise ModelError("missing key 'expr' (the measured expression)", **doc.err(key))
            meta, spec, key_expr = spec, spec["expr"], f"{key}.expr"
        else:
            key_expr = key
        expr = _parse(spec, names, doc, key_expr)
        if not isinstance(expr, sympy.Expr):
            raise ModelError("expected an expression of states and disturbances, not a condition", **doc.err(key_expr))
        noise = None
        unit = meta.get("unit")
        if unit is not None and not isinstance(unit, str):
            raise ModelError(f"a unit is written as text (quote it), not {unit!r}", **doc.err(f"{key}.unit"))
        if meta.get("noise") is not None:      # a number in the measurement's unit, or "5 kPa"
            noise = _quantity(meta["noise"], str(unit or ""), doc, f"{key}.noise",
                              lambda raw: parameter_value(raw, doc.err(f"{key}.noise")))
            if not noise > 0:
                raise ModelError("noise is a standard deviation: positive", **doc.err(f"{key}.noise"))
        out.append(Measurement(mname, expr, str(meta.get("unit") or ""), str(meta.get("description") or ""), noise))
    return tuple(out)


def _check_schedule(schedule, estimator, parameters, doc: _Doc) -> None:
    """A schedule follows what `<name>_step` estimates: each of its parameters is estimated online (by
    the EKF) and has the declared range whose corners its poles are given at."""
    declared = {p.name: p for p in parameters}
    for i, name in enumerate(schedule.over):
        key = f"controller.schedule.over.{i}" if f"controller.schedule.over.{i}" in doc.lines else "controller.schedule.over"
        if estimator is None or name not in estimator.parameters:
            raise ModelError(f"'{name}' is not estimated: a schedule follows the estimates of <name>_step (list it in "
                             "estimator.parameters)", **doc.err(key))
        p = declared.get(name)
        if p is None or p.min is None or p.max is None or not p.min < p.max:
            raise ModelError(f"'{name}' needs a declared range (min < max): the schedule's poles are given at its "
                             "corners", **doc.err(key))


def _estimator(raw: Any, doc: _Doc) -> EstimatorSpec:
    """The `estimator:` section (checked against the model later, in the estimator design)."""
    raw = _mapping(raw, doc, "estimator")
    _unknown(raw, ESTIMATOR_KEYS, doc, "estimator")
    kind = raw.get("type", "auto")
    if kind not in ("auto", "ekf", "filters"):
        raise ModelError("type must be 'auto', 'ekf' or 'filters'", **doc.err("estimator.type"))
    tables = {}
    for section in ("process_noise", "initial_std"):
        table = {}
        for qname, value in _mapping(raw.get(section), doc, f"estimator.{section}").items():
            v = parameter_value(value, doc.err(f"estimator.{section}.{qname}"))
            if not v > 0:
                raise ModelError("a standard deviation must be positive", **doc.err(f"estimator.{section}.{qname}"))
            table[qname] = v
        tables[section] = table
    substeps = parameter_value(raw.get("substeps", 4), doc.err("estimator.substeps"))
    if substeps != int(substeps) or not 1 <= substeps <= 64:
        raise ModelError("substeps is a whole number from 1 to 64", **doc.err("estimator.substeps"))
    corner = None
    if raw.get("filter_corner") is not None:
        corner = parameter_value(raw["filter_corner"], doc.err("estimator.filter_corner"))
        if not corner > 0:
            raise ModelError("filter_corner is a positive frequency [rad/s]", **doc.err("estimator.filter_corner"))
    params = raw.get("parameters") or []
    if not isinstance(params, list) or not all(isinstance(n, str) for n in params):
        raise ModelError("parameters is a list of parameter names (to estimate online)",
                         **doc.err("estimator.parameters"))
    for i, pname in enumerate(params):
        if pname in params[:i]:
            raise ModelError(f"'{pname}' is listed twice", **doc.err(f"estimator.parameters.{i}"))
    jumps = raw.get("jumps", "plain")
    if jumps not in ("expected", "plain"):
        raise ModelError("jumps must be 'expected' or 'plain'", **doc.err("estimator.jumps"))
    lags = {}
    for uname, value in _mapping(raw.get("lags"), doc, "estimator.lags").items():
        key = f"estimator.lags.{uname}"
        tau = _quantity(value, "s", doc, key, lambda r, k=key: parameter_value(r, doc.err(k)))
        if not tau > 0:
            raise ModelError("the lag the estimator models is a positive time constant (e.g. 5 ms)", **doc.err(key))
        lags[str(uname)] = tau
    return EstimatorSpec(kind, tables["process_noise"], tables["initial_std"], int(substeps), corner,
                         tuple(params), jumps, lags)


def _mechanical_states(raw: dict[str, Any], doc: _Doc, time_text: str = "s") -> tuple[Variable, ...]:
    """The coordinates, then their velocities (named by `velocities`, default `<q>_dot`); a velocity
    without a unit of its own gets its coordinate's per time where that is one simple unit (a
    coordinate in rad: rad/s, shown so, where the inference alone would write 1/s)."""
    _unknown(raw, MECHANICS_KEYS, doc, "mechanics")
    coords = _variables("mechanics.coordinates",
                        _mapping(raw.get("coordinates"), doc, "mechanics.coordinates", True), doc, True)
    for c in coords:
        doc.lines.setdefault(f"states.{c.name}", doc.lines.get(f"mechanics.coordinates.{c.name}"))
    velocities = _mapping(raw.get("velocities"), doc, "mechanics.velocities")
    _unknown(velocities, {c.name for c in coords}, doc, "mechanics.velocities")
    out = []
    for c in coords:
        key = f"mechanics.velocities.{c.name}"
        spec = velocities.get(c.name)
        if spec is None or isinstance(spec, str):
            vname, meta = spec or f"{c.name}_dot", {}
        elif isinstance(spec, dict) and isinstance(spec.get("name"), str):
            vname, meta = spec["name"], {k: v for k, v in spec.items() if k != "name"}
        else:
            raise ModelError("expected a name, or a mapping with 'name' and the keys of a state", **doc.err(key))
        check_identifier(vname, doc.err(key))
        if "unit" not in meta and re.fullmatch(r"[A-Za-z\u00b5]+", c.unit or "") and re.fullmatch(r"[A-Za-z]+", time_text):
            meta = dict(meta, unit=f"{c.unit}/{time_text}")
        doc.lines.setdefault(f"states.{vname}", doc.lines.get(key, doc.lines.get("mechanics")))
        out.append(_variables("mechanics.velocities", {vname: meta}, doc, True)[0])
    for v in coords + tuple(out):
        doc.lines.setdefault(f"dynamics.{v.name}", doc.lines.get("mechanics"))
    return coords + tuple(out)


def _mechanical_dynamics(raw: dict[str, Any], states: tuple[Variable, ...], names, definitions,
                         parameters: tuple[Parameter, ...], doc: _Doc) -> dict[str, sympy.Expr]:
    """q' = v and v' = M(q)^-1 (...) from a Lagrangian or the manipulator form."""
    n = len(states) // 2
    q, v = [s.sym for s in states[:n]], [s.sym for s in states[n:]]
    inline = inline_definitions(definitions)

    def expr(text, key):
        value = _parse(text, names, doc, key)
        if not isinstance(value, sympy.Expr):   # a comparison such as "-m > g*l*cos(theta)"
            raise ModelError("expected a numeric expression, not a condition", **doc.err(key))
        return value.xreplace(inline)

    forces_raw = _mapping(raw.get("forces"), doc, "mechanics.forces")
    _unknown(forces_raw, {s.name for s in states[:n]}, doc, "mechanics.forces")
    forces = [expr(forces_raw[s.name], f"mechanics.forces.{s.name}") if s.name in forces_raw else sympy.S.Zero
              for s in states[:n]]
    if ("kinetic" in raw) == ("mass_matrix" in raw):
        raise ModelError("give exactly one of 'kinetic' (a Lagrangian) or 'mass_matrix'", **doc.err("mechanics"))
    samples = sample_coordinates(states[:n])
    constants = {symbol(p.name): p.value for p in parameters}
    if "kinetic" in raw:
        doc.energies += [("mechanics.kinetic", expr(raw["kinetic"], "mechanics.kinetic")),
                         ("mechanics.potential", expr(raw.get("potential", 0), "mechanics.potential"))]
        acc = lagrange_accelerations(expr(raw["kinetic"], "mechanics.kinetic"),
                                     expr(raw.get("potential", 0), "mechanics.potential"), q, v, forces,
                                     doc.err("mechanics.kinetic"), doc.err("mechanics.potential"),
                                     samples, constants)
    else:
        if "potential" in raw:
            raise ModelError("'potential' belongs to a Lagrangian; with 'mass_matrix', 'forces' is the "
                             "whole right-hand side", **doc.err("mechanics.potential"))
        rows = raw["mass_matrix"]
        key = "mechanics.mass_matrix"
        if not (isinstance(rows, list) and len(rows) == n and all(isinstance(r, list) and len(r) == n
                                                                  for r in rows)):
            raise ModelError(f"expected a {n} x {n} list of lists", **doc.err(key))
        mass = sympy.Matrix([[expr(e, f"{key}.{i}.{j}") for j, e in enumerate(r)] for i, r in enumerate(rows)])
        if any(e.free_symbols & set(v) for e in mass):
            raise ModelError("the mass matrix may depend on the coordinates only", **doc.err(key))
        check_mass_matrix(mass, samples, constants, doc.err(key))
        acc = solve_mass_matrix(mass, forces, doc.err(key))
    out = {s.name: vel for s, vel in zip(states[:n], v)}
    out.update({s.name: a for s, a in zip(states[n:], acc)})
    return out


def _scenarios(raw: dict[str, Any], model: Model, doc: _Doc) -> tuple[Scenario, ...]:
    t = {"t": symbol("t")}
    out = []
    for name, spec in raw.items():
        key = f"scenarios.{name}"
        check_identifier(name, doc.err(key))
        spec = _mapping(spec, doc, key, True)
        _unknown(spec, SCENARIO_KEYS, doc, key)
        for req in ("duration", "sample_time", "reference", "initial_state"):
            if req not in spec:
                raise ModelError(f"missing key '{req}'", **doc.err(key))
        duration = parameter_value(spec["duration"], doc.err(f"{key}.duration"))
        sample = parameter_value(spec["sample_time"], doc.err(f"{key}.sample_time"))
        if duration <= 0 or sample <= 0 or sample > duration:
            raise ModelError("need 0 < sample_time <= duration", **doc.err(f"{key}.sample_time"))
        if duration / sample > 1e7:
            raise ModelError("more than 1e7 samples", **doc.err(f"{key}.duration"))
        refs = _signals(spec["reference"], [o.name for o in model.outputs], t, doc, f"{key}.reference", True)
        dists = _signals(spec.get("disturbance"), [d.name for d in model.disturbances], t, doc,
                         f"{key}.disturbance", False)
        for part, signals in (("reference", refs), ("disturbance", dists)):
            for sig, expr in signals.items():
                _check_signal(expr, duration, len(model.states) + 1, doc.err(f"{key}.{part}.{sig}"))
        init = _mapping(spec["initial_state"], doc, f"{key}.initial_state", True)
        _unknown(init, {s.name for s in model.states}, doc, f"{key}.initial_state")
        initial = {}
        for s in model.states:
            if s.name not in init:
                raise ModelError(f"missing initial value for state '{s.name}'",
                                 **doc.err(f"{key}.initial_state"))
            initial[s.name] = parameter_value(init[s.name], doc.err(f"{key}.initial_state.{s.name}"))
            if (s.min is not None and initial[s.name] < s.min) or (s.max is not None and initial[s.name] > s.max):
                raise ModelError(f"{initial[s.name]:g} is outside the range declared for {s.name} "
                                 f"[{'-inf' if s.min is None else f'{s.min:g}'}, "
                                 f"{'inf' if s.max is None else f'{s.max:g}'}]: a scenario starts where the "
                                 "machine may be", **doc.err(f"{key}.initial_state.{s.name}"))
        mode = spec.get("disturbance_derivatives", "exact")
        if mode not in ("exact", "estimated"):
            raise ModelError("must be 'exact' or 'estimated'", **doc.err(f"{key}.disturbance_derivatives"))
        plant = _plant(spec.get("plant"), model, doc, f"{key}.plant")
        sensors = _sensors(spec.get("sensors"), model, doc, f"{key}.sensors") if "sensors" in spec else ()
        seed = parameter_value(spec.get("seed", 0), doc.err(f"{key}.seed"))
        if seed != int(seed) or not 0 <= seed < 2**32:
            raise ModelError("seed is a whole number from 0 to 2**32 - 1", **doc.err(f"{key}.seed"))
        out.append(Scenario(name, duration, sample, refs, dists, initial, mode, plant, sensors, int(seed)))
    return tuple(out)


def _sensors(raw: Any, model: Model, doc: _Doc, key: str) -> tuple[Sensor, ...]:
    """A scenario's `sensors:` section: per measurement, resolution, noise, delay, bias, present."""
    raw = _mapping(raw, doc, key, True)
    if not model.measurements:
        raise ModelError("sensors need a 'measurements' section in the model", **doc.err(key))
    _unknown(raw, {m.name for m in model.measurements}, doc, key)
    out = []
    for mname, spec in raw.items():
        skey = f"{key}.{mname}"
        spec = _mapping(spec, doc, skey, True)
        _unknown(spec, SENSOR_KEYS, doc, skey)
        present = spec.get("present", True)
        if not isinstance(present, bool):
            raise ModelError("present is true or false", **doc.err(f"{skey}.present"))
        # resolution, noise and bias in the measurement's unit, or written with a unit ("1 um")
        unit = next(m.unit for m in model.measurements if m.name == mname)
        values = {k: (parameter_value(v, doc.err(f"{skey}.{k}")) if k == "delay" else
                      _quantity(v, unit, doc, f"{skey}.{k}", lambda raw, k=k: parameter_value(raw, doc.err(f"{skey}.{k}"))))
                  for k, v in spec.items() if k != "present"}
        for k in ("resolution", "noise"):
            if k in values and not values[k] >= 0:
                raise ModelError(f"{k} must not be negative", **doc.err(f"{skey}.{k}"))
        delay = values.get("delay", 0.0)
        if delay != int(delay) or not 0 <= delay <= 1000:
            raise ModelError("delay is a whole number of samples, 0 to 1000", **doc.err(f"{skey}.delay"))
        out.append(Sensor(mname, values.get("resolution", 0.0), values.get("noise", 0.0), int(delay),
                          values.get("bias", 0.0), present))
    return tuple(out)


PLANT_KEYS = keys("scenarios.<name>.plant")
ACTUATOR_KEYS = keys("scenarios.<name>.plant.actuators.<name>")
LIMIT_KEYS = keys("scenarios.<name>.plant.limits.<name>")


def _plant(raw: Any, model: Model, doc: _Doc, key: str) -> Plant:
    """A scenario's `plant:` section: parameter values (or factors) and limits that act."""
    if raw is None:
        return Plant()
    raw = _mapping(raw, doc, key, True)
    _unknown(raw, PLANT_KEYS, doc, key)
    values = {p.name: p.value for p in model.parameters}
    params: dict[str, float] = {}
    for name, spec in _mapping(raw.get("parameters"), doc, f"{key}.parameters").items():
        where = doc.err(f"{key}.parameters.{name}")
        if name not in values:
            raise ModelError(f"'{name}' is not a parameter of the model", **where)
        if isinstance(spec, dict):
            _unknown(spec, keys("scenarios.<name>.plant.parameters.<name>"), doc, f"{key}.parameters.{name}")
            if len(spec) != 1:
                raise ModelError("give one of 'factor' or 'value'", **where)
            if "factor" in spec:
                factor = parameter_value(spec["factor"], where)
                params[name] = values[name] * factor
            else:
                params[name] = parameter_value(spec["value"], where)
        else:
            params[name] = parameter_value(spec, where)
    states = {s.name for s in model.states}
    limits = []
    for name, spec in _mapping(raw.get("limits"), doc, f"{key}.limits").items():
        where = doc.err(f"{key}.limits.{name}")
        if name not in states:
            raise ModelError(f"'{name}' is not a state of the model", **where)
        spec = _mapping(spec, doc, f"{key}.limits.{name}", True)
        _unknown(spec, LIMIT_KEYS, doc, f"{key}.limits.{name}")
        lo = parameter_value(spec["min"], doc.err(f"{key}.limits.{name}.min")) if "min" in spec else None
        hi = parameter_value(spec["max"], doc.err(f"{key}.limits.{name}.max")) if "max" in spec else None
        if lo is None and hi is None:
            raise ModelError("a limit needs 'min' or 'max'", **where)
        if lo is not None and hi is not None and not lo < hi:
            raise ModelError(f"min ({lo:g}) must be below max ({hi:g})", **where)
        stop = spec.get("stop")
        if stop is not None and (not isinstance(stop, str) or stop not in states or stop == name):
            raise ModelError(f"stop: '{stop}' must be another state (the velocity stopped at the limit)",
                             **doc.err(f"{key}.limits.{name}.stop"))
        limits.append(Limit(name, lo, hi, stop))
    inputs = {u.name: u for u in model.inputs}
    actuators = []
    for name, spec in _mapping(raw.get("actuators"), doc, f"{key}.actuators").items():
        akey = f"{key}.actuators.{name}"
        if name not in inputs:
            raise ModelError(f"'{name}' is not an input of the model", **doc.err(akey))
        spec = _mapping(spec, doc, akey, True)
        _unknown(spec, ACTUATOR_KEYS, doc, akey)
        values = {k: parameter_value(v, doc.err(f"{akey}.{k}")) for k, v in spec.items()}
        delay = values.get("delay", 0.0)
        if delay < 0 or delay != int(delay) or delay > 1000:
            raise ModelError("delay is a whole number of samples, 0 to 1000", **doc.err(f"{akey}.delay"))
        for k in ("lag", "rate_limit", "overlap"):
            if k in values and not values[k] >= 0:
                raise ModelError(f"{k} must not be negative", **doc.err(f"{akey}.{k}"))
        if "rate_limit" in values and values["rate_limit"] == 0:
            raise ModelError("rate_limit must be positive", **doc.err(f"{akey}.rate_limit"))
        u = inputs[name]
        span = [abs(b) for b in (u.min, u.max) if b is not None]
        if "overlap" in values and span and values["overlap"] >= min(span):
            raise ModelError(f"overlap {values['overlap']:g} is outside the input's range", **doc.err(f"{akey}.overlap"))
        actuators.append(Actuator(name, int(delay), values.get("lag", 0.0), values.get("rate_limit"),
                                  values.get("overlap", 0.0)))
    return Plant(params, tuple(limits), tuple(actuators))


SIGNAL_CHECK_POINTS = 1001
SIGNAL_CHECK_OPS = 5000


def _check_signal(expr: sympy.Expr, duration: float, order: int, err: dict) -> None:
    """Refuse a scenario signal that is not real and finite on [0, duration], with its derivatives.

    The law needs derivatives of references and disturbances up to the
    relative degree (at most the number of states); derivatives are checked
    while their expression stays below SIGNAL_CHECK_OPS operations.
    """
    t = symbol("t")
    grid = np.linspace(0.0, duration, SIGNAL_CHECK_POINTS)
    current = expr
    for k in range(order + 1):
        what = "the signal" if k == 0 else f"its derivative of order {k}"
        try:
            fn = sympy.lambdify(t, current, modules="numpy")
            with np.errstate(all="ignore"):
                values = np.broadcast_to(np.asarray(fn(grid), dtype=complex), grid.shape)
        except (TypeError, ValueError, ZeroDivisionError, OverflowError, AttributeError):
            raise ModelError(f"{what} cannot be evaluated on [0, {duration:g}] s", **err) from None
        bad = ~np.isfinite(values) | (np.abs(np.imag(values)) > 1e-9 * np.maximum(1.0, np.abs(np.real(values))))
        if bad.any():
            at = float(grid[int(np.argmax(bad))])
            raise ModelError(f"{what} is not real and finite at t = {at:g} s (within [0, {duration:g}] s)",
                             **err)
        if k == order or sympy.count_ops(current) > SIGNAL_CHECK_OPS:
            return
        current = sympy.diff(current, t)


def _signals(raw: Any, allowed: list[str], t: dict, doc: _Doc, key: str, all_required: bool):
    raw = _mapping(raw, doc, key)
    _unknown(raw, set(allowed), doc, key)
    out = {}
    for name in allowed:
        if name not in raw:
            if all_required:
                raise ModelError(f"missing signal for '{name}'", **doc.err(key))
            out[name] = sympy.Integer(0)
            continue
        expr = _parse(raw[name], t, doc, f"{key}.{name}")
        if not isinstance(expr, sympy.Expr):
            raise ModelError("expected a numeric expression of t", **doc.err(f"{key}.{name}"))
        out[name] = expr
    return out
