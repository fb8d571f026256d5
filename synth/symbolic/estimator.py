"""Estimator design: ControlLaw + measurements -> EstimatorDesign (what the firmware reconstructs, and how).

The law needs every state, each disturbance with its derivatives up to the
order it uses, and the reference with its derivatives.  Whatever the
`measurements:` section does not give directly is reconstructed by one of two
generated designs (docs/guides/estimators.md):

* `ekf`: an extended Kalman filter on the augmented state z = (x, d, d', ...):
  each disturbance the law uses becomes an integrator chain up to the order the
  law needs, driven by white noise at its top (a disturbance observer; the law
  then also runs without a force sensor).  The prediction integrates the
  model's own equations over the sample (RK4 substeps) together with their
  tangent (the exact Jacobian of the discrete map, from SymPy Jacobians taken
  through the definitions by the chain rule); the update processes the
  measurements one at a time (diagonal R, no matrix inverse).  Covariances
  live in coordinates scaled by each quantity's typical magnitude, so that a
  float32 build can hold pressures of 1e7 Pa beside positions of 1e-6 m.
* `filters`: state-variable derivative filters on measured signals, for
  quantities that are derivatives of measured ones (a state whose equation is
  another measured state, or a measured disturbance's derivatives): a cascade
  of n equal first-order lags (corner w), discretized exactly in closed form;
  its derivatives up to n - 1 are algebraic in the cascade's state.

`auto` picks `filters` when every state and every disturbance the law uses is
measured directly (only disturbance derivatives are missing), else `ekf`.
A quantity the chosen design cannot reconstruct is a located `measurements:`
error: unobservable directions are found by the rank of the linearized
observability matrix at points of the analysis' sampling domain.

Example:
    >>> from synth import analyze, derive_law, load_model
    >>> law = derive_law(analyze(load_model("examples/hydraulic_cylinder.yaml")))
    >>> design = design_estimator(law)
    >>> design.kind, design.z_names
    ('ekf', ('x1', 'x2', 'x3', 'x4', 'F_d_0', 'F_d_1', 'E_oil', 'm_ta', 'F_c'))
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from fractions import Fraction

import mpmath

import numpy as np
import sympy

from synth.errors import ModelError, UnobservableParameter
from synth.model.model import Measurement, Model, inline_definitions
from synth.model.expressions import symbol
from synth.symbolic.calculus import derivative_symbol
from synth.symbolic.contract import fallback_value
from synth.model.time_signals import derivative_functions
from synth.symbolic.domain import _anchors, _scale, sample
from synth.symbolic.law import ControlLaw, per_law
from synth.symbolic.sign_facts import SqrtNear, proven_forms, sqrt_near

#: relative singular-value threshold of the observability rank test
OBSERVABILITY_TOL = 1e-9
#: below this smallest relative singular value (at the best sampled point) the design warns: the
#: estimates of the weak direction converge slowly and follow noise and model errors
WEAK_OBSERVABILITY = 1e-5
#: default tuning, relative to each quantity's typical magnitude (docs/guides/estimators.md)
DEFAULT_STATE_NOISE = 1e-2      # per sqrt(s)
DEFAULT_CHAIN_NOISE = 10.0      # the top derivative of a disturbance chain, per sqrt(s)
DEFAULT_MEAS_NOISE = 1e-3
#: the default innovation gate [stds]: a reading whose innovation exceeds it is rejected, not fused.
#: Wide: an EKF whose model is off (the cylinder without its force sensor on a plant with another
#: mass) sees innovations of up to 47 stds that are no fault; a gross fault (an encoder 0.17 m off,
#: a huge value, a raw bit pattern, a spike of a tenth of the range) is 10^3 to 10^300 stds out
DEFAULT_GATE = 50.0
#: the default reset time [s]: a sensor back after a dropout this long, or rejected this long, resets
#: the quantities it observes
DEFAULT_RESET_TIME = 0.1
#: the default hold of the estimated parameters [s]: after a reading was missing, rejected or reset,
#: the parameters are not corrected for this long (the states it disturbed converge first; a
#: parameter fitted to a stuck sensor or a reset's transient takes seconds of excitation to recover)
DEFAULT_PARAMETER_HOLD = 0.25
#: an estimated parameter's default process noise, relative to its initial std, per sqrt(s)
DEFAULT_PARAMETER_NOISE = 1e-2
#: the process noise of a modelled actuator lag's state, per sqrt(s), relative to the input's range
DEFAULT_LAG_NOISE = 1e-2
#: an estimated parameter's default initial std, relative to the width of its declared range
DEFAULT_PARAMETER_STD = 0.25


@dataclass(frozen=True)
class Filter:
    """A derivative filter: binomial cascade of `order` lags on measurement `meas`, corner field `corner`."""
    meas: int
    order: int
    corner: str
    corner_value: float


@dataclass(frozen=True)
class ReferenceFilter:
    """The prefilter of one output, of order n = r + 1 with unit DC gain and the declared poles.

    Its state holds the filtered reference and its derivatives scaled by a time scale w
    (field `corner`): xi_i = y_f^(i) / w^i, with xi' = w (A~ xi + b~ r) in companion form of
    the normalized polynomial s~^n + a~_{n-1} s~^(n-1) + ... + a~_0 (s~ = s / w; fields
    `coefficients`), so the matrix stays of size about w whatever n is."""
    output: str
    order: int
    corner: str
    corner_value: float
    coefficients: tuple[tuple[str, float], ...] = ()

    @property
    def n_values(self) -> int:
        return self.order * self.order + self.order      # Phi (row-major), then Gamma


@dataclass(frozen=True)
class EstimatorDesign:
    """What `<name>_step` computes before and after the law, as plain data for the emitters.

    Sources say where the law's inputs come from: ("z", i) an EKF estimate,
    ("meas", i) a measurement as it is, ("filter", f, k) the k-th derivative of
    filter f, ("zero",) nothing (a disturbance the design does not estimate).
    """
    kind: str                                   # "ekf" or "filters"
    law: ControlLaw
    measurements: tuple[Measurement, ...]
    meas_exprs: tuple[sympy.Expr, ...]          # definitions inlined
    sample_time: float
    # --- EKF (empty for filters)
    z: tuple[sympy.Symbol, ...] = ()
    z_names: tuple[str, ...] = ()
    z_scale: tuple[float, ...] = ()
    z_initial: tuple[float, ...] = ()
    z_from_meas: tuple[int | None, ...] = ()    # a measurement that is this quantity itself (for init)
    f: tuple[sympy.Expr, ...] = ()              # dz/dt over the model's definitions
    definitions: tuple[tuple[sympy.Symbol, sympy.Expr], ...] = ()   # model definitions + their derivatives
    jac: tuple[tuple[sympy.Expr, ...], ...] = ()     # d f / d z, scaled: A_s[i][j] = A[i][j] s_j / s_i
    #: the (i, j) of jac whose entry holds the derivative of a root: bounded to TANGENT_LIMIT / h
    #: (h the RK4 substep) in the prediction, in the C and the CasADi estimator alike
    jac_steep: tuple[tuple[int, int], ...] = ()
    h: tuple[sympy.Expr, ...] = ()
    hjac: tuple[tuple[sympy.Expr, ...], ...] = ()    # d h / d z, scaled: H[i][j] s_j
    process_noise: tuple[tuple[str, float], ...] = ()     # (field, std per sqrt(s)) per z
    meas_noise: tuple[tuple[str, float], ...] = ()        # (field, std) per measurement
    initial_std: tuple[tuple[str, float], ...] = ()       # (field, std) per z
    substeps: int = 4
    # --- filters
    filters: tuple[Filter, ...] = ()
    # --- both
    x_source: tuple[tuple, ...] = ()            # per model state
    dist_source: tuple[tuple, ...] = ()         # per law.disturbances entry
    reference_filters: tuple[ReferenceFilter, ...] = ()
    overlaps: tuple[tuple[int, str, float, str, float], ...] = ()   # (input, field, value, band field, band)
    #: EKF: the parameters estimated online, (name, z index, min, max): projected onto [min, max]
    #: after every update and fed to the law by `<name>_step`
    parameters_estimated: tuple[tuple[str, int, float, float], ...] = ()
    #: EKF: the divisors of the model's equations (free of inputs) with the sign they have at the
    #: design point: where one has lost it (a chamber volume through zero: an encoder read far off),
    #: the model cannot be evaluated there and `<name>_step` does not predict through it
    divisors: tuple[tuple[sympy.Expr, int], ...] = ()
    #: per measurement: (the innovation gate field, its default in stds) (EKF only), and (the reset
    #: time field, its default [s]) after which a dropout or a run of rejections resets what it observes
    gates: tuple[tuple[str, float], ...] = ()
    resets: tuple[tuple[str, float], ...] = ()
    #: per measurement: the physical range of the state it measures as it is ((min, max), either
    #: None), or None: a reading outside (by more than its gate) is not plausible and never fused
    plausible: tuple[tuple[float | None, float | None] | None, ...] = ()
    #: EKF with estimated parameters: (the hold field, its default [s]); None without
    parameter_hold: tuple[str, float] | None = None
    warnings: tuple[str, ...] = ()
    #: EKF: the inputs' fallbacks (`inputs.<u>.fallback`), each as `_step` runs it
    fallbacks: tuple["FallbackPlan", ...] = ()
    #: EKF: the actuator lags it models, (input, z index of the lagged input, time constant [s]): the
    #: plant's equations see z[index], which follows the commanded input (estimator.lags)
    lags: tuple[tuple[str, int, float], ...] = ()
    #: EKF: per z entry, the box the model is evaluated in ((lo, hi), either None; None: as it is): a
    #: state's domain (`domain_bounds`), above a fraction of its min where that is positive, and where
    #: each divisor linear in it keeps its design sign (`model_box`); an RK4 stage beyond it sees the
    #: model at its edge, in the C and the CasADi estimator alike
    model_box: tuple[tuple[float | None, float | None] | None, ...] = ()
    #: EKF: per z entry, the largest |dz/dt| the declared ranges allow (interval arithmetic of its
    #: equation over the states', inputs' and disturbances' ranges and the estimated parameters'; the
    #: other parameters at their values), or None where nothing bounds it (a disturbance's chain, a
    #: state without a range, a random walk): how far a sensor's quantity can move per second at most
    rate_bounds: tuple[float | None, ...] = ()

    @property
    def model(self) -> Model:
        return self.law.model

    @property
    def estimated(self) -> tuple[str, ...]:
        """The quantities the law receives that are not measured as they are (manifest)."""
        m, law = self.model, self.law
        names = [s.name for s, src in zip(m.states, self.x_source) if src[0] != "meas"]
        names += [f"{s.signal}_{s.order}" for s, src in zip(law.disturbances, self.dist_source)
                  if src[0] not in ("meas", "zero")]
        names += [name for name, *_ in self.parameters_estimated]
        return tuple(names)

    def parameters(self) -> tuple[tuple[str, float, str], ...]:
        """(field, default value, comment with the unit) of the tuning fields in the params struct."""
        from synth.model.quantities import QuantityUnits
        q = QuantityUnits(self.model)
        t = str(q.time)
        rate = f"rad/{t}" if q.checked else "rad/s"
        out = [("T_s", self.sample_time, f"sample time of <name>_step [{t}]")]
        out += [(f, v, f"estimator process noise of {n}{q.bracket(q.per_sqrt_time(*q.z(self, n)))}")
                for (f, v), n in zip(self.process_noise, self.z_names)]
        out += [(f, v, f"estimator initial std of {n}{q.bracket(q.z_unit(self, n))}")
                for (f, v), n in zip(self.initial_std, self.z_names)]
        out += [(f, v, f"measurement noise std of {mm.name}{q.bracket(q.measurement(mm.name))}")
                for (f, v), mm in zip(self.meas_noise, self.measurements)]
        out += [(fl.corner, fl.corner_value, f"derivative filter corner of {self.measurements[fl.meas].name} [{rate}]")
                for fl in self.filters]
        for rf in self.reference_filters:
            out.append((rf.corner, rf.corner_value, f"reference filter time scale of {rf.output} [{rate}]"))
            out += [(f, v, f"reference filter coefficient a~{k} of {rf.output}")
                    for k, (f, v) in enumerate(rf.coefficients)]
        for j, field, value, band_field, band in self.overlaps:
            name = self.model.inputs[j].name
            out += [(field, value, f"valve overlap of {name} (compensated)"),
                    (band_field, band, f"linear band of the overlap compensation of {name}")]
        out += [(f, v, f"innovation gate of {mm.name} [stds]: a reading beyond it is rejected")
                for (f, v), mm in zip(self.gates, self.measurements)]
        out += [(f, v, f"reset time of {mm.name} [{t}]: a dropout or rejections this long reset what it observes")
                for (f, v), mm in zip(self.resets, self.measurements)]
        if self.parameter_hold:
            f, v = self.parameter_hold
            out.append((f, v, "after a reading was missing, rejected or reset, the estimated parameters are held "
                              f"this long [{t}]"))
        for fb in self.fallbacks:
            watched = ", ".join(self.measurements[i].name for i in fb.sensors)
            out.append((fb.after_field, fb.after, f"time-out of {fb.name}'s fallback ({fb.then}) [{t}]: a sensor it "
                                                  f"watches ({watched}) without a fused reading this long"))
            if fb.rate_field:
                unit = q.of(fb.name)
                per = f"{unit}/{t}" if unit and unit != "1" else f"1/{t}"
                out.append((fb.rate_field, fb.rate, f"the most {fb.name}'s command moves per {t} in its fallback [{per}]"))
        return tuple(out)

    @property
    def n_filter_values(self) -> int:
        """Size of `filter[]` in the params struct: per derivative cascade Phi's first column and
        Gamma; per reference prefilter Phi and Gamma."""
        return sum(2 * f.order for f in self.filters) + sum(rf.n_values for rf in self.reference_filters)


def design_estimator(law: ControlLaw, measurements: tuple[Measurement, ...] | None = None) -> EstimatorDesign | None:
    """The estimator for the model's measurements (or the given subset); None without measurements."""
    m = law.model
    measurements = m.measurements if measurements is None else measurements
    if not measurements:
        return None
    spec = m.estimator
    where = m.where("measurements")
    sample_time = m.controller.sample_time if m.controller and m.controller.sample_time else None
    if sample_time is None:
        raise ModelError("measurements need the controller's sample_time (the estimator runs once per sample)",
                         **m.where("controller"))
    inline = inline_definitions(m.definitions)
    exprs = tuple(sympy.sympify(mm.expr).xreplace(inline) for mm in measurements)
    for mm, e in zip(measurements, exprs):
        if e.free_symbols & set(m.input_syms):
            raise ModelError("a measurement may not depend on an input (through its definitions)",
                             **m.where(f"measurements.{mm.name}"))
    direct = {}
    for i, e in enumerate(exprs):
        if e.is_Symbol and (e in m.state_syms or e in m.disturbance_syms):
            direct.setdefault(e, i)
    needed_dist = {}
    for s in law.disturbances:
        needed_dist[s.signal] = max(needed_dist.get(s.signal, 0), s.order + 1)
    kind = spec.kind if spec else "auto"
    if kind == "auto":
        covered = all(s in direct for s in m.state_syms) and all(
            symbol(d) in direct for d in needed_dist)
        kind = "filters" if covered and not (spec and spec.lags) else "ekf"
    if kind == "filters" and any(u.fallback for u in m.inputs):
        u = next(u for u in m.inputs if u.fallback)
        raise ModelError("a fallback is run by the EKF's step (estimator type: ekf), which knows when a sensor was "
                         "last fused; with derivative filters a stale reading gives the law's fallback already",
                         **m.where(f"inputs.{u.name}.fallback"))
    if kind == "filters" and spec is not None and spec.lags:
        raise ModelError("an actuator lag is modelled by the EKF only (type: ekf); derivative filters "
                         "have no model to put it in", **m.where(f"estimator.lags.{next(iter(spec.lags))}"))
    names = [mm.name for mm in measurements]
    ranges = {v.sym: (v.min, v.max) for v in m.states + m.disturbances if v.min is not None or v.max is not None}
    common = dict(law=law, measurements=tuple(measurements), meas_exprs=exprs, sample_time=sample_time,
                  reference_filters=_reference_filters(law), overlaps=_overlaps(m),
                  resets=tuple((f"t_reset_{n}", DEFAULT_RESET_TIME) for n in names),
                  plausible=tuple(ranges.get(e) if e in ranges else None for e in exprs))
    if kind == "filters":
        design = _filters_design(law, spec, direct, needed_dist, common)
    else:
        design = _ekf_design(law, spec, direct, needed_dist, common, where)
        design = replace(design, fallbacks=_fallbacks(m, measurements, exprs))
    _check_field_names(design)
    return design


def _check_field_names(design: EstimatorDesign) -> None:
    """The tuning fields join the params struct: none may repeat a model name or a gain."""
    m = design.model
    taken = {v.name: "a state, input or disturbance" for v in m.states + m.inputs + m.disturbances}
    taken.update({p.name: "a parameter" for p in m.parameters})
    taken.update({d.name: "a definition" for d in m.definitions})
    taken.update({o.name: "an output" for o in m.outputs})
    taken.update({str(g.sym): "a gain" for g in design.law.gains})
    seen: set[str] = set()
    for field, _, _ in design.parameters():
        if field in seen:
            raise ModelError(f"the estimator's tuning field '{field}' would be there twice (a state named like a "
                             "disturbance's chain entry <d>_<k>?); rename that", **m.where("measurements"))
        seen.add(field)
        if field in taken:
            raise ModelError(f"the estimator's tuning field '{field}' is already {taken[field]} of the model; "
                             "rename that", **m.where("measurements"))


def _reference_filters(law: ControlLaw) -> tuple[ReferenceFilter, ...]:
    m = law.model
    if not m.reference_filter:
        return ()
    out = []
    for o, a in zip(m.outputs, law.analysis.outputs):
        n = a.relative_degree + 1
        spec = m.reference_filter[o.name]
        poles = (-float(spec),) * n if isinstance(spec, float) else tuple(spec)
        if len(poles) != n:
            raise ModelError(f"the prefilter of {o.name} has order r + 1 = {n}: give {n} poles (or one corner)",
                             **m.where(f"reference_filter.{o.name}"))
        w, coefficients = prefilter_polynomial(poles)
        out.append(ReferenceFilter(o.name, n, f"wr_{o.name}", w,
                                   tuple((f"ar{k}_{o.name}", c) for k, c in enumerate(coefficients))))
    return tuple(out)


#: digits of the prefilter's and the filters' coefficients before they are rounded to doubles
DIGITS = 30


def _decimal(v: float):
    """The decimal a number was written as, exactly (as an mpmath number at the working precision)."""
    f = Fraction(repr(float(v)))
    return mpmath.mpf(f.numerator) / f.denominator


def prefilter_polynomial(poles) -> tuple[float, list[float]]:
    """The time scale w (geometric mean of |p|) and the normalized coefficients a~_0 .. a~_{n-1} of
    prod (s~ - p / w), s~ = s / w, for poles with negative real parts (complex ones in pairs).

    Example:
        >>> prefilter_polynomial([-2.0, -2.0])
        (2.0, [1.0, 2.0])
    """
    with mpmath.workdps(DIGITS):
        exact = [mpmath.mpc(_decimal(complex(p).real), _decimal(complex(p).imag)) for p in poles]
        w = mpmath.fprod(abs(p) for p in exact) ** (mpmath.mpf(1) / len(exact))
        poly = [mpmath.mpc(1)]                     # prod (s - p / w), highest order first
        for p in exact:
            poly = [a - (p / w) * b for a, b in zip(poly + [0], [0] + poly)]
        return float(w), [float(c.real) for c in reversed(poly[1:])]


def prefilter_matrices(w: float, coefficients, period: float) -> tuple[np.ndarray, np.ndarray]:
    """Phi and Gamma of a reference prefilter (ReferenceFilter's scaled companion form) sampled with
    `period`, the setpoint held over the sample: the exact discretization, by mpmath's expm in
    30 digits (a BLAS or libm would change its last bits from machine to machine)."""
    n = len(coefficients)
    with mpmath.workdps(DIGITS):
        aug = mpmath.matrix(n + 1, n + 1)
        for i in range(n - 1):
            aug[i, i + 1] = mpmath.mpf(w)
        for j in range(n):
            aug[n - 1, j] = -mpmath.mpf(w) * mpmath.mpf(coefficients[j])
        aug[n - 1, n] = mpmath.mpf(w) * mpmath.mpf(coefficients[0])
        e = mpmath.expm(aug * mpmath.mpf(period))
        phi = np.array([[float(e[i, j]) for j in range(n)] for i in range(n)])
        return phi, np.array([float(e[i, n]) for i in range(n)])


@dataclass(frozen=True)
class FallbackPlan:
    """An input's fallback in `<name>_step`: while one of `sensors` (measurement indices) has had no
    fused reading for params field `after_field` [s], the command is held, 0 or rate limited."""
    input: int
    name: str
    after_field: str
    after: float
    then: str
    rate_field: str | None
    rate: float | None
    sensors: tuple[int, ...]


def _fallbacks(m: Model, measurements, exprs) -> tuple[FallbackPlan, ...]:
    """The inputs' declared fallbacks with the measurements each watches (by default every one of a
    state as it is; the loader checked the names)."""
    states = set(m.state_syms)
    direct = [i for i, e in enumerate(exprs) if e in states]
    names = [mm.name for mm in measurements]
    out = []
    for j, u in enumerate(m.inputs):
        f = u.fallback
        if f is None:
            continue
        sensors = tuple(direct) if f.sensors is None else tuple(names.index(n) for n in f.sensors if n in names)
        if not sensors:
            continue      # a scenario's estimator without the sensors it watches (the firmware has them)
        out.append(FallbackPlan(j, u.name, f"t_fallback_{u.name}", f.after, f.then,
                                f"rate_fallback_{u.name}" if f.then == "rate" else None, f.rate, sensors))
    return tuple(out)


def _overlaps(m: Model):
    return tuple((j, f"overlap_{u.name}", u.overlap, f"overlap_band_{u.name}", u.overlap_band)
                 for j, u in enumerate(m.inputs) if u.overlap > 0)


def _filters_design(law, spec, direct, needed_dist, common) -> EstimatorDesign:
    """Derivative filters only: each missing quantity must be a derivative of a measured signal."""
    m = law.model
    meas_names = [mm.name for mm in common["measurements"]]
    order_of: dict[int, int] = {}            # measurement -> highest derivative asked of it
    x_source = []
    # a state is the k-th derivative of measured state x_i when x_i' = x_a, x_a' = x_b, ... (plain symbols)
    integrator = {s: f for s, f in zip(m.state_syms, m.dynamics) if f.is_Symbol and f in m.state_syms}
    for s in m.state_syms:
        if s in direct:
            x_source.append(("meas", direct[s]))
            continue
        found = None
        for base, i in direct.items():
            cur, k = base, 0
            while cur in integrator and k < len(m.states):
                cur, k = integrator[cur], k + 1
                if cur == s:
                    found = (i, k)
                    break
            if found:
                break
        if found is None:
            raise ModelError(f"{s} is not measured and not a derivative of a measured state; the estimator "
                             f"type 'filters' cannot reconstruct it (use type 'ekf', an observer from the model)",
                             **m.where("measurements"))
        order_of[found[0]] = max(order_of.get(found[0], 0), found[1])
        x_source.append(("derive", found[0], found[1]))
    dist_source = []
    for sig in law.disturbances:
        d = symbol(sig.signal)
        if d not in direct:
            raise ModelError(f"the disturbance {sig.signal} is not measured; the estimator type 'filters' "
                             "cannot reconstruct it (use type 'ekf': a disturbance observer)",
                             **m.where("measurements"))
        i = direct[d]
        if sig.order == 0:
            dist_source.append(("meas", i))
        else:
            order_of[i] = max(order_of.get(i, 0), sig.order)
            dist_source.append(("derive", i, sig.order))
    corner = (spec.filter_corner if spec and spec.filter_corner else math.pi / common["sample_time"] / 5.0)
    filters = tuple(Filter(i, k + 1, f"wf_{meas_names[i]}", corner) for i, k in sorted(order_of.items()))
    index = {fl.meas: n for n, fl in enumerate(filters)}
    resolve = lambda src: src if src[0] != "derive" else ("filter", index[src[1]], src[2])  # noqa: E731
    _check_tuning_names(m, spec, [], ("process_noise", "initial_std"))
    return EstimatorDesign(kind="filters", filters=filters, x_source=tuple(map(resolve, x_source)),
                           dist_source=tuple(map(resolve, dist_source)), **common)


def _check_tuning_names(m: Model, spec, allowed, sections) -> None:
    if spec is None:
        return
    for section in sections:
        for name in getattr(spec, section):
            if name not in allowed:
                shown = ", ".join(allowed) or "none with this estimator type"
                raise ModelError(f"'{name}' is not a quantity the estimator models (allowed: {shown})",
                                 **m.where(f"estimator.{section}.{name}"))


def _signal_scale(m: Model, name: str, order: int) -> float:
    """The largest |d^(order)| of a disturbance over the scenarios (sampled), else 1 (used only
    where neither the estimator's initial_std nor the disturbance's declaration gives a magnitude)."""
    best = 0.0
    for sc in m.scenarios:
        expr = sc.disturbance.get(name)
        if expr is None or expr == 0:
            continue
        grid = np.linspace(0.0, sc.duration, 2001)
        with np.errstate(all="ignore"):
            values = derivative_functions(expr, order)[order](grid)
        finite = values[np.isfinite(values)]
        if finite.size:
            best = max(best, float(np.max(np.abs(finite))))
    return best if best > 0 else 1.0


#: the root of a negative fractional power in a derivative is floored here (root**-k for
#: w**(-k/n)): the derivative of a root is infinite at its zero, where the EKF's Jacobian takes this
#: finite value instead of 0/0; the entries it reaches are then bounded by TANGENT_LIMIT
ROOT_FLOOR = 1e-15
#: h |A_ij| at most this where a Jacobian entry holds the derivative of a root (RK4's stability
#: interval ends at 2.78; a linearization steeper than a substep can follow is not followed)
TANGENT_LIMIT = 2.0


def _floor_roots(expr):
    """`expr` with every w**e (e negative and not an integer, w not constant) as 1 / max(w**-e, ROOT_FLOOR),
    and every negative power of a clamped root (`SqrtNear`: the derivative of a sign fact's root) the same."""
    def floored(node):
        root = sympy.Pow(node.base, -node.exp)
        return sympy.Pow(sympy.Piecewise((root, root > ROOT_FLOOR), (sympy.Float(ROOT_FLOOR), True)), -1)
    return expr.replace(lambda e: isinstance(e, sympy.Pow) and e.exp.is_number and e.exp < 0
                        and (not e.exp.is_integer and not e.base.is_number or isinstance(e.base, SqrtNear)),
                        floored)


def _jacobian(exprs, z, definitions):
    """Jacobians of `exprs` w.r.t. `z` through `definitions` by the chain rule.

    Returns (derivative definitions, rows, steep): each definition w that depends on z_j
    gets a symbol synth__D_<w>_<j> = dw/dz_j, defined after w's own dependencies.
    DiracDelta (the derivative of sign) is zero almost everywhere and dropped. A derivative of a
    root takes its root floored (_floor_roots); `steep` holds the (i, j) of the entries that reach
    one, unbounded near the root's zero but for that floor.
    """
    deriv: dict[tuple[sympy.Symbol, int], sympy.Symbol] = {}
    defs_out = []
    rooted: set[sympy.Symbol] = set()

    def total(expr, j):
        out = _clean(sympy.diff(expr, z[j]))
        for s in expr.free_symbols:
            key = (s, j)
            if key in deriv:
                out += _clean(sympy.diff(expr, s)) * deriv[key]
        floored = _floor_roots(out)
        return floored, floored != out or bool(out.free_symbols & rooted)

    for sym, expr in definitions:
        for j in range(len(z)):
            d, steep = total(expr, j)
            if d != 0:
                dsym = symbol(f"synth__D_{sym}_{j}")
                deriv[(sym, j)] = dsym
                defs_out.append((dsym, d))
                if steep:
                    rooted.add(dsym)
    entries = [[total(e, j) for j in range(len(z))] for e in exprs]
    rows = tuple(tuple(d for d, _ in row) for row in entries)
    steep = tuple((i, j) for i, row in enumerate(entries) for j, (d, st) in enumerate(row) if st and d != 0)
    return tuple(defs_out), rows, steep


def _combine_powers(expr):
    """b**e / b written b**(e - 1) where e is symbolic (SymPy differentiates b**e as e b**e / b: a
    division by b, infinite at b = 0 where b**(e - 1) is not, for e > 1)."""
    def merge(mul):
        factors = list(mul.args)
        for k, f in enumerate(factors):
            if not (isinstance(f, sympy.Pow) and f.exp == -1 and not f.base.is_number):
                continue
            for i, g in enumerate(factors):
                if i != k and isinstance(g, sympy.Pow) and g.base == f.base and not g.exp.is_number:
                    factors[i] = sympy.Pow(g.base, g.exp - 1)
                    factors[k] = sympy.S.One
                    return sympy.Mul(*factors)
        return mul
    return expr.replace(lambda e: isinstance(e, sympy.Mul), merge)


def _clean(expr):
    expr = _combine_powers(expr)
    expr = expr.replace(lambda e: isinstance(e, sympy.DiracDelta), lambda e: sympy.S.Zero)
    expr = expr.replace(lambda e: isinstance(e, sympy.Heaviside),
                        lambda e: sympy.Piecewise((1, e.args[0] >= 0), (0, True)))
    if expr.has(sympy.Derivative, sympy.Subs):
        raise ModelError("the estimator needs a derivative SymPy cannot take in closed form: "
                         f"{sympy.sstr(expr)[:80]}")
    return expr


def _ekf_tuning(spec, names, owner, scale, tops) -> tuple[list, list]:
    """(process noise, initial std) fields per z entry: the declared value under the entry's owner
    (a state's, a disturbance's, a parameter's, a lagged input's name), else a default from its scale.
    Process noise drives the states, the parameters, the lags and the top of each disturbance chain
    (its other entries are exact integrators); a disturbance's declared initial_std is that of its
    value (order 0)."""
    pn, ini = (spec.process_noise, spec.initial_std) if spec else ({}, {})
    process, init_std = [], []
    for i, (n, (base, order)) in enumerate(zip(names, owner)):
        if order == "parameter":
            process.append((f"q_{n}", float(pn.get(base, DEFAULT_PARAMETER_NOISE * scale[i]))))
        elif order == "lag":     # the spool follows the command it is given: a model one trusts
            process.append((f"q_{n}", float(pn.get(base, DEFAULT_LAG_NOISE * scale[i]))))
        elif order is None or i in tops:
            default = scale[i] * (DEFAULT_STATE_NOISE if order is None else DEFAULT_CHAIN_NOISE)
            process.append((f"q_{n}", float(pn.get(base, default))))
        else:
            process.append((f"q_{n}", 0.0))
        declared = ini.get(base) if order in (None, 0, "parameter", "lag") else None
        init_std.append((f"sigma0_{n}", float(declared if declared is not None else scale[i])))
    return process, init_std


def _meas_noise(measurements, meas, z, scale) -> list:
    """(field, std) per measurement: its declared noise, else DEFAULT_MEAS_NOISE of the scale of the
    quantity it reads as it is (1 for a reading of an expression)."""
    out = []
    for mm, e in zip(measurements, meas):
        if mm.noise is not None:
            out.append((f"r_{mm.name}", mm.noise))
            continue
        j = z.index(e) if e in z else None
        out.append((f"r_{mm.name}", DEFAULT_MEAS_NOISE * (scale[j] if j is not None else 1.0)))
    return out


def _lag_states(m: Model, spec) -> list:
    """(input, the symbol of its lagged value, time constant) per input of `estimator.lags`."""
    if spec is None or not spec.lags:
        return []
    inputs = {u.name: u for u in m.inputs}
    out = []
    for name, tau in spec.lags.items():
        if name not in inputs:
            raise ModelError(f"'{name}' is not an input (the estimator models the lag of an input: "
                             f"{', '.join(inputs)})", **m.where(f"estimator.lags.{name}"))
        taken = {v.name for v in m.states + m.inputs + m.disturbances + m.parameters + m.definitions}
        if f"{name}_spool" in taken:
            raise ModelError(f"the estimator names the lagged input '{name}_spool', which is already a name of "
                             "the model; rename that", **m.where(f"estimator.lags.{name}"))
        out.append((inputs[name], symbol(f"{name}_spool"), tau))
    return out


def _lagged_dynamics(m: Model, f: list, lagged: list, spool: dict) -> list:
    """The EKF's dz/dt with its lags: the plant's equations see each lagged input (`spool`), and each
    lag's state follows the command with its time constant."""
    return ([e.xreplace(spool) for e in f[:len(m.states)]] + f[len(m.states):]
            + [(u.sym - sym) / sympy.Float(tau) for u, sym, tau in lagged])


def _ekf_design(law, spec, direct, needed_dist, common, where) -> EstimatorDesign:
    m = law.model
    z = list(m.state_syms)
    names = [s.name for s in m.states]
    given = dict(spec.initial_std) if spec else {}
    # each quantity's typical magnitude: its declared initial_std, else its declared range or
    # nominal value (or the scenarios' initial states), so the C depends on the scenarios only
    # where the model leaves a magnitude open
    scale = [given.get(v.name) or _scale(v, _anchors(m, v)) for v in m.states]
    initial = []
    for v in m.states:
        lo, hi = v.min, v.max
        initial.append(v.nominal if v.nominal is not None else
                       0.5 * (lo + hi) if lo is not None and hi is not None else
                       (lo if lo is not None and lo > 0 else hi if hi is not None and hi < 0 else 0.0))
    f = list(m.dynamics)
    dist_index = {}
    #: per z: the name its tuning is declared under (a state's, or its disturbance's) and, for a
    #: chain entry, its derivative order
    owner = [(s.name, None) for s in m.states]
    for d in m.disturbances:
        k_max = needed_dist.get(d.name, 0)
        for k in range(k_max):
            sym = derivative_symbol(d.name, k)
            dist_index[(d.name, k)] = len(z)
            z.append(sym)
            names.append(f"{d.name}_{k}")
            owner.append((d.name, k))
            base = given.get(d.name) or (_scale(d, _anchors(m, d)) if d.min is not None or d.max is not None
                                         or d.nominal is not None else _signal_scale(m, d.name, 0))
            # a derivative's magnitude: the signal's, changing within ten samples
            scale.append(base / (10.0 * common["sample_time"]) ** k)
            initial.append(0.0)
            f.append(derivative_symbol(d.name, k + 1) if k + 1 < k_max else sympy.S.Zero)
    estimated = _estimated_parameters(m, spec, f, common["meas_exprs"])
    for p in estimated:
        z.append(p.sym)
        names.append(p.name)
        owner.append((p.name, "parameter"))
        scale.append(given.get(p.name) or DEFAULT_PARAMETER_STD * (p.max - p.min))
        initial.append(p.value)
        f.append(sympy.S.Zero)
    lagged = _lag_states(m, spec)
    for u, sym, tau in lagged:       # z entries of their own, after the parameters
        z.append(sym)
        names.append(str(sym))
        owner.append((u.name, "lag"))
        scale.append(given.get(u.name) or _scale(u, ()))
        initial.append(fallback_value(u.min, u.max))
    spool = {u.sym: sym for u, sym, _ in lagged}
    f = _lagged_dynamics(m, f, lagged, spool)
    unused = [d.sym for d in m.disturbances if d.name not in needed_dist]
    # a disturbance the law does not use is taken as 0 in the estimator's model
    f = [e.xreplace({s: 0 for s in unused}) for e in f]
    # with jumps in a state, the prediction takes them in expectation as the law does (jumps.py)
    source = law.expected_model or m
    definitions = tuple((d.sym, d.expr.xreplace({s: 0 for s in unused}).xreplace(spool))
                        for d in source.definitions)
    # roots the declared ranges show non-negative in the form Eva follows, as the law's (sign_facts)
    definitions, _ = proven_forms(m, definitions)
    meas = [e.xreplace({s: 0 for s in unused}) for e in common["meas_exprs"]]
    # a measurement of nothing the estimator models (a disturbance the law does not use) is refused
    for mm, e in zip(common["measurements"], meas):
        if not (e.free_symbols & set(z)):
            raise ModelError(f"measurement {mm.name} does not depend on any quantity the estimator models",
                             **m.where(f"measurements.{mm.name}"))
    ddefs, jac, steep = _jacobian(f, z, definitions)
    hdefs, hjac, _ = _jacobian(meas, z, [])
    jac_s = tuple(tuple(a * sympy.Float(scale[j] / scale[i]) if a != 0 else a for j, a in enumerate(row))
                  for i, row in enumerate(jac))
    hjac_s = tuple(tuple(a * sympy.Float(scale[j]) if a != 0 else a for j, a in enumerate(row)) for row in hjac)
    allowed = [s.name for s in m.states] + [d for d in needed_dist] + [p.name for p in estimated] + \
        [u.name for u, _, _ in lagged]
    _check_tuning_names(m, spec, allowed, ("process_noise", "initial_std"))
    tops = {dist_index[(d, k - 1)] for d, k in needed_dist.items() if k > 0}
    process, init_std = _ekf_tuning(spec, names, owner, scale, tops)
    z_from_meas = tuple(direct.get(s) for s in z)
    meas_noise = _meas_noise(common["measurements"], meas, z, scale)
    design = EstimatorDesign(
        kind="ekf", z=tuple(z), z_names=tuple(names), z_scale=tuple(float(s) for s in scale),
        z_initial=tuple(float(v) for v in initial), z_from_meas=z_from_meas, f=tuple(f),
        definitions=definitions + ddefs + hdefs, jac=jac_s, jac_steep=steep, h=tuple(meas), hjac=hjac_s,
        process_noise=tuple(process), meas_noise=tuple(meas_noise), initial_std=tuple(init_std),
        substeps=spec.substeps if spec else 4,
        x_source=tuple(("z", i) for i in range(len(m.states))),
        dist_source=tuple(("z", dist_index[(s.signal, s.order)]) for s in law.disturbances),
        parameters_estimated=tuple((p.name, z.index(p.sym), p.min, p.max) for p in estimated),
        divisors=(divisors := _divisors(f, z, initial, definitions, m, set(m.input_syms) | set(spool.values()))),
        lags=tuple((u.name, z.index(sym), tau) for u, sym, tau in lagged),
        model_box=model_box(m, z, scale, initial, divisors, definitions),
        rate_bounds=rate_bounds(m, z, f, definitions, estimated),
        gates=tuple((f"gate_{mm.name}", DEFAULT_GATE) for mm in common["measurements"]),
        parameter_hold=("t_hold_parameters", DEFAULT_PARAMETER_HOLD) if estimated else None,
        **common)
    linearized = _linearized(design)
    warning = _check_observable(design, where, linearized)
    return replace(design, warnings=(warning,)) if warning else design


#: how far beyond its declared range a state's estimate may go, in spans of the range, before the
#: estimate counts as lost (the step starts over from the readings): wide enough for the EKF's first
#: samples and for an ideal plant that leaves the range (the example's pressure estimates reach -87
#: bar at the first sample of bell_no_force_sensor behind a 5 ms lag, and -22 bar where the damped
#: scenarios' ideal plant goes negative: 0.35 and 0.09 of the span), narrow enough to catch an
#: estimate that has left physics (make bench's fault sequence 35165 of the float32 cylinder:
#: -143 and +346 bar, inside the whole span, kept the loop dithering for 1.7 s)
DOMAIN_MARGIN = 0.4
#: a state declared strictly positive (an absolute pressure, a mass) is evaluated in the EKF's model at
#: no less than this fraction of its declared min
POSITIVE_FLOOR = 1e-3
#: a divisor linear in one state keeps at least this fraction of its design-point magnitude there
DIVISOR_FLOOR = 1e-6


def domain_bounds(m: Model, scale) -> list[tuple[float | None, float | None]]:
    """Each state's domain: its declared range widened by DOMAIN_MARGIN of its span (by ten times its
    scale where one bound is open); (None, None) where it declares none."""
    out = []
    for st, s in zip(m.states, scale):
        if st.min is None and st.max is None:
            out.append((None, None))
            continue
        width = DOMAIN_MARGIN * (st.max - st.min) if st.min is not None and st.max is not None else 10 * s
        out.append((None if st.min is None else st.min - width, None if st.max is None else st.max + width))
    return out


def rate_bounds(m: Model, z, f, definitions, estimated) -> tuple[float | None, ...]:
    """Per z entry the largest |dz/dt| over the declared box (see EstimatorDesign.rate_bounds)."""
    from synth.symbolic.sign_facts import interval
    env: dict = {p.sym: (p.value, p.value) for p in m.parameters}
    env.update({p.sym: (p.min, p.max) for p in estimated})
    for v in m.states + m.disturbances + m.inputs:
        env[v.sym] = (-math.inf if v.min is None else v.min, math.inf if v.max is None else v.max)
    inline = inline_definitions([(s, e) for s, e in definitions])
    out = []
    for e in f:
        if e == 0:      # a random walk (a chain's top, a parameter): its process noise is all it says
            out.append(None)
            continue
        lo, hi = interval(sympy.sympify(e).xreplace(inline), env)
        bound = max(abs(lo), abs(hi))
        out.append(float(bound) if math.isfinite(bound) else None)
    return tuple(out)


def model_box(m: Model, z, scale, initial, divisors, definitions) -> tuple:
    """Per z entry the box the EKF's model is evaluated in (see EstimatorDesign.model_box): beyond it
    an RK4 stage (or an estimate about to be refused) would meet a root or a power of a negative
    number, a division by a chamber volume through zero, or overflow."""
    box = [list(b) for b in domain_bounds(m, scale)]
    for i, st in enumerate(m.states):
        if st.min is not None and st.min > 0:
            box[i][0] = max(box[i][0], POSITIVE_FLOOR * st.min)
    values = {p.sym: sympy.Float(p.value) for p in m.parameters if p.sym not in set(z)}
    inline = inline_definitions([(s, e) for s, e in definitions])
    design_point = dict(zip(z, (sympy.Float(v) for v in initial)))
    states = list(m.state_syms)
    for base, sign in divisors:
        full = sympy.sympify(base).xreplace(inline).xreplace(values)
        used = full.free_symbols & set(z)
        if len(used) != 1 or not used <= set(states):
            continue
        (s,) = used
        a = sympy.diff(full, s)
        if not a.is_number or a == 0:
            continue
        c = full - a * s
        if not sympy.sympify(c).free_symbols == set():
            continue
        at = float(full.xreplace(design_point))
        edge = (sign * DIVISOR_FLOOR * abs(at) - float(c)) / float(a)     # sign (a s + c) >= floor
        i = states.index(s)
        if float(a) * sign > 0:
            box[i][0] = edge if box[i][0] is None else max(box[i][0], edge)
        else:
            box[i][1] = edge if box[i][1] is None else min(box[i][1], edge)
    out = [tuple(b) if b[0] is not None or b[1] is not None else None for b in box]
    return tuple(out) + (None,) * (len(z) - len(out))


def _divisors(f, z, initial, definitions, m: Model, inputs) -> tuple[tuple[sympy.Expr, int], ...]:
    """The bases of negative powers in the model's equations and the definitions they use (input-free
    ones), with their sign at the design point (z at its initial values, the parameters at theirs);
    bases that vanish or are not finite there are left out."""
    defs = dict(definitions)
    needed, todo = set(), [e for e in f]
    while todo:
        e = todo.pop()
        for sym in e.free_symbols & defs.keys() - needed:
            needed.add(sym)
            todo.append(defs[sym])
    exprs = list(f) + [defs[s] for s in needed]
    values = {sym: sympy.Float(v) for sym, v in zip(z, initial)}
    values.update({p.sym: sympy.Float(p.value) for p in m.parameters if p.sym not in values})
    inline = inline_definitions([(s, e) for s, e in definitions])
    out, seen = [], set()
    for e in exprs:
        for node in sympy.preorder_traversal(e):
            if not (isinstance(node, sympy.Pow) and node.exp.is_number and node.exp < 0):
                continue
            base = node.base
            if base in seen or base.is_number:
                continue
            seen.add(base)
            full = base.xreplace(inline)
            if full.free_symbols & inputs or not full.free_symbols & set(z):
                continue
            try:
                v = complex(sympy.sympify(full.xreplace(values)).evalf())
            except (TypeError, ValueError, ZeroDivisionError):
                continue
            if v.imag == 0 and math.isfinite(v.real) and v.real != 0:
                out.append((base, 1 if v.real > 0 else -1))
    return tuple(sorted(out, key=lambda t: sympy.sstr(t[0])))


def _estimated_parameters(m: Model, spec, dynamics, meas_exprs) -> list:
    """The parameters the EKF estimates (`estimator: parameters:`): each declared with a range and
    used by the dynamics or a measurement (through the definitions), else a located error."""
    if spec is None or not spec.parameters:
        return []
    by_name = {p.name: p for p in m.parameters}
    inline = inline_definitions(m.definitions)
    used = set().union(*(sympy.sympify(e).xreplace(inline).free_symbols for e in list(dynamics) + list(meas_exprs)))
    out = []
    for i, name in enumerate(spec.parameters):
        where = m.where(f"estimator.parameters.{i}")
        p = by_name.get(name)
        if p is None:
            raise ModelError(f"'{name}' is not a parameter of the model", **where)
        if not p.uncertain:
            raise ModelError(f"'{name}' has no declared range: estimating it needs min and max under "
                             f"parameters.{name} (the estimate is kept inside them)", **where)
        if p.sym not in used:
            raise ModelError(f"no equation uses '{name}' (neither the dynamics nor a measurement): it "
                             "cannot be estimated", **where)
        out.append(p)
    return out


def _linearized(design: EstimatorDesign) -> list[tuple[np.ndarray, np.ndarray]]:
    """(A T, H) in scaled coordinates at sampled points of the domain (where both are finite)."""
    m = design.model
    z = design.z
    n = len(z)
    chain = z[len(m.states):]
    points = sample(m, count=8, signals={d.name: [s for s in z if str(s).startswith(f"{d.name}__")]
                                         for d in m.disturbances})
    values = dict(points)
    for s in chain:
        values.setdefault(s, np.ones(len(next(iter(points.values())))))
    # the plain model (the jump fields at 0): the rank does not depend on how jumps are evaluated
    plain = {f.sym: sympy.S.Zero for f in design.law.jump_fields}
    fixed = [p for p in m.parameters if p.sym not in set(z)]
    args = list(z) + list(m.input_syms) + [p.sym for p in fixed]
    for p in m.parameters:
        if p.sym in set(z):
            values[p.sym] = np.full(len(next(iter(points.values()))), p.value)
    # the definitions evaluated one after the other (inlined, a model's roots and their derivatives
    # swell past what lambdify prints in reasonable time)
    defined = [(sym, sympy.lambdify(args + [d for d, _ in design.definitions[:k]], expr.xreplace(plain),
                                    modules=[{"SqrtNear": sqrt_near}, "numpy"]))
               for k, (sym, expr) in enumerate(design.definitions)]
    tail = [d for d, _ in design.definitions]
    jac_fn = sympy.lambdify(args + tail, [[a.xreplace(plain) for a in row] for row in design.jac],
                            modules=[{"SqrtNear": sqrt_near}, "numpy"])
    meas_fn = sympy.lambdify(args + tail, [[h.xreplace(plain) for h in row] for row in design.hjac],
                             modules=[{"SqrtNear": sqrt_near}, "numpy"])

    def with_definitions(fn, vals):
        known = list(vals)
        for _, d_fn in defined:
            known.append(d_fn(*known))
        return fn(*known)

    def a_fn(*vals):
        return with_definitions(jac_fn, vals)

    def h_fn(*vals):
        return with_definitions(meas_fn, vals)
    count = len(next(iter(points.values())))
    period = design.sample_time
    # each sampled state also with the inputs near rest (0 and a tenth of a unit or of the range, signs
    # alternating): inputs drawn across a huge declared range alone can make every point numerically
    # degenerate, and a verdict of unobservable needs every kind of point to agree
    small = [0.1 * min([1.0] + [abs(b) for b in (u.min, u.max) if b is not None and b != 0]) for u in m.inputs]
    trials = []
    for k in range(count):
        base = [float(values.get(s, np.zeros(count))[k]) for s in args[:n]]
        drawn = [float(values.get(u.sym, np.zeros(count))[k]) for u in m.inputs]
        for inputs in (drawn, [0.0] * len(m.inputs), [(-1) ** (k + j) * v for j, v in enumerate(small)]):
            clipped = [min(max(v, u.min if u.min is not None else -math.inf), u.max if u.max is not None else math.inf)
                       for v, u in zip(inputs, m.inputs)]
            trials.append(base + clipped)
    linearized = []
    for vals in trials:
        vals = vals + [p.value for p in fixed]
        with np.errstate(all="ignore"):
            a = np.array(a_fn(*vals), dtype=float).reshape(n, n) * period
            c = np.array(h_fn(*vals), dtype=float).reshape(len(design.h), n)
        if np.isfinite(a).all() and np.isfinite(c).all():
            linearized.append((a, c))
    return linearized


def _check_observable(design: EstimatorDesign, where, linearized) -> str | None:
    """Refuse when the linearized system (A, H) is unobservable at every sampled point, naming the
    quantities; a warning (returned) when it is observable only weakly at every point."""
    n = len(design.z)
    used = ", ".join(mm.name for mm in design.measurements)
    # the states and disturbance chains first; then each estimated parameter beside them: a
    # constant parameter is identifiable only against the others through excitation along a
    # trajectory, which a frozen linearization cannot see (checked per scenario in simulation)
    params = [i for _, i, _, _ in design.parameters_estimated]
    base = [i for i in range(n) if i not in params]
    warning = _rank_test(design, linearized, base, used, where, None)
    refused = []
    for i in params:
        # a parameter beside the states is refused where it is not observable at all; how well a
        # scenario excites it (a weak direction at frozen points is the rule for a constant) is
        # reported per scenario by the simulation
        try:
            _rank_test(design, linearized, base + [i], used, where, design.z_names[i])
        except UnobservableParameter as exc:
            refused.append(exc)
    if refused:
        m = design.model
        names = [exc.parameter for exc in refused]
        what = "; ".join(exc.message.split(": ", 1)[1] if ": " in exc.message else exc.message for exc in refused)
        exc = UnobservableParameter(
            f"{'the parameter ' + names[0] + ' cannot' if len(names) == 1 else 'the parameters ' + ', '.join(names) + ' cannot'}"
            f" be estimated: {what} (the test is pointwise: a frozen linearization at each sampled point; a "
            "parameter a trajectory excites may still be told apart along it, which the simulation reports)",
            names[0], **m.where(f"estimator.parameters.{list(m.estimator.parameters).index(names[0])}"))
        exc.parameters = tuple(names)
        raise exc
    return warning


def _rank_test(design: EstimatorDesign, linearized, idx, used: str, where, parameter) -> str | None:
    """The observability rank test of the quantities `idx` at the linearized points (A T, H)."""
    n = len(idx)
    worst_null = None
    best = (0.0, None)        # the best-conditioned point: its smallest relative singular value, direction
    for a_full, c_full in linearized:
        a, c = a_full[np.ix_(idx, idx)], c_full[:, idx]
        blocks, cur = [], c
        with np.errstate(all="ignore"):
            for _ in range(n):
                # each row (a measurement's k-th derivative) to unit length: a 1 um encoder and a 0.05
                # bar transducer weigh alike whatever the quantities' scales, and a state measured as
                # it is keeps a unit row (normalized before it can overflow)
                norms = np.linalg.norm(cur, axis=1, keepdims=True)
                cur = np.where(norms > 0, cur / np.where(norms > 0, norms, 1.0), cur)
                blocks.append(cur)
                cur = cur @ a
        obs = np.vstack(blocks)
        if not np.isfinite(obs).all():
            continue
        try:
            _, sv, vt = np.linalg.svd(obs)
        except np.linalg.LinAlgError:
            continue
        rank = int(np.sum(sv > OBSERVABILITY_TOL * sv[0])) if sv[0] > 0 else 0
        if rank == n:
            ratio = sv[-1] / sv[0]
            if ratio >= WEAK_OBSERVABILITY:
                return None   # well observable at this point
            if ratio > best[0]:
                best = (ratio, np.abs(vt[-1]))
            continue
        if worst_null is None:
            # how much of each quantity lies in the unobservable subspace
            worst_null = np.sqrt(np.sum(vt[rank:] ** 2, axis=0))
    names = [design.z_names[i] for i in idx]
    measured = {k for k, i in enumerate(idx) if design.z_from_meas[i] is not None}
    if best[1] is not None:
        weak = [names[i] for i in np.argsort(-best[1], kind="stable") if best[1][i] > 0.1 and i not in measured]
        if not weak:
            return None     # the weak direction is one a sensor measures as it is
        return (f"{', '.join(weak)} only weakly observable from the measurements ({used}): relative "
                f"conditioning {best[0]:.1e} at the best sampled point (each measurement's derivatives "
                "weighed alike; a pointwise test of the linearization); estimates in that direction "
                "converge slowly and follow noise and model errors")
    if worst_null is None:
        return None   # no point where the Jacobians are finite: nothing to conclude
    hidden = [names[i] for i in np.argsort(-worst_null, kind="stable") if worst_null[i] > 1e-3 and i not in measured]
    if not hidden:
        return None
    if parameter is not None:
        m = design.model
        index = list(m.estimator.parameters).index(parameter)
        raise UnobservableParameter(f"the parameter {parameter} cannot be estimated: with it, {', '.join(hidden)} "
                                    f"are not observable from the measurements ({used}) at any sampled point of the "
                                    "domain", parameter, **m.where(f"estimator.parameters.{index}"))
    raise ModelError(f"{', '.join(hidden)} cannot be reconstructed: not observable from the measurements "
                     f"({used}) at any sampled point of the domain; measure it or a signal it drives", **where)


def cascade_coefficients(w: float, period: float, order: int) -> tuple[list[float], list[float]]:
    """Phi's first column and Gamma of a cascade of `order` lags w/(s + w) sampled with `period`
    (input held): Phi[i][j] = e^-a a^(i-j) / (i-j)!, Gamma[i] = e^-a sum_{k>i} a^k / k!, a = w T.

    Example:
        >>> phi, gamma = cascade_coefficients(10.0, 0.1, 2)
        >>> [round(v, 6) for v in phi], [round(v, 6) for v in gamma]
        ([0.367879, 0.367879], [0.632121, 0.264241])
    """
    with mpmath.workdps(DIGITS):       # in mpmath: the same digits on every machine
        a = mpmath.mpf(w) * mpmath.mpf(period)
        e = mpmath.exp(-a)
        phi = [e * a ** m / math.factorial(m) for m in range(order)]
        # the tail of the series where 1 - (its head) would cancel
        gamma = [1 - e * mpmath.fsum(a ** k / math.factorial(k) for k in range(m + 1)) if a >= 1 else
                 e * mpmath.fsum(a ** k / math.factorial(k) for k in range(m + 1, m + 60)) for m in range(order)]
        return [float(v) for v in phi], [float(v) for v in gamma]


@per_law()
def estimator_of(law: ControlLaw) -> EstimatorDesign | None:
    """`design_estimator(law)` for the model's measurements, computed once per law."""
    return design_estimator(law)


def with_measurements(model: Model, names) -> Model:
    """The model with only the named measurements (a scenario without some sensors)."""
    return replace(model, measurements=tuple(mm for mm in model.measurements if mm.name in set(names)))


__all__ = ["EstimatorDesign", "Filter", "ReferenceFilter", "cascade_coefficients", "design_estimator",
           "prefilter_matrices", "prefilter_polynomial",
           "estimator_of", "with_measurements"]
