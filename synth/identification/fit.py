"""`synth identify`: a model's parameters from the machine's records, with what the data showed.

`identify(model, records, estimate)` fits the named parameters by one of two methods: inverse
dynamics (`method=INVERSE`, `inverse`: least squares on the model's own equations, for models
linear in their parameters whose states the readings give) or, by default, multiple shooting
(`shooting`), which fits every unmeasured state at the nodes too, from the model file's values
and, where the fit from there leaves residuals well above the sensors' noise, from further starts
inside the declared ranges; it returns the estimates with standard deviations (the fit's sandwich
covariance scaled by the residuals: `shooting.parameter_covariance`), 95 % intervals, the
correlation matrix, the parameters the records cannot tell apart, the fit per record and sensor
(rms against the declared noise, fit %, the residuals' lag-1 autocorrelation) and, on held-out
records, the validation fit.

Each sensor's weight is its declared noise; after the first fit each weight is set to the rms of
that sensor's residuals and the fit repeated (sensors of different scales weigh as they deserve),
except, where a disturbance is fitted at every sample, for a sensor whose noise is declared.

Example (the tank of tests/models/first_order.yaml, its outflow coefficient k 0.03 where the
model says 0.02, the level read with 1 mm noise):
    >>> import os, tempfile
    >>> from synth.model.loader import load_model
    >>> m = load_model("tests/models/first_order.yaml")
    >>> t = np.arange(0.0, 40.0, 0.05)
    >>> u = 0.5 + 0.4 * np.sin(0.3 * t)
    >>> h = [0.5]
    >>> for k in range(len(t) - 1):
    ...     x = h[-1]
    ...     for _ in range(20):
    ...         x += 0.0025 * (0.1 * u[k] - 0.03 * np.sqrt(x)) / 0.5
    ...     h.append(x)
    >>> h = np.array(h) + np.random.default_rng(1).normal(0.0, 1e-3, len(t))
    >>> path = os.path.join(tempfile.mkdtemp(), "tank.csv")
    >>> np.savetxt(path, np.column_stack([t, u, h]), delimiter=",", header="t,u,h", comments="")
    >>> k = identify(m, [path], ["k"]).estimates[0]
    >>> round(k.value, 3), k.interval[0] < 0.03 < k.interval[1]
    (0.03, True)
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from synth.errors import SynthError
from synth.identification.data import DataError, Record, read_record
from synth.identification.residuals import residual_figures
from synth.identification.shooting import Fit, Problem, Solver, identifiability, parameter_covariance
from synth.identification.smoothing import fit_substeps
from synth.model.model import Model
from synth.model.numbers import key_text, number_text, string_text
from synth.progress import QUIET

#: the two-sided 95 % quantile of the normal distribution
Z95 = 1.959963984540054
#: a fit whose weighted rms residual exceeds this (1: the sensors' noise) tries further starts
RESTART_RMS = 2.0
#: a sensor's residuals with a lag-1 autocorrelation above this are reported (model error)
CORRELATED_RESIDUALS = 0.2
#: significant digits of the values written (the record and the JSON), so that another CPU's last
#: bits do not change a byte: well below any standard deviation the fit can show
DIGITS = 6
#: the most RK4 substeps per sample `--substeps` takes (the fit's work grows with them)
MAX_SUBSTEPS = 400


class IdentifyError(SynthError):
    """A request `synth identify` cannot do as given (located at the model or the data file)."""


@dataclass(frozen=True)
class Estimate:
    name: str
    value: float
    std: float
    interval: tuple[float, float]
    unit: str
    initial: float
    at_bound: bool


@dataclass(frozen=True)
class Identification:
    model: Model
    records: tuple[Record, ...]
    estimates: tuple[Estimate, ...]
    correlation: tuple[tuple[float, ...], ...]
    method: dict
    fit: dict
    validation: dict
    unidentifiable: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()
    seconds: float = 0.0
    starts: tuple[dict, ...] = field(default_factory=tuple)
    #: per record: {"path", "t", "names", "measured", "predicted"} (readings in the model's units;
    #: the prediction of each piece from its node)
    series: tuple[dict, ...] = field(default_factory=tuple, compare=False, repr=False)


def _check_estimate(model: Model, estimate: list[str]) -> None:
    names = {p.name: p for p in model.parameters}
    where = model.where("parameters")
    if not estimate:
        raise IdentifyError("name the parameters to estimate (--estimate NAME,...)", **where)
    for k, n in enumerate(estimate):
        if n not in names:
            raise IdentifyError(f"'{n}' is not a parameter of the model (it has {', '.join(names)})",
                                file=model.source, line=1, key="estimate")
        if n in estimate[:k]:
            raise IdentifyError(f"'{n}' is named twice", file=model.source, line=1, key="estimate")


def _starts(model: Model, estimate: list[str]) -> list[np.ndarray]:
    """The model file's values first, then the range's middle and quarter points (where declared)."""
    params = {p.name: p for p in model.parameters}
    first = np.array([params[n].value for n in estimate], dtype=float)
    out = [first]
    ranged = [(p.min, p.max) if p.min is not None and p.max is not None else None
              for p in (params[n] for n in estimate)]
    for f in (0.5, 0.25, 0.75):
        cand = np.array([lo + f * (hi - lo) if r is not None else v
                         for v, r in zip(first, ranged) for lo, hi in [r or (0.0, 0.0)]])
        if not any(np.allclose(cand, o) for o in out):
            out.append(cand)
    return out


def _round(v: float) -> float:
    return float(f"{v:.{DIGITS}g}") if math.isfinite(v) and v != 0 else float(v)


#: the methods `identify` takes (see the guide: which fits when)
SHOOTING, INVERSE = "shooting", "inverse-dynamics"
METHODS = (SHOOTING, INVERSE)


@dataclass(frozen=True)
class _Solution:
    """What a method gives the common tail of `identify`: the estimates, their covariance, the
    curvature of the parameters' block in the scaled variables theta / scale, which are free of
    their bounds, the fit per record and sensor, the plotted series, the method's record."""
    theta: np.ndarray
    covariance: np.ndarray
    curvature: np.ndarray
    scale: np.ndarray
    free: tuple[bool, ...]
    fit: dict
    series: tuple[dict, ...]
    method: dict
    starts: tuple[dict, ...]
    sigma: np.ndarray
    warnings: tuple[str, ...] = ()


def identify(model: Model, data, estimate, validate=(), segment: int = 10, substeps: int | None = None,
             progress=QUIET, method: str = SHOOTING, cutoff: float | None = None) -> Identification:
    """Fit `estimate` (parameter names) to the records `data` (paths or Records); `validate` are
    held-out records; `substeps` the RK4 substeps per sample (default: `smoothing.fit_substeps`);
    `method` one of METHODS; `cutoff` the inverse model's filter cutoff in Hz (default: from the
    records, `inverse.default_cutoff`); `progress` (synth.progress) is told of every iteration.
    See the module docstring."""
    started = time.perf_counter()
    substeps = _substeps(model, substeps)
    if method not in METHODS:
        raise IdentifyError(f"the method is one of {', '.join(METHODS)}, not {method!r}",
                            file=model.source, line=1, key="method")
    if cutoff is not None and (method != INVERSE or not (isinstance(cutoff, (int, float)) and 0 < cutoff < math.inf)):
        raise IdentifyError("the cutoff (a frequency in Hz above 0) is the inverse model's filter: give it with "
                            f"--method {INVERSE}", file=model.source, line=1, key="cutoff")
    estimate = list(estimate)
    _check_estimate(model, estimate)
    records, held = _records(model, data, validate, estimate)
    params = {p.name: p for p in model.parameters}
    solve = _by_shooting if method == SHOOTING else _by_inverse_dynamics
    sol = solve(model, records, estimate, segment, substeps, progress, cutoff)
    std = np.sqrt(np.maximum(np.diag(sol.covariance), 0.0))
    unidentifiable, undetermined = identifiability(estimate, sol.curvature, sol.theta, sol.scale)
    corr = sol.covariance / np.outer(np.where(std > 0, std, 1.0), np.where(std > 0, std, 1.0))
    from synth.model.quantities import QuantityUnits
    q = QuantityUnits(model)

    def interval(n, v, s):
        """The 95 % interval; for a parameter the records do not determine, its declared range (the
        data showed nothing more; unbounded where none is declared), its std infinite."""
        if n not in undetermined:
            return _round(s), (_round(v - Z95 * s), _round(v + Z95 * s))
        p = params[n]
        return math.inf, (-math.inf if p.min is None else p.min, math.inf if p.max is None else p.max)
    estimates = tuple(Estimate(n, _round(v), *interval(n, v, s), q.of(n) or params[n].unit,
                               float(params[n].value), not free)
                      for n, v, s, free in zip(estimate, sol.theta, std, sol.free))
    warnings = list(sol.warnings) + _warnings(estimates, records, sol.fit)
    validation = {r.path: _validate(model, r, estimate, sol.theta, segment, substeps, sol.sigma) for r in held}
    return Identification(model, tuple(records), estimates,
                          tuple(tuple(_round(float(c)) for c in row) for row in corr), sol.method, sol.fit,
                          validation, tuple(unidentifiable), tuple(warnings),
                          time.perf_counter() - started, sol.starts, sol.series)


def _substeps(model: Model, substeps: int | None) -> int:
    if substeps is None:
        return fit_substeps(model)
    if not (isinstance(substeps, int) and 1 <= substeps <= MAX_SUBSTEPS):
        raise IdentifyError(f"substeps must be a whole number from 1 to {MAX_SUBSTEPS}, not {substeps!r}",
                            file=model.source, line=1, key="substeps")
    return substeps


def _records(model: Model, data, validate, estimate) -> tuple[list[Record], list[Record]]:
    """The records and the held-out ones, read and checked alike (the same sensors, enough readings)."""
    records = [r if isinstance(r, Record) else read_record(model, r) for r in data]
    held = [r if isinstance(r, Record) else read_record(model, r) for r in validate]
    if not records:
        raise IdentifyError("give at least one record (--data RUN.csv)", file=model.source, line=1, key="data")
    for r in records[1:] + held:
        if r.signals != records[0].signals:
            raise DataError(f"the record reads {', '.join(r.names)}, the first one {', '.join(records[0].names)}: "
                            "every record must hold the same sensors", file=r.path, line=1, key="header")
        if r.d_sensor != records[0].d_sensor:
            def read(rec):
                return ", ".join(model.measurements[k].name for k in rec.d_sensor if k >= 0) or "none"
            raise DataError(f"the record reads the disturbance sensors {read(r)}, the first one {read(records[0])}: "
                            "every record must hold the same sensors", file=r.path, line=1, key="header")
    n_readings = sum(int(np.sum(np.isfinite(r.y))) for r in records)
    if n_readings < 10 * max(1, len(estimate)):
        last = records[-1]
        raise DataError(f"{n_readings} readings for {len(estimate)} parameters: too few to estimate them "
                        "(at least ten readings per parameter)", file=last.path, line=1, key="t")
    return records, held


def _by_shooting(model, records, estimate, segment, substeps, progress, cutoff) -> _Solution:
    """Multiple shooting from the model's values and, where needed, further starts; then each
    sensor weighed by its own residuals (see the module docstring)."""
    params = {p.name: p for p in model.parameters}
    bounds = [(params[n].min, params[n].max) for n in estimate]
    problem = Problem(model, records, estimate, segment, substeps)
    solver = Solver(problem, progress=progress)
    tried, best = [], None
    for start in _starts(model, estimate):
        nodes = problem.initial_nodes(start)
        fit = solver.solve(start, nodes, bounds)
        tried.append({"start": [float(v) for v in start], "cost": fit.cost, "iterations": fit.iterations})
        if best is None or fit.cost < best.cost:
            best = fit
        if _weighted_rms(best) <= RESTART_RMS:
            break
    # each sensor weighed by its own residuals; the fit repeated from there where a weight moved by
    # more than a factor of two, else only its Hessian taken again with the new weights.  Where a
    # disturbance is fitted at every sample, a sensor with a declared noise keeps it: the fitted
    # force takes up part of every residual, so their rms is no estimate of the noise (the
    # cylinder's encoder: 0.035 um against its 0.3)
    rms = _sensor_rms(best, problem)
    if problem.nf:
        rms = np.where(problem.declared_noise, 1.0, rms)
    problem.sigma = problem.sigma * np.where(rms > 0, rms, 1.0)
    solver = Solver(problem, progress=progress)
    if np.any((rms > 0) & ((rms > 2.0) | (rms < 0.5))):
        best = solver.solve(best.theta, best.nodes, bounds, best.disturbances)
    else:
        best = solver.refresh(best)
    n_unknown = problem.ne + best.nodes.size
    n_res = int(np.sum(np.isfinite(best.residuals)))
    cov, s2, schur = parameter_covariance(problem, best, n_res - n_unknown + best.nodes.size,
                                          solver.reading_rows(best))
    notes = []
    if best.nondifferentiable:
        notes.append(f"{best.nondifferentiable} of the {len(solver.links)} pieces of the records pass where the model "
                     "has no finite derivative (a quotient through its pole, a kink met exactly): their sensitivities "
                     "there count 0, and the intervals are less certain for it")
    method = {"name": "multiple shooting", "segment_samples": segment, "substeps": substeps,
              "disturbances_fitted": [model.disturbances[i].name for i in problem.free_d],
              "solver": "Levenberg-Marquardt on the sparse normal equations (CasADi derivatives)",
              "iterations": best.iterations, "converged": best.converged, "stop": best.message,
              "residual_variance_factor": _round(s2), "starts": len(tried)}
    return _Solution(best.theta, cov, schur, problem.theta_scale, tuple(best.free), _fit_table(problem, best),
                     _series(problem, best), method, tuple(tried), problem.sigma, tuple(notes))


def _by_inverse_dynamics(model, records, estimate, segment, substeps, progress, cutoff) -> _Solution:
    """The inverse model's least squares (`inverse.fit`); the fit per record and sensor is then the
    `segment`-sample prediction with the estimates fixed, as the validation of a record whose plant
    is not stable is, so that both methods' figures compare."""
    from synth.identification import inverse
    given = cutoff is not None
    sol = inverse.fit(model, records, estimate, cutoff)
    problem, fixed = _predicted(model, records, estimate, sol.theta, segment, substeps, None)
    equations = {n: {k: (_round(v) if isinstance(v, float) else v) for k, v in row.items()}
                 for n, row in sol.equations.items()}
    notes = [f"the inverse model's equation of {n} leaves correlated residuals "
             f"(lag-1 {row['autocorrelation_lag1']:.2f} "
             "after the decimation): the model does not explain all of the records; the intervals allow for the "
             "correlation (Newey-West), not for a model error" for n, row in equations.items()
             if row["autocorrelation_lag1"] is not None and row["autocorrelation_lag1"] > CORRELATED_RESIDUALS]
    if sol.left_out:
        notes.append(f"{sol.left_out} samples gave no row of the inverse model (runs between missing readings or "
                     "gaps too short for its filter, or rows that are not finite)")
    method = {"name": "inverse dynamics", "filter": f"Butterworth order {inverse.FILTER_ORDER}, zero phase",
              "cutoff_hz": sol.cutoff, "cutoff_from": "given" if given else "the records (5 x their band)",
              "decimation": sol.decimation, "rows": sol.rows, "rows_left_out_near_jumps": sol.near_jumps,
              "equations": equations,
              "solver": "bounded weighted least squares, two steps (each equation weighed by its residuals), "
                        "Newey-West covariance",
              "iterations": 2, "converged": True, "stop": "least squares: one solution",
              "residual_variance_factor": _round(sol.residual_variance), "starts": 1,
              "fit_kind": f"{segment}-sample prediction from states fitted at the nodes, the estimates fixed"}
    scale = np.array([abs(model.parameters[i].value) or 1.0 for i in problem.index])
    return _Solution(sol.theta, sol.covariance, sol.information * np.outer(scale, scale), scale,
                     tuple(not b for b in sol.at_bound), _fit_table(problem, fixed), _series(problem, fixed), method,
                     ({"start": [], "cost": None, "iterations": 2},), problem.sigma, tuple(notes))


def _predicted(model, records, estimate, theta, segment, substeps, sigma) -> tuple[Problem, Fit]:
    """The records' pieces of `segment` samples predicted from states fitted at their nodes, the
    estimates `theta` fixed (`sigma`: the sensors' weights; None: their declared noise)."""
    problem = Problem(model, list(records), estimate, segment, substeps)
    if sigma is not None:
        problem.sigma = sigma
    solver = Solver(problem, fix_theta=True)
    return problem, solver.solve(theta, problem.initial_nodes(theta), [(None, None)] * len(estimate))


def _warnings(estimates, records, fit_table: dict) -> list[str]:
    """What the fit's figures should be read with: estimates at a bound, disturbances the records
    lack, residuals that are correlated (model error)."""
    warnings = []
    for e in estimates:
        if e.at_bound:
            warnings.append(f"{e.name} ended at its declared bound ({e.value:g}): the data may want it "
                            "outside the range; its interval is not meaningful there")
    for r in records:
        if r.unmeasured_disturbances:
            warnings.append(f"{r.path}: no column for {', '.join(r.unmeasured_disturbances)}: taken as 0")
    for path, rows in fit_table.items():
        for name, row in rows.items():
            rho = row["autocorrelation_lag1"]
            if rho is not None and rho > CORRELATED_RESIDUALS:
                warnings.append(f"{path}: the residuals of {name} are correlated (lag-1 {rho:.2f}): the model does "
                                "not explain all of this record, and the intervals, which assume it does, may be "
                                "too narrow")
    return warnings


def _series(problem: Problem, fit: Fit) -> tuple[dict, ...]:
    """Per record the measured and the predicted readings at its samples (see Identification)."""
    out, k0 = [], 0
    for r, pc in zip(problem.records, problem.pieces):
        predicted = np.full_like(r.y, np.nan)
        for k, (a, n) in enumerate(zip(pc.start, pc.length)):
            res = fit.residuals[k0 + k, :, :n].T * problem.sigma[None, :]
            predicted[a:a + n] = r.y[a:a + n] + res
        k0 += len(pc.start)
        out.append({"path": r.path, "t": r.t, "names": r.names, "measured": r.y, "predicted": predicted})
    return tuple(out)


def _weighted_rms(fit: Fit) -> float:
    r = fit.residuals[np.isfinite(fit.residuals)]
    return float(np.sqrt(np.mean(r ** 2))) if r.size else 0.0


def _sensor_rms(fit: Fit, problem: Problem) -> np.ndarray:
    out = []
    for j in range(problem.ny):
        r = fit.residuals[:, j, :]
        r = r[np.isfinite(r)]
        out.append(float(np.sqrt(np.mean(r ** 2))) if r.size else 0.0)
    return np.array(out)


def _fit_table(problem: Problem, fit: Fit) -> dict:
    """Per record and sensor: rms residual (in the sensor's unit), its declared noise, the fit %
    (100 (1 - |y - y_hat| / |y - mean y|)) and the residuals' lag-1 autocorrelation."""
    out = {}
    k0 = 0
    for r, pc in zip(problem.records, problem.pieces):
        n = len(pc.start)
        res = fit.residuals[k0:k0 + n] * problem.sigma[None, :, None]
        k0 += n
        rows = {}
        for j, name in enumerate(r.names):
            e = np.concatenate([res[k, j, :pc.length[k]] for k in range(n)])
            y = np.concatenate([r.y[a:a + ln, j] for a, ln in zip(pc.start, pc.length)])
            good = np.isfinite(e) & np.isfinite(y)
            e, y = e[good], y[good]
            rows[name] = _sensor_row(problem.model, r.signals[j], e, y, autocorrelation=True)
        out[r.path] = rows
    return out


def _sensor_row(model, signal, e: np.ndarray, y: np.ndarray, autocorrelation: bool = False) -> dict:
    """One sensor's figures from its residuals e and readings y (both finite): the rms residual (in
    the sensor's unit), its declared noise, the fit % (100 (1 - |e| / |y - mean y|)), with
    `autocorrelation` the residuals' lag-1 autocorrelation, and the samples."""
    kind, i = signal
    figures = {k: None if v is None else _round(v) for k, v in residual_figures(e, y).items()}
    row = {"rms": figures["rms"], "noise": model.measurements[i].noise if kind == "meas" else None,
           "fit_percent": figures["fit_percent"]}
    if autocorrelation:
        row["autocorrelation_lag1"] = figures["autocorrelation_lag1"]
    row["samples"] = int(e.size)
    return row


def _validate(model, record, estimate, theta, segment, substeps, sigma) -> dict:
    """The fit of a held-out record with the estimates fixed.  The states at its nodes are fitted;
    where the plant is stable along the record (every eigenvalue of its Jacobian at the fitted
    states' mean in the open left half plane) the validation is the free run from the first node,
    else (an integrator: a position axis) each piece of `segment` samples predicted from its node,
    since a free run of a plant that is not stable says little; `kind` says which."""
    problem, fit = _predicted(model, [record], estimate, theta, segment, substeps, sigma)
    growth = _largest_growth(problem, fit, theta)
    if growth is not None and growth < 0:
        predicted = _free_run(problem, fit.nodes[0], theta)
        return {"kind": f"free run from the state fitted at the first sample (the plant is stable: largest "
                        f"eigenvalue real part {growth:.3g})",
                "sensors": _prediction_table(problem, record, predicted)}
    why = ("of unknown stability" if growth is None else
           f"not asymptotically stable: largest eigenvalue real part {growth:.3g}"
           + (", an integrator" if abs(growth) < 1e-9 else ""))
    table = _fit_table(problem, fit)[record.path]
    return {"kind": f"{segment}-sample prediction from states fitted at the nodes (the plant is {why})",
            "sensors": table}


def _largest_growth(problem: Problem, fit: Fit, theta) -> float | None:
    """The largest real part of the plant's Jacobian's eigenvalues at the mean fitted state, input
    and disturbance of the record (None where it is not finite)."""
    import casadi as ca
    plant = problem.plant
    x = ca.SX.sym("x", problem.nx)
    r = problem.records[0]
    p = problem.p_nominal.copy()
    p[problem.index] = theta
    jac = ca.Function("plant_jacobian", [x], [ca.jacobian(plant(x, r.u.mean(axis=0), r.d.mean(axis=0), p), x)])
    a = np.array(jac(fit.nodes.mean(axis=0)), dtype=float)
    if not np.all(np.isfinite(a)):
        return None
    return float(np.max(np.linalg.eigvals(a).real))


def _free_run(problem: Problem, x0, theta) -> np.ndarray:
    """The readings of a free run from x0 over the record's measured inputs (NaN after a blow-up)."""
    r = problem.records[0]
    dist = problem.dist(r)
    out = np.full_like(r.y, np.nan)
    x = np.array(x0, dtype=float)
    for k in range(len(r.t)):
        out[k] = np.array(problem.read(x, dist[k], theta, problem.p_nominal)).ravel()
        if k + 1 < len(r.t):
            x = np.array(problem.step(x, r.u[k], dist[k], dist[k + 1], r.t[k + 1] - r.t[k], theta,
                                      problem.p_nominal, 0.0)).ravel()
            if not np.all(np.isfinite(x)):
                break
    return out


def _prediction_table(problem: Problem, record, predicted) -> dict:
    """Per sensor of a record: the figures of `_sensor_row` for measured minus predicted."""
    rows = {}
    for j, name in enumerate(record.names):
        e = record.y[:, j] - predicted[:, j]
        good = np.isfinite(e)
        rows[name] = _sensor_row(problem.model, record.signals[j], e[good], record.y[good, j])
    return rows


def _finite(value):
    """JSON without NaN or Infinity: a value that is not finite is null."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, (np.integer, np.bool_)):
        return value.item()
    return value


def identification_data(result: Identification) -> dict:
    """The object `synth identify --json` prints (every number finite, or null)."""
    return _finite(_identification_data(result))


def _identification_data(result: Identification) -> dict:
    names = [e.name for e in result.estimates]
    return {
        "model": result.model.source,
        "parameters": {e.name: {"value": e.value, "std": e.std, "interval": list(e.interval), "unit": e.unit,
                                "initial": e.initial, "at_bound": e.at_bound} for e in result.estimates},
        "correlation": {"parameters": names, "matrix": [list(row) for row in result.correlation]},
        "method": result.method,
        "fit": result.fit,
        "validation": result.validation,
        "unidentifiable": list(result.unidentifiable),
        "warnings": list(result.warnings),
        "data": [{"file": r.path, "digest": r.digest, "samples": int(len(r.t)), "missing": r.missing,
                  "segments": len(r.segments), "columns_used": list(r.names),
                  "columns_set_aside": [c for c, _ in r.ignored]} for r in result.records],
    }


def identification_text(result: Identification) -> str:
    """The table `synth identify` prints."""
    lines = [f"identification of {result.model.name}: {result.method['name']}, "
             f"{result.method['iterations']} iterations ({result.method['stop']}), "
             f"{result.method['starts']} start(s), {result.seconds:.1f} s",
             f"{'parameter':<12}{'estimate':>14}{'std':>12}{'95 % interval':>30}  unit   (from)"]
    for e in result.estimates:
        interval = f"[{e.interval[0]:.6g}, {e.interval[1]:.6g}]"
        lines.append(f"{e.name:<12}{e.value:>14.6g}{e.std:>12.3g}{interval:>30}  {e.unit:<6} ({e.initial:g})")
    if len(result.estimates) > 1:
        lines.append("correlation: " + "; ".join(
            f"{a.name}-{b.name} {result.correlation[i][j]:+.2f}" for i, a in enumerate(result.estimates)
            for j, b in enumerate(result.estimates) if j > i))
    for name, row in result.method.get("equations", {}).items():
        lines.append(f"equation of {name} ({row['equation']}): residual rms {row['rms']:.3g}"
                     + (f", {row['fit_percent']:.2f} %" if row["fit_percent"] is not None else "")
                     + f", {row['rows']} rows (cutoff {result.method['cutoff_hz']:g} Hz)")
    for path, rows in result.fit.items():
        lines.append(f"fit {path}: " + "; ".join(
            f"{n} rms {v['rms']:.3g}" + (f" (noise {v['noise']:.3g})" if v["noise"] else "") +
            (f", {v['fit_percent']:.2f} %" if v["fit_percent"] is not None else "") for n, v in rows.items()))
    for path, val in result.validation.items():
        lines.append(f"validation {path} ({val['kind']}): " + "; ".join(
            f"{n} {v['fit_percent']:.2f} %" for n, v in val["sensors"].items() if v["fit_percent"] is not None))
    lines += [f"not identifiable: {u}" for u in result.unidentifiable]
    return "\n".join(lines)      # the warnings go to stderr, located (the CLI), or stay in `warnings`




def identification_path(model_source: str) -> Path:
    """MODEL.identification.yaml beside the model file."""
    path = Path(model_source)
    return path.with_name(path.stem + ".identification.yaml")


def record_text(result: Identification, version: str) -> str:
    """The identification record (YAML that any 1.1 or 1.2 reader takes as it is): the model's and
    every data file's digest, the method, the estimates with their std and 95 % interval."""
    q = string_text
    m = result.model
    lines = [f"# The identification of {q(Path(m.source).name)[1:-1]} by `synth identify` "
             f"(synth {q(version)[1:-1]}): the",
             "# estimates are in the model's units; `interval` is the 95 % interval from the fit's",
             "# sandwich covariance scaled by the residuals (it assumes the model explains the data).",
             f"identification_of: {q(Path(m.source).name)}",
             f"model_digest: {q(m.digest)}",
             f"synth: {q(version)}",
             "data:"]
    for r in result.records:
        lines.append(f"  - {{file: {q(Path(r.path).name)}, digest: {q(r.digest)}, samples: {len(r.t)}}}")
    meth = result.method
    if "cutoff_hz" in meth:
        lines.append(f"method: {{name: {q(meth['name'])}, cutoff_hz: {number_text(meth['cutoff_hz'])}, "
                     f"decimation: {meth['decimation']}, rows: {meth['rows']}}}")
    else:
        fitted = ", ".join(q(n) for n in meth["disturbances_fitted"])
        lines.append(f"method: {{name: {q(meth['name'])}, segment_samples: {meth['segment_samples']}, "
                     f"substeps: {meth['substeps']}, disturbances_fitted: [{fitted}]}}")
    def num(v: float) -> str:
        return number_text(v) if math.isfinite(v) else "null"
    lines.append("parameters:")
    for e in result.estimates:
        lines.append(f"  {key_text(e.name)}: {{value: {num(e.value)}, std: {num(e.std)}, "
                     f"interval: [{num(e.interval[0])}, {num(e.interval[1])}], unit: {q(e.unit)}}}")
    if result.unidentifiable:
        lines.append("not_identifiable:")
        lines += [f"  - {q(u)}" for u in result.unidentifiable]
    return "\n".join(lines) + "\n"
