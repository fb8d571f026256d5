"""Every file synth writes and reads again round-trips, in a form any YAML reader takes as numbers.

A design record over random values (hypothesis: tiny, huge, negative and integral floats in every
numeric key, every optional key) is written by `record_text` and read back by `read_record_text`
to the same record; each number it writes is a float or an int under YAML 1.1 (PyYAML reads
`8e-05` as a string) and under YAML 1.2's core schema (its regular expressions, written here from
the specification), and PyYAML reads the same values.  A magnetic levitation's record with an
inductance of 8e-05 stopped every build at "'8e-05' is not a finite number".  The identification
record over random estimates, units, file names and either method reads back as the numbers and
texts it was written from (a unit or a file name with a control character made it unreadable: its
strings are now written as the design record's are).
"""
from __future__ import annotations

import math
import re

import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from synth.design.record import DesignRecord, RecordedCase, read_record_text, record_text

#: YAML 1.2 core schema (10.3.2): int and float scalars
YAML12_INT = re.compile(r"^[-+]?[0-9]+$")
YAML12_FLOAT = re.compile(r"^[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?$")
#: YAML 1.1 (yaml.org/type/float, int): a float needs a dot; an exponent needs its sign
YAML11_FLOAT = re.compile(r"^[-+]?([0-9][0-9_]*)?\.[0-9.]*([eE][-+][0-9]+)?$")
YAML11_INT = re.compile(r"^[-+]?(0|[1-9][0-9_]*)$")

numbers = st.one_of(
    st.floats(allow_nan=False, allow_infinity=False, width=64),
    st.floats(min_value=1e-310, max_value=1e-4),
    st.floats(min_value=1e15, max_value=1e300),
    st.integers(min_value=-10 ** 15, max_value=10 ** 15).map(float),
    st.sampled_from([8e-05, 1e-05, 1.2e9, 0.0, -0.0, 1e16, 100.0, 5e-324]),
)
names = st.from_regex(r"[A-Za-z][A-Za-z0-9_]{0,6}", fullmatch=True)
poles = st.tuples(st.floats(-1e6, -1e-6), st.floats(0, 1e6)).map(
    lambda t: (complex(t[0], t[1]), complex(t[0], -t[1])) if t[1] else (complex(t[0]), complex(t[0])))


@st.composite
def records(draw):
    outputs = draw(st.lists(names, min_size=1, max_size=2, unique=True))
    pole_sets = st.fixed_dictionaries({o: poles for o in outputs})
    scenarios = tuple(draw(st.lists(names, min_size=1, max_size=3, unique=True)))
    cases = tuple(RecordedCase(draw(st.text(min_size=1, max_size=12)),
                               draw(st.dictionaries(names, numbers, max_size=3)),
                               {s: draw(st.one_of(numbers, st.none())) for s in scenarios},
                               draw(st.sampled_from(["stable", "marginal", "unstable"])))
                  for _ in range(draw(st.integers(1, 3))))
    schedule = None
    if draw(st.booleans()):
        schedule = (({"p": "min"}, draw(pole_sets)), ({"p": "max"}, draw(pole_sets)))
    return DesignRecord(
        draw(st.text(min_size=1, max_size=10)), "sha256:" + draw(st.text("0123456789abcdef", min_size=4, max_size=8)),
        "0.1.0", draw(pole_sets), draw(pole_sets), draw(st.booleans()), draw(st.text(max_size=40)),
        draw(st.floats(min_value=1e-9, max_value=1e3)), scenarios, cases,
        draw(st.dictionaries(names, numbers, max_size=3)),
        step_poles=draw(st.one_of(st.none(), pole_sets)), schedule=schedule,
        controller_model=draw(st.dictionaries(names, numbers, max_size=3)),
        process_noise=draw(st.dictionaries(names, numbers.filter(lambda v: v != 0), max_size=3)))


def _scalars(text: str) -> list[str]:
    """The plain numeric-looking scalars of the record's flow mappings and lists."""
    found = []
    for line in text.splitlines():
        if line.lstrip().startswith("#") or line.startswith("reason:"):
            continue
        for m in re.finditer(r"(?:[:\[,]\s*)(-?[0-9.][0-9.eE+\-]*)(?=[,}\]\s]|$)", line):
            found.append(m.group(1))
    return found


@settings(max_examples=150, deadline=None)
@given(records())
def test_a_design_record_reads_back_as_it_was_written(record):
    text = record_text(record)
    again = read_record_text(text, "m.design.yaml")
    assert again == record
    signs = [math.copysign(1, v) for c in record.cases for v in c.parameters.values()]
    assert signs == [math.copysign(1, v) for c in again.cases for v in c.parameters.values()]


@settings(max_examples=150, deadline=None)
@given(records())
def test_every_number_a_record_writes_is_a_number_in_yaml_1_1_and_1_2(record):
    text = record_text(record)
    for scalar in _scalars(text):
        assert YAML12_INT.match(scalar) or YAML12_FLOAT.match(scalar), scalar
        assert YAML11_INT.match(scalar) or YAML11_FLOAT.match(scalar), scalar
    loaded = yaml.safe_load(text)          # PyYAML: YAML 1.1
    for key in ("controller_model", "process_noise", "search"):
        for name, value in (loaded.get(key) or {}).items():
            assert isinstance(value, (int, float)) and not isinstance(value, bool), (key, name, value)
            assert float(value) == getattr(record, key if key != "search" else "search")[name]


@st.composite
def identifications(draw):
    """An identification as `record_text` writes it: random estimates (an undetermined one with an
    infinite std and an unbounded interval), units and file names with quotes and backslashes,
    either method's record."""
    from types import SimpleNamespace
    from synth.identification.fit import Estimate, Identification
    from synth.model.loader import load_model
    params = draw(st.lists(names, min_size=1, max_size=4, unique=True))
    estimates = []
    for n in params:
        value, std = draw(numbers), draw(st.one_of(numbers.map(abs), st.just(math.inf)))
        lo, hi = (-math.inf, math.inf) if math.isinf(std) else (draw(numbers), draw(numbers))
        estimates.append(Estimate(n, value, std, (lo, hi), draw(st.text(max_size=8)), draw(numbers), False))
    if draw(st.booleans()):
        method = {"name": "inverse dynamics", "cutoff_hz": draw(st.floats(min_value=1e-3, max_value=1e6)),
                  "decimation": draw(st.integers(1, 50)), "rows": draw(st.integers(10, 10 ** 7))}
    else:
        method = {"name": "multiple shooting", "segment_samples": draw(st.integers(2, 100)),
                  "substeps": draw(st.integers(1, 400)), "disturbances_fitted": draw(st.lists(names, max_size=2))}
    files = [SimpleNamespace(path=draw(st.text(min_size=1, max_size=10).filter(lambda s: "/" not in s and
                                                                               s not in (".", ".."))),
                             digest="sha256:" + draw(st.text("0123456789abcdef", min_size=4, max_size=8)),
                             t=[0.0] * draw(st.integers(2, 9))) for _ in range(draw(st.integers(1, 2)))]
    return Identification(load_model("tests/models/first_order.yaml"), tuple(files), tuple(estimates), (),
                          method, {}, {}, tuple(draw(st.lists(st.text(max_size=20), max_size=2))))


@settings(max_examples=100, deadline=None)
@given(identifications())
def test_an_identification_record_reads_as_the_numbers_it_was_written_from(result):
    """The identification record (synth/identification/fit.py: record_text), read by PyYAML (1.1):
    every estimate, std and interval end the number it was (null where it is not finite), every
    text as it was, every number a number under YAML 1.1 and 1.2."""
    from synth.identification.fit import record_text
    text = record_text(result, "0.1.0")
    loaded = yaml.safe_load(text)

    def same(written, value):
        if not math.isfinite(value):
            return written is None
        return isinstance(written, (int, float)) and not isinstance(written, bool) and float(written) == value
    for e in result.estimates:
        row = loaded["parameters"][e.name]
        assert same(row["value"], e.value) and same(row["std"], e.std), (e, row)
        assert same(row["interval"][0], e.interval[0]) and same(row["interval"][1], e.interval[1]), (e, row)
        assert row["unit"] == e.unit
    assert [d["file"] for d in loaded["data"]] == [r.path for r in result.records]
    assert [d["samples"] for d in loaded["data"]] == [len(r.t) for r in result.records]
    method = loaded["method"]
    assert method["name"] == result.method["name"]
    for key in ("cutoff_hz", "decimation", "rows", "segment_samples", "substeps"):
        if key in result.method:
            assert same(method[key], float(result.method[key])), (key, method[key])
    assert loaded.get("not_identifiable", []) == list(result.unidentifiable)
    for scalar in _scalars(text):
        assert YAML12_INT.match(scalar) or YAML12_FLOAT.match(scalar), scalar
        assert YAML11_INT.match(scalar) or YAML11_FLOAT.match(scalar), scalar
