"""Inverse dynamics (IDIM-LS): the parameters of a model linear in them, by weighted least squares
on the model's own equations, with the states and their derivatives from the readings filtered
zero-phase and differentiated.

When it fits: every state that the equations holding an estimated parameter use is read (a sensor
that reads it as it is, or its column) or is the derivative of one that is, through a row of the
dynamics free of the estimated parameters (`q: v` gives v from the position); each such equation is
linear in the estimated parameters once its denominator is cleared (`v: (F - F_v*v - F_c*s - OF)/M`
is fitted as `M*dv/dt = F - F_v*v - F_c*s - OF`, linear in M, F_v, F_c, OF); the sampling is
uniform (the filter needs it).  It does not simulate, so it cannot drift, needs no start and no
iteration; but it differentiates the readings, and noise and the filter's band set its bias.

The filter: a Butterworth low-pass of order FILTER_ORDER run forwards and backwards (zero phase) on
every column of the equations alike (readings, inputs, disturbances), so that the filtered
equation holds where the model does.  Its cutoff (`cutoff`, Hz; default `default_cutoff`):
CUTOFF_FACTOR times the band under which 99 % of the differentiated readings' power lies (the
motion), higher up to where the readings fall to NOISE_MARGIN times their noise, at most
MAX_CUTOFF of the Nyquist frequency, three digits.  An input is held over its sample (the
firmware holds it, as the other methods take it): the filtered staircase at a sample is the
filtered sequence half a sample earlier.  The samples within EDGE_PERIODS periods of the cutoff
of a segment's ends are left out (the filter's transient), the rest decimated by `decimation`
(the filtered rows' band is the cutoff: one row in fs / (4 cutoff) keeps it, as in Gautier's
parallel decimation).  A column of the equations that can jump as the states move (`can_jump`:
a switch, a sign, a pole) is wrong by the jump's height where the filter smears the states across
it: the rows within JUMP_PERIODS periods of the cutoff of a jump met along the record are left
out (counted).  Weights: each equation's residual rms of an unweighted first solution (two
steps); bounds: the declared min/max (bounded least squares).  The covariance is the sandwich of
weighted least squares with the scores' long-run covariance (Newey-West), since the residuals of
a filtered record are correlated (by the filter, and by what the model does not explain).

Example (the EMPS positioning axis of tests/records/emps, its position read by the encoder):
    >>> from synth.model.loader import load_model
    >>> m = load_model("tests/records/emps/emps.yaml")
    >>> st = structure(m, ["M", "F_v", "F_c", "OF"], (("meas", 0),))
    >>> [str(e) for e in st.equations], {m.states[k].name: s.order for k, s in st.sources.items()}
    (['M*dv/dt = -F_c*tanh(v/v_s) + F_d - F_v*v - OF + U*gtau'], {'q': 0, 'v': 1})
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import sympy

from synth.errors import SynthError
from synth.identification.data import Record
from synth.identification.residuals import residual_figures
from synth.model.model import Model, inline_definitions
from synth.symbolic.casadi_bridge import Translator

#: the Butterworth filter's order
FILTER_ORDER = 4
#: the cutoff over the frequency under which 99 % of the differentiated readings' power lies
CUTOFF_FACTOR = 5.0
#: the readings' spectrum over their noise's (power) that the cutoff keeps
NOISE_MARGIN = 100.0
#: the highest cutoff, as a fraction of the Nyquist frequency
MAX_CUTOFF = 0.4
#: periods of the cutoff left out at each end of a segment (the filter's transient)
EDGE_PERIODS = 3.0
#: a column step over this many times its median step is a jump (rows near it are left out)
JUMP = 100.0
#: periods of the cutoff left out on each side of a jump
JUMP_PERIODS = 1.0
#: a sample step further than this fraction from the segment's median is not uniform sampling
UNIFORM = 1e-3


class InverseDynamicsError(SynthError):
    """A model or record the inverse-dynamics method cannot take (located; the other method may)."""


@dataclass(frozen=True)
class StateSource:
    """A state from the readings: the `order`-th derivative of reading column `column`, over `gain`
    (the reading is gain times the state, each derivative through a row `x_j: c x_k` times c)."""
    column: int
    order: int
    gain: sympy.Expr


@dataclass(frozen=True)
class Equation:
    """One row of the dynamics fitted: `denominator * d(state)/dt = ...`, written as the residual
    `known + sum(regressors[j] * theta[j])` (zero where the model holds)."""
    state: int
    name: str
    denominator: sympy.Expr
    regressors: tuple[sympy.Expr, ...]
    known: sympy.Expr
    rhs: sympy.Expr

    def __str__(self) -> str:
        left = f"d{self.name}/dt" if self.denominator == 1 else f"{self.denominator}*d{self.name}/dt"
        return f"{left} = {self.rhs}"


@dataclass(frozen=True)
class Structure:
    """The equations fitted and where each state they use comes from (state index -> source)."""
    equations: tuple[Equation, ...]
    sources: dict
    derivative: sympy.Symbol


@dataclass(frozen=True)
class InverseFit:
    """The solution: estimates, their covariance, the information matrix (per unit of each
    parameter), which ended at a bound, and per equation its figures."""
    theta: np.ndarray
    covariance: np.ndarray
    information: np.ndarray
    at_bound: tuple[bool, ...]
    residual_variance: float
    equations: dict
    cutoff: float
    decimation: int
    rows: int
    #: samples no row came from (runs between missing readings or gaps too short for the filter,
    #: rows that are not finite), and the rows left out near a jump (`_near_jumps`)
    left_out: int
    near_jumps: int


def structure(model: Model, estimate: list[str], signals) -> Structure:
    """The equations of `estimate` and the states' sources, or a located refusal saying why the
    model does not fit the method (see the module docstring)."""
    table = inline_definitions(model.definitions)
    dynamics = [f.xreplace(table) for f in model.dynamics]
    params = {p.name: p.sym for p in model.parameters}
    theta = [params[n] for n in estimate]
    sources = _sources(model, dynamics, set(theta), signals, table)
    dx = sympy.Symbol("__dxdt")
    equations = []
    for i, f in enumerate(dynamics):
        if not f.free_symbols & set(theta):
            continue
        name = model.states[i].name
        where = model.where(f"dynamics.{name}")
        if i not in sources:
            raise InverseDynamicsError(
                f"the inverse model needs d{name}/dt, and {name} is neither read (a sensor of it as it is, or its "
                "column) nor the derivative of a state that is: use --method shooting", **where)
        missing = [model.states[k].name for k, s in enumerate(model.state_syms) if s in f.free_symbols
                   and k not in sources]
        if missing:
            raise InverseDynamicsError(
                f"the equation of {name} uses {', '.join(missing)}, which the records neither read nor give as a "
                "derivative of a state they read: use --method shooting", **where)
        equations.append(_linear(f, theta, dx, i, name, where))
    if not any(e.known != 0 for e in equations):
        raise InverseDynamicsError(
            "every term of the fitted equations holds an estimated parameter, so their scale is not determined "
            "(all of them zero fits): keep one of them at its value", **model.where("parameters"))
    return Structure(tuple(equations), sources, dx)


def _sources(model: Model, dynamics, theta: set, signals, table) -> dict:
    """State index -> StateSource: the states read as they are, then the derivatives through rows
    `x_j: c x_k` (c free of states, inputs, disturbances and estimated parameters)."""
    states = list(model.state_syms)
    out = {}
    for column, (kind, i) in enumerate(signals):
        if kind == "state":
            out.setdefault(i, StateSource(column, 0, sympy.Integer(1)))
            continue
        expr = model.measurements[i].expr.xreplace(table)
        held = [k for k, s in enumerate(states) if s in expr.free_symbols]
        if len(held) != 1:
            continue
        gain = sympy.simplify(expr / states[held[0]])
        if not gain.free_symbols & (set(states) | theta | set(model.input_syms) | set(model.disturbance_syms)) \
                and gain != 0:
            out.setdefault(held[0], StateSource(column, 0, gain))
    grown = True
    while grown:
        grown = False
        for j, src in list(out.items()):
            f = dynamics[j]
            held = [k for k, s in enumerate(states) if s in f.free_symbols]
            if len(held) != 1 or held[0] in out:
                continue
            c = sympy.simplify(f / states[held[0]])
            fixed = set(states) | theta | set(model.input_syms) | set(model.disturbance_syms)
            if c != 0 and not c.free_symbols & fixed:
                out[held[0]] = StateSource(src.column, src.order + 1, src.gain * c)
                grown = True
    return out


def _linear(f, theta: list, dx, i: int, name: str, where: dict) -> Equation:
    """The row `dx = f` as a residual linear in theta: as it is where f is, else with f's
    denominator cleared; a located refusal naming the parameters that enter otherwise."""
    num, den = sympy.fraction(sympy.together(f))
    forms = [(sympy.Integer(1), f)] + ([(den, num)] if den != 1 else [])
    for d, rhs in forms:
        residual = sympy.expand(d * dx - rhs) if d != 1 else dx - rhs
        regressors = [sympy.diff(residual, t) for t in theta]
        if any(g.free_symbols & set(theta) for g in regressors):
            continue
        known = residual.xreplace({t: 0 for t in theta})
        if known.has(sympy.zoo, sympy.nan, sympy.oo):
            continue
        return Equation(i, name, d, tuple(regressors), known, rhs)
    d, rhs = forms[-1]
    residual = sympy.expand(d * dx - rhs)
    entering = [str(t) for t in theta if sympy.diff(residual, t).free_symbols & set(theta)]
    raise InverseDynamicsError(
        f"the equation of {name} is not linear in {', '.join(entering)}, not even with its denominator cleared: "
        "the inverse model takes models linear in their parameters; use --method shooting", **where)


def uniform_step(record: Record, a: int, b: int) -> float:
    """The sample period of segment [a, b), or a located refusal where the sampling is not uniform."""
    dt = np.diff(record.t[a:b])
    h = float(np.median(dt))
    off = int(np.argmax(np.abs(dt - h)))
    if abs(dt[off] - h) > UNIFORM * h:
        raise InverseDynamicsError(
            f"the sample period goes from {h:.6g} to {dt[off]:.6g} s here: the inverse model filters the readings, "
            "which needs a uniform sampling; use --method shooting, which takes any",
            file=record.path, line=record.line(a + off + 1), key="t")
    return h


def _band(x: np.ndarray, h: float) -> float:
    """The frequency (Hz) under which 99 % of the power of x's first difference lies."""
    dx = np.diff(x)
    dx = dx - dx.mean()
    power = np.abs(np.fft.rfft(dx)) ** 2
    if power.sum() <= 0:
        return 0.0
    freq = np.fft.rfftfreq(len(dx), h)
    return float(freq[min(int(np.searchsorted(np.cumsum(power) / power.sum(), 0.99)), len(freq) - 1)])


def _runs(record: Record, columns: list[int], a: int, b: int) -> list[tuple[int, int]]:
    """The runs within [a, b) where every reading of `columns` is there (a missing one splits)."""
    good = np.all(np.isfinite(record.y[a:b][:, columns]), axis=1) if columns else np.ones(b - a, bool)
    out, start = [], None
    for k, g in enumerate(np.append(good, False)):
        if g and start is None:
            start = k
        elif not g and start is not None:
            out.append((a + start, a + k))
            start = None
    return out


def _above_noise(y: np.ndarray, h: float, noise: float | None, band: float) -> float:
    """The lowest frequency (Hz) over `band` at which the reading's spectrum (Hann window, linear
    trend removed, a running median over 1 % of its bins) falls under NOISE_MARGIN times its
    noise's: the declared noise (white), else the median of the spectrum's top quarter."""
    from scipy.ndimage import median_filter
    n = len(y)
    k = np.arange(n, dtype=float)
    y = y - np.polyval(np.polyfit(k, y, 1), k)
    w = np.hanning(n)
    power = np.abs(np.fft.rfft(y * w)) ** 2
    freq = np.fft.rfftfreq(n, h)
    floor = noise ** 2 * float(np.sum(w ** 2)) if noise else float(np.median(power[(3 * len(power)) // 4:]))
    smooth = median_filter(power, size=max(3, len(power) // 100) | 1, mode="nearest")
    under = np.flatnonzero((freq >= band) & (smooth < NOISE_MARGIN * floor))
    return float(freq[under[0]]) if under.size else 0.5 / h


def default_cutoff(model: Model, records, st: Structure) -> float:
    """The filter's cutoff (Hz): CUTOFF_FACTOR times the motion's band (where 99 % of the
    differentiated readings' power lies), higher up to where the readings fall to NOISE_MARGIN
    times their noise (the filter then keeps all that is not noise), at most MAX_CUTOFF of the
    Nyquist frequency; three digits."""
    columns = sorted({s.column for s in st.sources.values()})
    signals = records[0].signals
    noise = {c: model.measurements[signals[c][1]].noise if signals[c][0] == "meas" else None for c in columns}
    runs, nyquist = [], math.inf
    for r in records:
        for a, b in r.segments:
            h = uniform_step(r, a, b)
            nyquist = min(nyquist, 0.5 / h)
            runs += [(r, lo, hi, h) for lo, hi in _runs(r, columns, a, b) if hi - lo > 8]
    band = max([0.0] + [_band(r.y[lo:hi, c], h) for r, lo, hi, h in runs for c in columns])
    clean = min([math.inf] + [_above_noise(r.y[lo:hi, c], h, noise[c], band)
                              for r, lo, hi, h in runs for c in columns])
    cutoff = min(max(CUTOFF_FACTOR * band, clean if math.isfinite(clean) else 0.0), MAX_CUTOFF * nyquist)
    return float(f"{(cutoff if cutoff > 0 else MAX_CUTOFF * nyquist):.3g}")


class _Rows:
    """The equations' rows of the records: per equation the matrix of regressors and the known
    column, from the filtered, differentiated readings (see the module docstring)."""

    def __init__(self, model: Model, st: Structure, estimate: list[str], cutoff: float):
        import casadi as ca
        self.model, self.st, self.cutoff = model, st, cutoff
        names = [p.name for p in model.parameters]
        self.p = np.array([p.value for p in model.parameters], dtype=float)
        self.index = [names.index(n) for n in estimate]
        nx, nu, nd = len(model.states), len(model.inputs), len(model.disturbances)
        x, u = ca.SX.sym("x", nx), ca.SX.sym("u", nu)
        d, p, dx = ca.SX.sym("d", max(nd, 1)), ca.SX.sym("p", len(self.p)), ca.SX.sym("dx")
        env = dict(zip(model.state_syms, ca.vertsplit(x)))
        env.update(zip(model.input_syms, ca.vertsplit(u)))
        env.update(zip(model.disturbance_syms, ca.vertsplit(d)[:nd]))
        env.update(zip([q.sym for q in model.parameters], ca.vertsplit(p)))
        env[st.derivative] = dx
        tr = Translator(env)
        self.functions = [ca.Function(f"rows_{e.name}", [x, u, d, p, dx],
                                      [ca.vertcat(tr(e.known), *[tr(g) for g in e.regressors])])
                          for e in st.equations]
        gains = Translator(dict(zip([q.sym for q in model.parameters], [ca.DM(v) for v in self.p])))
        self.gain = {k: float(gains(s.gain)) if s.gain.free_symbols else float(s.gain) for k, s in st.sources.items()}
        self.rows: list[list[np.ndarray]] = [[] for _ in st.equations]
        states = set(model.state_syms)
        self.jumpy = [[can_jump(g, states) for g in (e.known,) + e.regressors] for e in st.equations]
        self.dropped = 0
        self.near_jumps = 0
        self.decimation = 1

    def add(self, record: Record) -> None:
        from scipy.signal import butter
        columns = sorted({s.column for s in self.st.sources.values()})
        for a, b in record.segments:
            h = uniform_step(record, a, b)
            sos = butter(FILTER_ORDER, self.cutoff * 2.0 * h, output="sos")
            edge = int(math.ceil(EDGE_PERIODS / (self.cutoff * h)))
            self.decimation = max(1, int(1.0 / (4.0 * self.cutoff * h)))
            for lo, hi in _runs(record, columns, a, b):
                if hi - lo <= 2 * edge + 3 * FILTER_ORDER * 2:
                    self.dropped += hi - lo
                    continue
                self._run(record, lo, hi, h, sos, edge)

    def _run(self, record: Record, lo: int, hi: int, h: float, sos, edge: int) -> None:
        from scipy.signal import sosfiltfilt
        n = hi - lo
        orders = {}
        for k, s in self.st.sources.items():
            orders[s.column] = max(orders.get(s.column, 0), s.order + 1)
        derived = {}
        for c, top in orders.items():
            series = [sosfiltfilt(sos, record.y[lo:hi, c])]
            for _ in range(top):
                series.append(np.gradient(series[-1], h))
            derived[c] = series
        x = np.zeros((n, len(self.model.states)))
        for k, s in self.st.sources.items():
            x[:, k] = derived[s.column][s.order] / self.gain[k]
        t = record.t[lo:hi]
        u = np.column_stack([np.interp(t - h / 2, t, sosfiltfilt(sos, record.u[lo:hi, j]))
                             for j in range(record.u.shape[1])]) if record.u.shape[1] else np.zeros((n, 0))
        nd = record.d.shape[1]
        d = np.column_stack([sosfiltfilt(sos, record.d[lo:hi, j]) if np.any(record.d[lo:hi, j]) else record.d[lo:hi, j]
                             for j in range(nd)]) if nd else np.zeros((n, 1))
        blocks = []
        for e, f in zip(self.st.equations, self.functions):
            s = self.st.sources[e.state]
            dx = derived[s.column][s.order + 1] / self.gain[e.state]
            blocks.append(np.array(f.map(n)(x.T, u.T, d.T, np.repeat(self.p[:, None], n, 1), dx[None, :])).T)
        near = _near_jumps(blocks, self.jumpy, int(math.ceil(JUMP_PERIODS / (self.cutoff * h))))
        keep = np.zeros(n, dtype=bool)
        keep[edge:n - edge:self.decimation] = True
        self.near_jumps += int(np.sum(keep & near))
        keep &= ~near
        for out, rows in zip(blocks, self.rows):
            good = keep & np.all(np.isfinite(out), axis=1)
            self.dropped += int(np.sum(keep & ~good))
            rows.append(out[good])


def can_jump(expr: sympy.Basic, states: set) -> bool:
    """Whether `expr` may jump as the states move: a Piecewise or a sign of theirs, an atan2's cut,
    a tangent's or a quotient's pole (a smooth function, however steep, such as a friction's
    tanh(v / v_s), does not)."""
    for node in sympy.preorder_traversal(expr):
        if not node.free_symbols & states:
            continue
        if isinstance(node, (sympy.Piecewise, sympy.sign, sympy.atan2, sympy.tan, sympy.log)):
            return True
        if node.is_Pow and node.exp.is_negative and node.base.free_symbols & states:
            return True
    return False


def _near_jumps(blocks, jumpy, width: int) -> np.ndarray:
    """The samples within `width` of a jump in a column that `can_jump` (per block, per column:
    `jumpy`): a step between two samples over JUMP times the column's median step (a sign, a
    switch, a pole met along the record).  The filter smears the readings over about a period of
    its cutoff; a column that jumps, evaluated on the smeared states, is wrong there by the jump's
    height."""
    n = len(blocks[0])
    near = np.zeros(n, dtype=bool)
    for out, flags in zip(blocks, jumpy):
        with np.errstate(invalid="ignore"):
            steps = np.abs(np.diff(out, axis=0))
        for col in steps.T[list(flags)]:
            finite = col[np.isfinite(col)]
            if not finite.size:
                continue
            typical = max(float(np.median(finite)), 1e-12 * float(np.max(finite)))
            for k in np.flatnonzero(col > JUMP * typical):
                near[max(0, k - width):k + width + 2] = True
    return near


def _long_run(A: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The long-run covariance of the scores A_k r_k (Newey and West: Bartlett weights over
    NW_LAGS(n) lags), so that residuals the filter and the model's error correlate count as the
    fewer independent ones they are."""
    g = A * r[:, None]
    out = g.T @ g
    lags = int(math.floor(4.0 * (len(r) / 100.0) ** (2.0 / 9.0)))
    for lag in range(1, min(lags, len(r) - 1) + 1):
        c = g[lag:].T @ g[:-lag]
        out += (1.0 - lag / (lags + 1.0)) * (c + c.T)
    return out


def fit(model: Model, records, estimate: list[str], cutoff: float | None = None) -> InverseFit:
    """The inverse-dynamics estimates of `estimate` from `records` (see the module docstring)."""
    from scipy.optimize import lsq_linear
    st = structure(model, estimate, records[0].signals)
    if cutoff is None:
        cutoff = default_cutoff(model, records, st)
    for r in records:
        for a, b in r.segments:
            h = uniform_step(r, a, b)
            if cutoff * 2.0 * h >= 1.0 - 1e-9:
                raise InverseDynamicsError(
                    f"the cutoff {cutoff:g} Hz is not below this record's Nyquist frequency ({0.5 / h:g} Hz, a sample "
                    f"every {h:g} s): give one under it (the default takes at most {MAX_CUTOFF:g} of it)",
                    file=r.path, line=r.line(a), key="cutoff")
    rows = _Rows(model, st, estimate, cutoff)
    for r in records:
        rows.add(r)
    blocks = [np.vstack(b) if b else np.zeros((0, len(estimate) + 1)) for b in rows.rows]
    total = sum(len(b) for b in blocks)
    if total and not any(np.any(b[:, 0] != 0) for b in blocks):
        raise InverseDynamicsError(
            "every term these records give the fitted equations holds an estimated parameter (the others are 0 "
            "here), so their scale is not determined (all of them zero fits): keep one of them at its value, or "
            "give a record with the terms that are 0 in these", **model.where("parameters"))
    if total < 10 * len(estimate):
        last = records[-1]
        raise InverseDynamicsError(
            f"{total} rows of the equations after the filter's edges ({rows.dropped} samples left out): too few for "
            f"{len(estimate)} parameters; give longer records or use --method shooting",
            file=last.path, line=1, key="t")
    params = {p.name: p for p in model.parameters}
    scale = np.array([abs(params[n].value) if params[n].value else 1.0 for n in estimate])
    lo = np.array([-np.inf if params[n].min is None else params[n].min for n in estimate]) / scale
    hi = np.array([np.inf if params[n].max is None else params[n].max for n in estimate]) / scale
    weights = [1.0 / max(float(np.sqrt(np.mean(b[:, 0] ** 2))), 1e-300) for b in blocks]
    for _ in range(2):
        A = np.vstack([w * b[:, 1:] * scale[None, :] for w, b in zip(weights, blocks)])
        y = np.concatenate([-w * b[:, 0] for w, b in zip(weights, blocks)])
        z = lsq_linear(A, y, bounds=(lo, hi), method="bvls").x
        residuals = [b[:, 0] + b[:, 1:] @ (z * scale) for b in blocks]
        weights = [1.0 / max(float(np.sqrt(np.mean(e ** 2))), 1e-300) for e in residuals]
    A = np.vstack([w * b[:, 1:] * scale[None, :] for w, b in zip(weights, blocks)])
    r = np.concatenate([w * e for w, e in zip(weights, residuals)])
    s2 = float(r @ r / max(len(r) - len(estimate), 1))
    info = A.T @ A
    try:
        inv = np.linalg.inv(info)
    except np.linalg.LinAlgError:
        inv = np.linalg.pinv(info)
    spread = np.zeros_like(info)
    k0 = 0
    for b in blocks:
        spread += _long_run(A[k0:k0 + len(b)], r[k0:k0 + len(b)])
        k0 += len(b)
    cov = len(r) / max(len(r) - len(estimate), 1) * inv @ spread @ inv * np.outer(scale, scale)
    # a direction the rows do not determine (a column that is zero, or a combination of the others,
    # along these records): the parameters in it have no finite variance (`identify` names them)
    w, v = np.linalg.eigh(info)
    for k in np.flatnonzero(w <= 1e-12 * max(float(w[-1]), 1e-300)):
        for i in np.flatnonzero(np.abs(v[:, k]) > 0.1):
            cov[i, :] = cov[:, i] = 0.0
            cov[i, i] = np.inf
    at_bound = tuple(bool(np.isfinite(b) and abs(v - b) <= 1e-9 * max(abs(b), 1.0))
                     for v, bounds in zip(z, zip(lo, hi)) for b in [min(bounds, key=lambda q: abs(v - q))])
    table = {}
    for e, b, res in zip(st.equations, blocks, residuals):
        target = -b[:, 0]                   # the terms without an estimated parameter: what the rest explains
        table[e.name] = {"equation": str(e), **residual_figures(res, target), "rows": int(len(res))}
    return InverseFit(z * scale, cov, info / np.outer(scale, scale), at_bound, s2, table, cutoff,
                      rows.decimation, total, rows.dropped, rows.near_jumps)
