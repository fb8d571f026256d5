"""Records of a machine as engineers have them: CSV files with a header, read against the model.

A column is named by the model: `t`, an input, a measurement of `measurements:` (a sensor), a
disturbance (measured), or a state measured directly.  A unit in brackets (`s [mm]`, `t [ms]`,
`p_A [bar]`) is converted exactly into the model's unit; none means the model's unit.  The columns
`synth simulate` writes beside the readings (references, errors, status, estimates) are known and
set aside, so that a simulated run is a data set as it is; where the record holds a sensor's
column, the true states it also holds are set aside too (the fit uses what the firmware got).

A time that does not increase, a column the model does not know, a unit of another dimension, an
input outside its limits, too few samples: one located line, `FILE:LINE: column: message`.  A NaN
or empty reading is a missing measurement; a gap in time (more than GAP_FACTOR times the median
sample period) splits the record into segments, each with its own initial state.

Example:
    >>> import tempfile, os
    >>> from synth.model.loader import load_model
    >>> m = load_model("tests/models/first_order.yaml")
    >>> path = os.path.join(tempfile.mkdtemp(), "run.csv")
    >>> _ = open(path, "w").write("t [ms],u,h\\n0,0.1,0\\n10,0.1,0.01\\n20,0.1,\\n")
    >>> r = read_record(m, path)
    >>> r.t.tolist(), r.columns, int(r.missing)
    ([0.0, 0.01, 0.02], ('t', 'u', 'h'), 1)
"""
from __future__ import annotations

import csv
import hashlib
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from synth.errors import SynthError
from synth.model.model import Model
from synth.model.units import SECOND, UnitError, parse_unit
from synth.symbolic.calculus import derivative_symbol

#: a time step longer than this many median sample periods splits a record
GAP_FACTOR = 5.0
HEADER = re.compile(r"^\s*([^\[\]]+?)\s*(?:\[\s*([^\[\]]*?)\s*\])?\s*$")


class DataError(SynthError):
    """A data file synth cannot use as it is (located at its line and column)."""


@dataclass(frozen=True)
class Record:
    """One data file, in the model's units: per sample the time, the inputs (held until the next
    sample, as the firmware applies them), the disturbances (0 where the record has none), and the
    readings of each measured signal (NaN: missing).  `signals` names what each reading column is:
    ("meas", i) the model's i-th measurement, ("state", i) the i-th state itself."""
    path: str
    digest: str
    t: np.ndarray
    u: np.ndarray
    d: np.ndarray
    y: np.ndarray
    signals: tuple[tuple[str, int], ...]
    names: tuple[str, ...]
    #: the columns read (in the file's order) and those set aside, with why
    columns: tuple[str, ...]
    ignored: tuple[tuple[str, str], ...] = ()
    #: the disturbances the record does not hold (taken as 0)
    unmeasured_disturbances: tuple[str, ...] = ()
    #: [start, stop) sample ranges without a gap
    segments: tuple[tuple[int, int], ...] = ()
    #: per disturbance the index of the sensor that reads it as it is (-1: none), and that sensor's
    #: readings per sample (NaN: missing, or no such sensor): the fit takes such a disturbance as
    #: unknown at each sample, with the reading as its measurement (errors in variables)
    d_sensor: tuple[int, ...] = ()
    d_read: np.ndarray | None = None
    #: each sample's line in the file (for located messages about a sample)
    line_of: tuple[int, ...] = field(default=(), compare=False, repr=False)

    def line(self, k: int) -> int:
        """The file line of sample k (1: not known)."""
        return self.line_of[k] if 0 <= k < len(self.line_of) else 1

    @property
    def missing(self) -> int:
        return int(np.sum(np.isnan(self.y)))


def simulate_columns(model: Model) -> set[str]:
    """The names of the columns `synth simulate` writes besides states, inputs, disturbances and
    sensor readings (references, errors, status, estimates, the disturbances' derivatives)."""
    out = {"status"} | {f"{o.name}_ref" for o in model.outputs} | {f"e_{o.name}" for o in model.outputs}
    out |= {f"{v.name}_est" for v in model.states + model.disturbances}
    out |= {str(derivative_symbol(d.name, k)) for d in model.disturbances for k in range(1, 8)}
    out |= {f"{derivative_symbol(d.name, k)}_fed" for d in model.disturbances for k in range(8)}
    out |= {f"{d.name}_{k}_est" for d in model.disturbances for k in range(8)}
    out |= {f"{p.name}_est" for p in model.parameters}
    return out


def _unit_factor(model: Model, name: str, written: str | None, path: str, line: int) -> float:
    """The factor from the column's unit into the model's unit of `name` (1 without a unit)."""
    if not written:
        return 1.0
    report = model.units
    target = report.units.get(name) if report is not None and report.checked else None
    if name == "t":
        target = report.time_unit if report is not None and report.time_unit is not None else SECOND
    if target is None:
        for meas in model.measurements:
            if meas.name == name and meas.unit:
                target = parse_unit(meas.unit)
    try:
        given = parse_unit(written)
    except UnitError as exc:
        raise DataError(str(exc), file=path, line=line, key=name) from None
    if target is None:
        raise DataError(f"the model gives {name} no unit, so [{written}] cannot be converted: give the "
                        "column without a unit, in the model's", file=path, line=line, key=name)
    if not given.same_dimension(target):
        raise DataError(f"[{written}] is {given.si()}, not a unit of {name} ({target} = {target.si()})",
                        file=path, line=line, key=name)
    return float(given.scale / target.scale)


def read_record(model: Model, path: str | Path, minimum_samples: int = 2) -> Record:
    """Read one CSV record against `model` (see the module docstring)."""
    path = str(path)
    raw, rows = _rows(path)
    header = _header(model, rows, path)
    names = [n for n, _ in header]
    kinds = _Kinds(model)
    factors = [1.0 if kinds.extra_only(n) else _unit_factor(model, n, u, path, 1) for n, u in header]
    values, line_of = _values(rows[1:], names, factors, path)
    t = values[:, names.index("t")]
    _check_time(t, line_of, path)
    u = _inputs(model, values, names, line_of, path)
    signals, columns, ignored = _readings(model, names, kinds)
    d, unmeasured, d_sensor, d_read = _disturbances(model, values, names)
    if not columns:
        raise DataError("the record holds no reading to fit (a sensor of measurements:, or a state's column)",
                        file=path, line=1, key="header")
    y = np.stack([values[:, names.index(n)] for n in columns], axis=1)
    if len(t) < minimum_samples:
        raise DataError(f"{len(t)} samples; at least {minimum_samples} are needed for what is estimated",
                        file=path, line=line_of[-1] if line_of else 1, key="t")
    return Record(path, "sha256:" + hashlib.sha256(raw).hexdigest(), t, u, d, y, tuple(signals),
                  tuple(columns), tuple(names), tuple(ignored), tuple(unmeasured), _segments(t), d_sensor, d_read,
                  tuple(line_of))


class _Kinds:
    """What each column name of the model is: an input, a sensor, a state, a disturbance, or a
    column `synth simulate` writes besides (set aside)."""

    def __init__(self, model: Model):
        self.inputs = {u.name: i for i, u in enumerate(model.inputs)}
        self.meas = {mm.name: i for i, mm in enumerate(model.measurements)}
        self.states = {s.name: i for i, s in enumerate(model.states)}
        self.dists = {d.name: i for i, d in enumerate(model.disturbances)}
        self.extra = simulate_columns(model)

    def known(self, name: str) -> bool:
        return name == "t" or any(name in table for table in (self.inputs, self.meas, self.states, self.dists,
                                                               self.extra))

    def extra_only(self, name: str) -> bool:
        return name in self.extra and not any(name in table for table in (self.inputs, self.meas, self.states,
                                                                          self.dists))


def _rows(path: str) -> tuple[bytes, list[list[str]]]:
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise DataError(f"cannot read the data file: {exc.strerror or exc}", file=path, key="data") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise DataError("the data file is not UTF-8 text", file=path, key="data") from None
    rows = list(csv.reader(text.splitlines()))
    if not rows or not any(c.strip() for c in rows[0]):
        raise DataError("the data file has no header (its first line names the columns: t, inputs, sensors)",
                        file=path, line=1, key="header")
    return raw, rows


def _header(model: Model, rows: list[list[str]], path: str) -> list[tuple[str, str | None]]:
    """(name, unit as written or None) per column; every name known, t and every input there."""
    header = []
    for cell in rows[0]:
        match = HEADER.match(cell)
        if not match:
            raise DataError(f"column {cell!r}: write a name and an optional unit in brackets, e.g. 's [mm]'",
                            file=path, line=1, key=cell.strip() or "header")
        header.append((match.group(1), match.group(2)))
    names = [n for n, _ in header]
    for k, n in enumerate(names):
        if n in names[:k]:
            raise DataError("the column is there twice", file=path, line=1, key=n)
    if "t" not in names:
        raise DataError("the data file needs a time column 't' (a unit in brackets: 't [ms]')",
                        file=path, line=1, key="t")
    kinds = _Kinds(model)
    for n in names:
        if not kinds.known(n):
            raise DataError(f"a column the model does not know (it has inputs {', '.join(kinds.inputs) or 'none'}, "
                            f"sensors {', '.join(kinds.meas) or 'none'}, states {', '.join(kinds.states)}, "
                            f"disturbances {', '.join(kinds.dists) or 'none'})", file=path, line=1, key=n)
    missing = [u for u in kinds.inputs if u not in names]
    if missing:
        raise DataError(f"the record has no column for the input{'s' if len(missing) > 1 else ''} "
                        f"{', '.join(missing)}", file=path, line=1, key=missing[0])
    return header


def _values(rows, names, factors, path) -> tuple[np.ndarray, list[int]]:
    """The cells as numbers in the model's units (NaN: empty or NaN), and each row's file line."""
    values, line_of = [], []
    for r, row in enumerate(rows):
        line = r + 2
        if not any(c.strip() for c in row):
            continue
        if len(row) > len(names):
            raise DataError(f"{len(row)} cells, the header names {len(names)}", file=path, line=line, key="row")
        out = np.full(len(names), np.nan)
        for c, cell in enumerate(row):
            cell = cell.strip()
            if cell == "" or cell.lower() in ("nan", "na"):
                continue
            try:
                v = float(cell)
            except ValueError:
                raise DataError(f"{cell!r} is not a number", file=path, line=line, key=names[c]) from None
            if not math.isfinite(v):
                raise DataError(f"{cell!r} is not finite (a missing reading is an empty cell or NaN)",
                                file=path, line=line, key=names[c])
            out[c] = v * factors[c]
        values.append(out)
        line_of.append(line)
    return (np.array(values) if values else np.zeros((0, len(names)))), line_of


def _check_time(t: np.ndarray, line_of: list[int], path: str) -> None:
    for k in range(len(t)):
        if math.isnan(t[k]):
            raise DataError("the time is missing", file=path, line=line_of[k], key="t")
        if k and not t[k] > t[k - 1]:
            raise DataError(f"the time does not increase ({t[k]:.9g} after {t[k - 1]:.9g})",
                            file=path, line=line_of[k], key="t")


def _inputs(model: Model, values, names, line_of, path) -> np.ndarray:
    """The inputs per sample, each given at every sample and inside its declared limits."""
    u = np.zeros((len(values), len(model.inputs)))
    for i, spec in enumerate(model.inputs):
        col = values[:, names.index(spec.name)]
        u[:, i] = col
        for k, v in enumerate(col):
            if math.isnan(v):
                raise DataError("an input must be given at every sample", file=path, line=line_of[k], key=spec.name)
            if (spec.min is not None and v < spec.min) or (spec.max is not None and v > spec.max):
                raise DataError(f"{v:.6g} is outside the input's limits [{spec.min:g}, {spec.max:g}]",
                                file=path, line=line_of[k], key=spec.name)
    return u


def _readings(model: Model, names, kinds: _Kinds):
    """(signals, their column names, the columns set aside with why): the sensors, else the states;
    a sensor that reads a disturbance as it is is that disturbance's input, not a reading."""
    sensors = [n for n in names if n in kinds.meas]
    dist_syms = {d.sym: d.name for d in model.disturbances}
    as_input = {n: dist_syms[model.measurements[kinds.meas[n]].expr] for n in sensors
                if model.measurements[kinds.meas[n]].expr in dist_syms}
    signals, columns, ignored = [], [], []
    for n in names:
        if n in as_input:
            ignored.append((n, f"it reads the disturbance {as_input[n]} as it is: the fit takes it as that input"))
        elif n in kinds.meas:
            signals.append(("meas", kinds.meas[n]))
            columns.append(n)
        elif n in kinds.states:
            if sensors:
                ignored.append((n, "the record holds the model's sensors; a state's column is used only "
                                   "without them"))
            else:
                signals.append(("state", kinds.states[n]))
                columns.append(n)
        elif n in kinds.extra:
            ignored.append((n, "written by synth simulate; not a reading"))
    return signals, columns, ignored


def _disturbances(model: Model, values, names) -> tuple[np.ndarray, list[str], tuple[int, ...], np.ndarray]:
    """(each disturbance per sample: a sensor that reads it as it is (smoothed: the fit's first
    guess), else its own column, else 0; the disturbances without either; per disturbance the index
    of the sensor that reads it or -1; those sensors' raw readings, NaN elsewhere)."""
    d = np.zeros((len(values), len(model.disturbances)))
    read = np.full((len(values), len(model.disturbances)), np.nan)
    sensor = []
    unmeasured = []
    for i, dist in enumerate(model.disturbances):
        direct = [k for k, mm in enumerate(model.measurements) if mm.expr == dist.sym and mm.name in names]
        sensor.append(direct[0] if direct else -1)
        if direct:        # a sensor's noise fed as an input acts on the plant: smoothed, zero-phase
            column = values[:, names.index(model.measurements[direct[0]].name)]
            read[:, i] = column
            d[:, i] = _smoothed(_held(column))
        elif dist.name in names:
            d[:, i] = _held(values[:, names.index(dist.name)])
        else:
            unmeasured.append(dist.name)
    return d, unmeasured, tuple(sensor), read


def _held(col: np.ndarray) -> np.ndarray:
    """A disturbance's samples with each missing one holding the last (the first: the next) value."""
    out = col.copy()
    good = ~np.isnan(out)
    if not good.any():
        return np.zeros_like(out)
    idx = np.where(good, np.arange(len(out)), 0)
    np.maximum.accumulate(idx, out=idx)
    out = out[idx]
    first = int(np.argmax(good))
    out[:first] = col[first]
    return out


#: the window (samples) of the cubic Savitzky-Golay smoothing of a disturbance read by a sensor
SMOOTHING_WINDOW = 21


def _smoothed(col: np.ndarray) -> np.ndarray:
    """A sensor's reading of a disturbance as the fit's input: a cubic Savitzky-Golay smoothing over
    SMOOTHING_WINDOW samples (zero phase: the record is offline), which keeps a smooth force as it is
    and takes the sensor's white noise down by a factor of about three."""
    from scipy.signal import savgol_filter
    if len(col) < SMOOTHING_WINDOW:
        return col
    return savgol_filter(col, SMOOTHING_WINDOW, 3, mode="interp")


def _segments(t: np.ndarray) -> tuple[tuple[int, int], ...]:
    """[start, stop) index ranges of `t` without a gap (a step over GAP_FACTOR median periods)."""
    if len(t) < 2:
        return ((0, len(t)),)
    dt = np.diff(t)
    median = float(np.median(dt))
    cuts = [k + 1 for k, step in enumerate(dt) if step > GAP_FACTOR * median]
    bounds = [0] + cuts + [len(t)]
    return tuple((a, b) for a, b in zip(bounds[:-1], bounds[1:]) if b - a >= 2)
