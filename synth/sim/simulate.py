"""Closed-loop simulation of a scenario: the generated C controller against the compiled plant.

The controller is the firmware C that `synth MODEL.yaml` writes, compiled with
the system compiler and called through ctypes once per sample (zero-order
hold).  The plant is compiled C too (see `emit_plant`): classic RK4 with a
fixed step of sample_time / substeps (default 40) inside each sample.  The
input is constant over a sample, so the valve's switch at U = 0 never falls
inside a step; the friction jump at x2 = 0 is crossed with those small steps.
Metrics report, and never hide, where a state leaves its declared bounds.

Example:
    >>> from synth import api
    >>> result = run_scenario(api.load_model("examples/hydraulic_cylinder.yaml"), "bell")  # doctest: +SKIP
    >>> result.metrics["max_abs_error"]["y"] < 1.5e-3  # doctest: +SKIP
    True
"""
from __future__ import annotations

import ctypes
import json
import math
import tempfile
import time
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Mapping

import numpy as np
import sympy

from synth.symbolic.analysis import analyze
from synth.emit.c.code import emit_c, params_struct
from synth.symbolic.contract import STATUS
from synth.symbolic.interface import Interface
from synth.emit.plant.code import emit_plant, emit_run
from synth.errors import ScenarioError
from synth.symbolic.law import ControlLaw, derive_law
from synth.model.model import Model, Scenario, delay_name, inline_definitions, lag_name, plant_of
from synth.sim.firmware import PendingLibrary
from synth.sim.signals import T_SYM, derivative_functions, estimate_derivatives

BITS = {name: bit for name, bit, _ in STATUS}
SUBSTEPS = 40
#: status bits that say why the law fell back to the safe input
FALLBACK_REASONS = ("SINGULAR", "DOMAIN", "NO_BRANCH", "INPUT_NONFINITE")
#: `synth simulate` fails when more than this fraction of the samples fell back
FALLBACK_LIMIT = 0.5
#: an estimated parameter whose std never falls below this fraction of its initial std in a
#: scenario is not excited by it (a warning that names it)
EXCITATION_STD_RATIO = 0.5


@dataclass
class SimulationResult:
    """Arrays (one row per sample) and metrics of one scenario run."""
    scenario: Scenario
    law: ControlLaw
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    ref: np.ndarray          # the controller's ref array per sample
    dist: np.ndarray         # the controller's dist array per sample (as fed)
    y: np.ndarray
    y_ref: np.ndarray
    status: np.ndarray
    x_lo: np.ndarray         # each state's minimum over the sample interval
    x_hi: np.ndarray
    metrics: dict = field(default_factory=dict)

    def summary(self) -> str:
        m = self.metrics
        errs = ", ".join(f"max|e_{k}| = {v:.3g}" for k, v in m["max_abs_error"].items())
        viol = "; ".join(f"{v['state']} {v['bound']} bound left {v['t_start']:.3f}-{v['t_end']:.3f} s "
                         f"(extreme {v['extreme']:.4g})" for v in m["state_violations"]) or "none"
        fell = ""
        if m["fallback_fraction"] > 0:
            why = ", ".join(f"{k} {v}" for k, v in m["status_counts"].items() if k in FALLBACK_REASONS and v)
            fell = f"; FELL BACK in {100 * m['fallback_fraction']:.1f}% of samples ({why})"
        held = ""
        if m.get("limit_contacts"):
            held = "; plant limits held: " + ", ".join(
                f"{c['state']} {c['bound']} {c['t_start']:.3f}-{c['t_end']:.3f} s" for c in m["limit_contacts"][:4])
            held += " ..." if len(m["limit_contacts"]) > 4 else ""
        measured = ""
        if m.get("sensors"):
            measured = f"; on sensors {', '.join(m['sensors']['measurements'])} ({m['sensors']['estimator']})"
            refused = {k: v for k, v in m.get("refused_readings", {}).items() if v}
            if refused:
                measured += ("; readings refused (outside the gate or the declared range of what they read): "
                             + ", ".join(f"{k} {v} samples" for k, v in refused.items()))
        fw = m.get("firmware", {})
        where = ""
        if fw.get("kind") == "pil":
            counts = ", ".join(f"_{e} {c['mean']:.0f}" for e, c in fw["instructions"].items() if e in ("control", "step"))
            where = f" [PIL: float32 on {fw['runs_on'].split(' (')[0]}; instructions per call {counts}]"
        elif fw.get("real") == "float":
            where = " [SIL: float32 host build]"
        drift = ""
        if m.get("internal_dynamics"):
            units = {st.name: st.unit for st in self.law.model.states}
            drift = "; internal dynamics: " + ", ".join(
                f"{d['state']} {d['start']:.4g} -> {d['end']:.4g}{' ' + units[d['state']] if units[d['state']] else ''}"
                f" ({d['mean_rate']:+.3g}/{self.law.model.units.time_unit if self.law.model.units else 's'} mean)"
                for d in m["internal_dynamics"])
        return (f"{self.scenario.name}{where}: {m['steps']} samples in {m['wall_time_s']:.3f} s; {errs}; "
                f"saturated {100 * m['saturated_fraction']:.1f}% of samples{fell}; state violations: {viol}{held}"
                f"{measured}{drift}")


class _Compiled:
    """Controller and plant compiled into one shared library in a private temporary directory; the
    compiler runs in the background from construction until the library is first used."""

    def __init__(self, name: str, sources: tuple[tuple[str, str], ...], plant_name: str | None = None):
        self._dir = tempfile.TemporaryDirectory(prefix="synth-sim-")
        d = Path(self._dir.name)
        for rel, text in sources:
            (d / rel).write_text(text)
        self._names = (name, plant_name or name)
        self._pending = PendingLibrary(d, [d / f"{name}.c", d / "plant.c", d / "run.c"], "sim", "the simulation")

    def __getattr__(self, attr: str):
        # the library's functions (dll, control, advance, init, step) once the compiler is done
        if attr.startswith("_") or "_pending" not in self.__dict__:
            raise AttributeError(attr)
        self._load()
        return self.__dict__[attr]

    def _load(self) -> None:
        name, plant_name = self._names
        self.dll = self._pending.load()
        vp = ctypes.c_void_p
        self.control = getattr(self.dll, f"{name}_control")
        self.control.argtypes = [vp] * 5
        self.control.restype = ctypes.c_int
        self.advance = getattr(self.dll, f"{plant_name}_plant_advance")
        self.advance.argtypes = [vp, vp, vp, vp, vp, vp, vp, ctypes.c_int, ctypes.c_double, vp, vp]
        self.advance.restype = ctypes.c_int
        #: a full-state run's sample loop in one call (emit.plant.code.emit_run)
        self.run = self.dll.synth_run
        self.run.argtypes = ([ctypes.c_long] + [vp] * 3 + [ctypes.c_long, vp, ctypes.c_long, vp, ctypes.c_long, vp,
                                                           ctypes.c_long, vp, ctypes.c_long] + [vp] * 4
                             + [ctypes.c_long, vp, ctypes.c_long, vp, ctypes.c_int, ctypes.c_double])
        self.run.restype = ctypes.c_long
        self.init = getattr(self.dll, f"{name}_init", None)
        self.step = getattr(self.dll, f"{name}_step", None)
        if self.step is not None:
            self.init.argtypes = [vp] * 3
            self.init.restype = ctypes.c_int
            self.step.argtypes = [vp] * 5
            self.step.restype = ctypes.c_int


@lru_cache(maxsize=8)
def _compile(name: str, sources: tuple[tuple[str, str], ...], plant_name: str | None = None) -> _Compiled:
    return _Compiled(name, sources, plant_name)


def compiled_loop(law: ControlLaw, limits=(), plant: Model | None = None) -> _Compiled:
    """The controller and plant of `law` as a loaded library; built once per distinct source.

    Keyed on the generated C text itself, so the scenarios of one model share one
    compilation and a changed model never reuses a stale library.  `limits` are the
    plant's acting limits (a scenario's `plant:` section).
    """
    plant = plant or law.model
    sources = tuple(emit_c(law, "double").items()) + (("plant.c", emit_plant(plant, limits)),
                                                      ("run.c", emit_run(law.model.name, plant)))
    return _compile(law.model.name, sources, plant.name)


def rms(values: np.ndarray) -> float:
    """The root mean square, scaled by the largest magnitude first so that no square overflows (an error
    of 1e200 has the rms it has, not inf and a warning); inf or NaN where a value is."""
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        return 0.0
    largest = float(np.max(np.abs(values)))
    if not math.isfinite(largest) or largest == 0.0:
        return largest
    if largest < 1e150:         # no square overflows: the plain formula (the figures as they always were)
        return float(np.sqrt(np.mean(values ** 2)))
    return largest * float(np.sqrt(np.mean((values / largest) ** 2)))


def _ptr(array: np.ndarray) -> int:
    return array.ctypes.data


def _signals(scenario: Scenario, law: ControlLaw, times: np.ndarray):
    ref = np.zeros((len(times), len(law.references)))
    for name, expr in scenario.reference.items():
        cols = [k for k, s in enumerate(law.references) if s.signal == name]
        fns = derivative_functions(expr, len(cols) - 1)
        for col, fn in zip(cols, fns):
            ref[:, col] = fn(times)
    dist = np.zeros((len(times), len(law.disturbances)))
    for name, expr in scenario.disturbance.items():
        cols = [k for k, s in enumerate(law.disturbances) if s.signal == name]
        if not cols:
            continue
        if scenario.disturbance_derivatives == "exact":
            for col, fn in zip(cols, derivative_functions(expr, len(cols) - 1)):
                dist[:, col] = fn(times)
        else:
            sampled = derivative_functions(expr, 0)[0](times)
            dist[:, cols] = estimate_derivatives(sampled, scenario.sample_time, len(cols) - 1)
    return ref, dist


def _plant_disturbances(scenario: Scenario, model: Model, times: np.ndarray, substeps: int) -> np.ndarray:
    h = scenario.sample_time / substeps
    grid = times[:, None] + np.arange(2 * substeps + 1)[None, :] * (h / 2)
    out = np.zeros((len(times), 2 * substeps + 1, max(len(model.disturbances), 1)))
    for k, d in enumerate(model.disturbances):
        expr = scenario.disturbance.get(d.name, sympy.Integer(0))
        out[:, :, k] = derivative_functions(expr, 0)[0](grid)
    return out


def _output_function(model: Model):
    expand = inline_definitions(model.definitions)
    exprs = [o.expr.xreplace(expand).xreplace(model.parameter_values) for o in model.outputs]
    fn = sympy.lambdify([s.sym for s in model.states], exprs, modules="numpy")
    return lambda x: np.stack([np.broadcast_to(np.asarray(v, dtype=float), (len(x),))
                               for v in fn(*x.T)], axis=1)


def run_scenario(model: Model, name: str, law: ControlLaw | None = None,
                 substeps: int = SUBSTEPS, plant: Model | None = None, firmware: str = "double") -> SimulationResult:
    """Run one scenario of `model` and compute its metrics (nothing is written).

    `plant` is another model to run the controller on (same inputs and
    disturbances, at least the controller's states by name; more states such as
    a valve spool's are fine); by default the plant is `model` itself.
    `firmware` is what runs the controller: "double" (the host build, in the
    loop's own library), "float" (the host's float32 build) or "pil" (the float32
    build on an emulated Cortex-M4F, synth.sim.pil).

    Example:
        >>> from synth import load_model
        >>> r = run_scenario(load_model("examples/hydraulic_cylinder.yaml"), "bell")
        >>> r.metrics["max_abs_error"]["y"] < 1.5e-3, r.metrics["state_violations"]
        (True, [])
    """
    runner = ScenarioRunner(model, name, law, substeps, plant)
    if firmware == "double":
        return runner.run()
    if firmware == "float":
        from synth.sim.firmware import HostFirmware
        target = HostFirmware(runner.law, "float")
    elif firmware == "pil":
        from synth.sim.pil import TargetFirmware
        target = TargetFirmware(runner.law, model.where(f"scenarios.{name}"))
    else:
        raise ValueError(f"firmware must be 'double', 'float' or 'pil', not {firmware!r}")
    try:
        return runner.run(firmware=target)
    finally:
        target.close()


class ScenarioRunner:
    """One scenario prepared once (law, compiled loop, signals, disturbance grid), run many times.

    `run(controller=..., plant=...)` varies params-struct fields of the controller (gains,
    or its model parameters) and parameters of the plant by name, and an input's actuator lag
    as `<input>.lag` (s) and its delay as `<input>.delay` (samples); everything else is reused, so
    a run costs the loop and its metrics only (sweeps call it thousands of times).

    The plant's inputs act through their declared delays and lags (`inputs: U: {delay: ..., lag:
    ...}` of the plant model: their values), before a scenario's `plant: actuators`.
    """

    def __init__(self, model: Model, name: str, law: ControlLaw | None = None, substeps: int = SUBSTEPS,
                 plant: Model | None = None):
        scenario = {s.name: s for s in model.scenarios}.get(name)
        if scenario is None:
            known = ", ".join(s.name for s in model.scenarios) or "none"
            raise ScenarioError(f"no scenario '{name}' (the model has: {known})", **model.where("scenarios"))
        self.model, self.scenario, self.substeps = model, scenario, substeps
        self.plant = plant = plant or plant_of(model)
        _check_plant(model, plant, scenario)
        law = law or derive_law(analyze(model))
        #: measured mode: the loop runs <name>_step on sensor signals (scenario `sensors:`)
        self.sensors = None
        #: estimated parameters the scenario's sensors cannot tell apart (not estimated in it)
        self.dropped: tuple[str, ...] = ()
        if scenario.sensors:
            full = law
            law = _law_with_sensors(law, scenario)
            self.sensors = _Sensors(law, scenario, plant)
            if model.estimator is not None:
                kept = set(law.model.estimator.parameters)
                self.dropped = tuple(p for p in full.model.estimator.parameters if p not in kept)
        self.law = law
        self.compiled = compiled_loop(law, scenario.plant.limits, plant)
        #: a full-state run's samples in one C call (`synth_run`); False: the Python loop, which makes
        #: the same calls (tests/test_simulate.py compares the two byte for byte)
        self.c_loop = True
        self.n = int(round(scenario.duration / scenario.sample_time))
        self.times = np.arange(self.n) * scenario.sample_time
        self.ref, self.dist = _signals(scenario, law, self.times)
        self.dgrid = np.ascontiguousarray(_plant_disturbances(scenario, plant, self.times, substeps))
        params = Interface.of(law).params
        self.fields = [f.field for f in params]
        self.field_values = [f.value for f in params]
        if self.sensors is not None:   # the firmware's sample time is the loop's
            self.field_values[self.fields.index("T_s")] = scenario.sample_time
        # the plant may differ from the controller's model (scenario `plant: parameters`, another model)
        self.plant_values = {p.name: scenario.plant.parameters.get(p.name, p.value) for p in plant.parameters}
        #: the plant's declared actuator lags, by `<input>.lag` (what a run's plant changes may vary)
        self.lags = {lag_name(u.name): u.lag.value for u in plant.inputs if u.lag is not None}
        #: and their declared delays (whole samples), by `<input>.delay`
        self.delays = {delay_name(u.name): u.delay.value for u in plant.inputs if u.delay is not None}
        plant_states = [st.name for st in plant.states]
        #: where each of the controller's states is among the plant's
        self.gather = np.array([plant_states.index(st.name) for st in model.states])
        self.initial = np.array([scenario.initial_state.get(st.name, st.nominal if st.nominal is not None else 0.0)
                                 for st in plant.states])
        self.outputs = _output_function(model)

    def run(self, controller: dict | None = None, plant: dict | None = None, firmware=None) -> SimulationResult:
        """One run; `firmware` (see synth.sim.firmware) replaces the loop's double host build of the
        controller: a float32 host build, or the target under QEMU (processor in the loop)."""
        model, scenario, law, n, substeps = self.model, self.scenario, self.law, self.n, self.substeps
        compiled = self.compiled
        values = self._controller_values(controller or {})
        params = params_struct(compiled.dll, law, values)
        plant_values, lags, delays = self._plant_changes(plant or {})
        plant_params = np.array([plant_values[p.name] for p in self.plant.parameters] or [0.0])
        nx, nu = len(self.plant.states), len(model.inputs)
        same = [st.name for st in self.plant.states] == [st.name for st in model.states]
        # Every array is written in place by the C code: row k of xs is the plant's state at
        # t_k, the plant advances it into row k + 1; the controller sees its own states of it
        # (xc, gathered by name where the plant is another model).
        xs = np.zeros((n + 1, nx))
        xs[0] = self.initial
        xc = xs if same else np.zeros((n + 1, len(model.states)))
        us, lo, hi = np.zeros((n, nu)), np.zeros((n, nx)), np.zeros((n, nx))
        status = np.zeros(n, dtype=np.int64)
        ref, dist = self.ref, self.dist
        ref_c, dist_c = np.ascontiguousarray(ref), np.ascontiguousarray(dist if dist.size else np.zeros((n, 1)))
        h = scenario.sample_time / substeps
        control, advance = compiled.control, compiled.advance
        p_ptr, pp_ptr = _ptr(params), _ptr(plant_params)
        actuate = _Actuators(scenario, model) if scenario.plant.actuators else None
        # the declared lags act inside each sample: their outputs (closed at first) and per-substep gains
        lagged = np.zeros(nu)
        gains = np.ascontiguousarray(lag_gains(model, dict(self.lags, **lags), h))
        u_lag = np.zeros((n, nu))
        # the declared delays: the plant's command is the one of that many samples ago (0 before)
        delay = [int(round(delays.get(delay_name(u.name), 0))) for u in model.inputs]
        delayed = np.zeros((n, nu)) if any(delay) else us
        applied = np.zeros((n, nu)) if actuate or any(delay) else us   # what the plant receives
        g_ptr, l_ptr = _ptr(gains), _ptr(lagged)
        (x0, xs_s), (u0, us_s), (r0, r_s), (d0, d_s), (g0, g_s), (lo0, lo_s), (hi0, hi_s), (c0, c_s), \
            (a0, a_s) = [(arr.ctypes.data, arr.strides[0])
                         for arr in (xs, us, ref_c, dist_c, self.dgrid, lo, hi, xc, applied)]
        gather, steps, sensors = self.gather, n, self.sensors
        if sensors is not None:
            # the firmware's state, its readings and raw setpoints, what it estimated and read
            est, state, meas, step_ref = (sensors.start(n), np.zeros(sensors.state_size),
                                          np.zeros(max(len(sensors.design.measurements), 1)),
                                          np.ascontiguousarray(sensors.step_reference(ref, self.times)))
            s_ptr, m_ptr, sr0, sr_s = _ptr(state), _ptr(meas), step_ref.ctypes.data, step_ref.strides[0]
            step, init = compiled.step, compiled.init
            readings = np.full((n, len(sensors.design.measurements)), np.nan)
        if firmware is not None:
            firmware.start(values)
            nref, ndist = ref_c.shape[1], len(law.disturbances)
        in_c = self.c_loop and sensors is None and firmware is None and same and not actuate and not any(delay)
        start = time.perf_counter()
        if in_c:      # the same calls as the loop below, in one (emit.plant.code.emit_run): the same bytes
            steps = compiled.run(n, p_ptr, pp_ptr, x0, xs_s // 8, u0, us_s // 8, r0, r_s // 8, d0, d_s // 8, g0,
                                 g_s // 8, g_ptr, l_ptr, _ptr(u_lag), lo0, lo_s // 8, hi0, hi_s // 8, _ptr(status),
                                 substeps, h)
        for k in range(0 if in_c else n):
            x_k, u_k = x0 + k * xs_s, u0 + k * us_s
            if not same:
                xc[k] = xs[k, gather]
            if sensors is None:
                if firmware is None:
                    status[k] = control(p_ptr, c0 + k * c_s, r0 + k * r_s, d0 + k * d_s, u_k)
                else:
                    status[k], us[k] = firmware.control(xc[k], ref_c[k, :nref], dist_c[k, :ndist])
            else:
                meas[:] = sensors.measure(k, xs[k], self.dgrid[k, 0])
                readings[k] = meas[:len(readings[k])]
                if firmware is None:
                    if k == 0:
                        init(s_ptr, p_ptr, m_ptr)
                    status[k] = step(p_ptr, s_ptr, m_ptr, sr0 + k * sr_s, u_k)
                    est[k] = state
                else:
                    if k == 0:
                        firmware.init(meas)
                    status[k], us[k], est[k] = firmware.step(meas, step_ref[k])
            if any(delay):
                delayed[k] = [us[k - d, j] if k >= d else 0.0 for j, d in enumerate(delay)]
                if not actuate:
                    applied[k] = delayed[k]
            if actuate:
                applied[k] = actuate(delayed, k)
            u_lag[k] = lagged
            if advance(pp_ptr, x_k, x_k + xs_s, a0 + k * a_s, g_ptr, l_ptr, g0 + k * g_s, substeps, h, lo0 + k * lo_s,
                       hi0 + k * hi_s):
                steps = k + 1
                break
        wall = time.perf_counter() - start
        if not same:   # xc was filled row by row in the loop; the extremes are the plant's
            lo, hi = lo[:, gather], hi[:, gather]
        result = self._result(steps, n, wall, firmware, xc, us, status, lo, hi, xs, applied, u_lag)
        if sensors is not None:
            self._add_estimation(result, est[:steps], readings[:steps], plant_values)
        return result

    def _result(self, steps: int, n: int, wall: float, firmware, xc, us, status, lo, hi, xs, applied,
                u_lag) -> SimulationResult:
        """A run's result over its first `steps` samples of n, with its metrics (`run`'s arrays)."""
        result = SimulationResult(self.scenario, self.law, self.times[:steps], xc[:steps], us[:steps],
                                  self.ref[:steps], self.dist[:steps], self.outputs(xc[:steps]),
                                  self._output_references(steps), status[:steps], lo[:steps], hi[:steps])
        result.metrics = _metrics(result, wall, steps < n, self.substeps)
        result.metrics["firmware"] = firmware.report() if firmware is not None else \
            {"kind": "sil", "real": "double", "runs_on": "this machine (the system compiler)"}
        result.plant_x = xs[:steps]
        result.u_applied = applied[:steps]
        result.u_lag = u_lag[:steps]     # each declared lag's output at the start of each sample
        result.estimates = None
        result.readings = None
        return result

    def _controller_values(self, controller: Mapping[str, float]) -> list[float]:
        """The params struct's field values of one run with `controller`'s changes."""
        values = list(self.field_values)
        for name, value in controller.items():
            values[self.fields.index(name)] = value
        return values

    def _plant_changes(self, plant: Mapping[str, float]) -> tuple[dict, dict, dict]:
        """The plant's parameter values, lags and delays of one run with `plant`'s changes."""
        changes = dict(plant)
        lags = {name: changes.pop(name) for name in list(changes) if name in self.lags}
        delays = dict(self.delays, **{name: changes.pop(name) for name in list(changes) if name in self.delays})
        if changes.keys() - self.plant_values.keys():
            raise KeyError(f"the plant has no {', '.join(sorted(changes.keys() - self.plant_values.keys()))}")
        return dict(self.plant_values, **changes), lags, delays

    def _output_references(self, steps: int) -> np.ndarray:
        """Each output's reference y_rt over the first `steps` samples."""
        law = self.law
        return np.stack([self.ref[:steps, [k for k, s in enumerate(law.references) if s.signal == o.name][0]]
                         for o in self.model.outputs], axis=1)

    def _add_estimation(self, result: SimulationResult, est: np.ndarray, readings: np.ndarray,
                        plant_values: Mapping[str, float]) -> None:
        """What the firmware read and estimated, into `result`: its readings, its step state, the
        estimates and their errors, the disturbances it fed the law, the parameters' estimation."""
        sensors, scenario, times = self.sensors, self.scenario, result.t
        #: what the firmware read at each sample (noise, resolution, bias and delay as declared)
        result.readings = readings
        result.reading_names = tuple(mm.name for mm in sensors.design.measurements)
        result.step_state = est
        result.estimates = sensors.estimates(est, result.x, times, plant_values)
        nx = len(self.model.states)
        result.dist = est[:, nx:nx + len(self.law.disturbances)]     # what the law was fed: the estimates
        result.metrics["estimation"] = sensors.errors(result.estimates)
        result.metrics["warnings"] = [
            f"scenario {scenario.name}: without the sensor(s) {', '.join(se.measurement for se in scenario.sensors if not se.present)},"
            f" {name} is not observable and not estimated (the law uses its declared value)"
            for name in self.dropped]
        if sensors.design.parameters_estimated:
            result.metrics["parameter_estimation"] = sensors.parameter_report(est, times, plant_values)
            result.metrics["warnings"] += [
                f"scenario {scenario.name} hardly excites {name}: the std of its estimate falls only to "
                f"{100 * rep['std_ratio']:.0f}% of its initial value, so the estimate stays near where it started"
                for name, rep in result.metrics["parameter_estimation"].items()
                if rep["std_ratio"] > EXCITATION_STD_RATIO]
        result.metrics["sensors"] = sensors.describe()
        # per sensor, the samples whose reading the firmware refused (outside its innovation gate or the
        # physical range of what it reads: REJECTED), from the step's own counters
        rejected = sensors.member(est, "rejected")
        result.metrics["refused_readings"] = {mm.name: int(np.count_nonzero(rejected[:, i] > 0))
                                              for i, mm in enumerate(sensors.design.measurements)}
        result.metrics["disturbance_derivatives"] = f"from the sensors ({sensors.design.kind})"


def _law_with_sensors(law: ControlLaw, scenario: Scenario) -> ControlLaw:
    """The law whose model keeps only the measurements present in the scenario (its estimator is
    designed for them: without a force sensor the EKF estimates F_d as a disturbance observer)."""
    from dataclasses import replace
    from synth.symbolic.estimator import with_measurements
    absent = {se.measurement for se in scenario.sensors if not se.present}
    if not absent:
        return law
    model = law.model
    sub = with_measurements(model, [mm.name for mm in model.measurements if mm.name not in absent])
    if not sub.measurements:
        raise ScenarioError(f"scenario '{scenario.name}' removes every measurement",
                            **model.where(f"scenarios.{scenario.name}.sensors"))
    from synth.errors import ModelError, UnobservableParameter
    from synth.symbolic.estimator import estimator_of
    while True:
        reduced = replace(law, analysis=replace(law.analysis, model=sub))
        try:
            estimator_of(reduced)
            return reduced
        except UnobservableParameter as exc:
            # a parameter the remaining sensors cannot tell apart is not estimated in this scenario
            # (`ScenarioRunner.dropped` names it)
            sub = replace(sub, estimator=replace(sub.estimator, parameters=tuple(
                p for p in sub.estimator.parameters if p not in exc.parameters)))
        except ModelError as exc:
            raise ScenarioError(f"without {', '.join(sorted(absent))}: {exc.message}",
                                **model.where(f"scenarios.{scenario.name}.sensors")) from None


class _Sensors:
    """The measurements as a scenario's sensors deliver them, one sample at a time: the model's
    expression on the plant's state and disturbances, plus bias and seeded Gaussian noise,
    quantized to the resolution, `delay` samples late.  Also the bookkeeping of the estimates."""

    def __init__(self, law: ControlLaw, scenario: Scenario, plant: Model):
        from synth.emit.c.estimator import state_layout
        from synth.symbolic.estimator import estimator_of
        self.law, self.scenario = law, scenario
        model = law.model
        self.design = design = estimator_of(law)
        if design is None:
            raise ScenarioError(f"scenario '{scenario.name}' has sensors but the model no measurements",
                                **model.where(f"scenarios.{scenario.name}.sensors"))
        self.layout = state_layout(design)
        self.state_size = sum(size for _, size, _ in self.layout)
        plant_states = [st.sym for st in plant.states]
        values = {p.sym: p.value for p in model.parameters}      # the controller's, where the plant lacks one
        values.update({p.sym: scenario.plant.parameters.get(p.name, p.value) for p in plant.parameters})
        # the design's measurement expressions have the model's definitions written out already
        exprs = [e.xreplace(values) for e in design.meas_exprs]
        self._fn = sympy.lambdify([plant_states, list(plant.disturbance_syms)], exprs, modules="math")
        #: the plant's disturbances (the disturbance grid has one column, of zeros, where it has none)
        self._nd = len(plant.disturbance_syms)
        by_name = {se.measurement: se for se in scenario.sensors}
        self.specs = [by_name.get(mm.name) for mm in design.measurements]
        #: per sensor of the scenario: (its reading's index, bias, resolution); (index, delay) where late
        self._errors = [(i, float(se.bias), float(se.resolution)) for i, se in enumerate(self.specs) if se is not None]
        self._delays = [(i, int(se.delay)) for i, se in enumerate(self.specs) if se is not None and se.delay]

    def start(self, n: int) -> np.ndarray:
        """Reset the noise and delay lines for a run of n samples; returns the buffer of the step's
        state after each sample (`<name>_state_t` as an array: x, dist, ... first)."""
        rng = np.random.default_rng(self.scenario.seed)
        self.noise = np.stack([rng.standard_normal(n) * (se.noise if se else 0.0) for se in self.specs], axis=1) \
            if self.specs else np.zeros((n, 0))
        self.history: list[np.ndarray] = []
        return np.zeros((n, self.state_size))

    def member(self, states: np.ndarray, name: str) -> np.ndarray:
        """The columns of one member of the step's state (`z`, `P`, ...) in a buffer of states."""
        pos = 0
        for member, size, _ in self.layout:
            if member == name:
                return states[:, pos:pos + size]
            pos += size
        raise KeyError(name)

    def parameter_report(self, states: np.ndarray, times: np.ndarray, plant_values: dict) -> dict:
        """Per estimated parameter: the plant's value, the estimate at the end and its relative error,
        the time after which it stays within 5 % of the plant's value, and how far the EKF's std
        fell (std_ratio: final / initial; near 1 means the scenario does not excite it)."""
        design = self.design
        z, cov = self.member(states, "z"), self.member(states, "P")
        nz = len(design.z)
        out = {}
        for name, i, _, _ in design.parameters_estimated:
            true = plant_values.get(name, dict((p.name, p.value) for p in self.law.model.parameters)[name])
            est = z[:, i]
            std = np.sqrt(np.maximum(cov[:, i * (nz + 1)], 0.0)) * design.z_scale[i]
            rel = np.abs(est - true) / abs(true) if true else np.abs(est - true)
            outside = np.nonzero(rel > 0.05)[0]
            settled = (float(times[outside[-1] + 1]) if outside.size and outside[-1] + 1 < len(times)
                       else None if outside.size else float(times[0]))
            sigma0 = dict(design.initial_std)[f"sigma0_{name}"]
            out[name] = {"true": float(true), "final": float(est[-1]), "relative_error_final": float(rel[-1]),
                         "max_relative_error_after_3s": float(np.max(rel[times >= 3.0])) if np.any(times >= 3.0)
                         else None,
                         "within_5_percent_from_s": settled, "std_final": float(std[-1]),
                         "std_ratio": float(np.min(std) / sigma0)}
        return out

    def measure(self, k: int, x: np.ndarray, d: np.ndarray) -> np.ndarray:
        """Sample k's readings of state x and disturbances d (each sensor's expression, bias, noise,
        resolution, delay).  Python floats per reading (the same IEEE operations as NumPy's scalars,
        about three times faster: a design measures millions of samples)."""
        raw = [float(v) for v in self._fn(list(x), list(d[:self._nd]))]
        noise = self.noise[k].tolist()
        for i, bias, resolution in self._errors:
            v = raw[i] + bias + noise[i]
            if resolution > 0:
                v = resolution * math.floor(v / resolution + 0.5)
            raw[i] = v
        read = np.array(raw, dtype=float)
        self.history.append(read)
        out = read.copy()
        for i, delay in self._delays:
            out[i] = self.history[max(k - delay, 0)][i]
        return out

    def step_reference(self, ref: np.ndarray, times: np.ndarray) -> np.ndarray:
        """The ref[] of <name>_step: the law's layout, or one raw setpoint per output when filtered."""
        if not self.design.reference_filters:
            return ref
        cols = [[k for k, s in enumerate(self.law.references) if s.signal == rf.output and s.order == 0][0]
                for rf in self.design.reference_filters]
        return ref[:, cols]

    def estimates(self, est: np.ndarray, x_true: np.ndarray, times: np.ndarray, plant_values: dict) -> dict:
        """Estimated and true value of each quantity the law receives that is not measured as it is
        (and of each estimated parameter: the plant's value)."""
        m, law = self.law.model, self.law
        nx = len(m.states)
        out = {}
        for j, (st, src) in enumerate(zip(m.states, self.design.x_source)):
            if src[0] != "meas":
                out[st.name] = (est[:, j], x_true[:, j])
        for k, (sig, src) in enumerate(zip(law.disturbances, self.design.dist_source)):
            if src[0] in ("meas", "zero"):
                continue
            out[f"{sig.signal}_{sig.order}"] = (est[:, nx + k], self._true_signal(sig.signal, sig.order)(times))
        z = self.member(est, "z") if self.design.parameters_estimated else None
        defaults = {p.name: p.value for p in m.parameters}
        for name, i, _, _ in self.design.parameters_estimated:
            out[name] = (z[:, i], np.full(len(times), plant_values.get(name, defaults[name])))
        return out

    @lru_cache(maxsize=None)
    def _true_signal(self, signal: str, order: int):
        """The exact order-th derivative of a scenario disturbance, as a function of t (derived once,
        not on every run of a sweep)."""
        expr = self.scenario.disturbance.get(signal, sympy.Integer(0))
        return derivative_functions(expr, order)[order]

    @staticmethod
    def errors(estimates: dict) -> dict:
        return {name: {"max_abs": float(np.max(np.abs(e - t))), "rms": rms(e - t)}
                for name, (e, t) in estimates.items()}

    def describe(self) -> dict:
        return {"estimator": self.design.kind,
                "measurements": [mm.name for mm in self.design.measurements],
                "sensors": {se.measurement: {"resolution": se.resolution, "noise": se.noise, "delay": se.delay,
                                             "bias": se.bias, "present": se.present}
                            for se in self.scenario.sensors}}


class _Actuators:
    """The inputs as the plant receives them (scenario `plant: actuators`), one sample at a time:
    the command of `delay` samples ago, through a sampled first-order lag, a rate limit, and a
    valve overlap (no flow while |u| <= overlap, u - sign(u) overlap beyond).  An input's declared
    lag (`inputs: U: {lag: ...}`) is not here: it acts inside the sample (`lag_gains`)."""

    def __init__(self, scenario: Scenario, model: Model):
        period = scenario.sample_time
        by_name = {a.input: a for a in scenario.plant.actuators}
        self.specs = [by_name.get(u.name) for u in model.inputs]
        self.alpha = [1.0 if a is None or a.lag == 0 else 1.0 - math.exp(-period / a.lag) for a in self.specs]
        self.step = [math.inf if a is None or a.rate_limit is None else a.rate_limit * period for a in self.specs]
        self.state = np.zeros(len(model.inputs))     # the actuator's output, starting closed

    def __call__(self, commands: np.ndarray, k: int) -> np.ndarray:
        out = np.empty(len(self.specs))
        for j, a in enumerate(self.specs):
            delay = a.delay if a else 0
            cmd = commands[k - delay, j] if k >= delay else 0.0
            target = cmd if self.alpha[j] == 1.0 else self.state[j] + self.alpha[j] * (cmd - self.state[j])
            if math.isinf(self.step[j]):
                self.state[j] = target
            else:
                self.state[j] += min(max(target - self.state[j], -self.step[j]), self.step[j])
            v, overlap = self.state[j], (a.overlap if a else 0.0)
            out[j] = math.copysign(max(abs(v) - overlap, 0.0), v)
        return out


def lag_gains(model: Model, lags: Mapping[str, float], h: float) -> list[float]:
    """Per input of `model`, (beta, gamma) of its first-order lag over one substep h with the command
    c held: the lag's output a moves to c + (a - c) beta, and the plant receives its mean over the
    substep, c + (a - c) gamma (beta = e^(-h/tau), gamma = tau/h (1 - beta); both 0 without a lag:
    the command itself).  `lags`: tau by `<input>.lag`.  Through mpmath, every machine's last bit."""
    import mpmath
    out = []
    with mpmath.workdps(40):
        for u in model.inputs:
            tau = lags.get(lag_name(u.name), 0.0)
            if tau > 0:
                ratio = mpmath.mpf(h) / mpmath.mpf(tau)
                beta = mpmath.exp(-ratio)
                out += [float(beta), float((1 - beta) / ratio)]
            else:
                out += [0.0, 0.0]
    return out


def _check_plant(model: Model, plant: Model, scenario: Scenario) -> None:
    """A plant model must take the controller's inputs and disturbances and have its states (by name)."""
    where = plant.where("states")
    for kind in ("inputs", "disturbances"):
        mine, theirs = [v.name for v in getattr(model, kind)], [v.name for v in getattr(plant, kind)]
        if mine != theirs:
            raise ScenarioError(f"the plant's {kind} ({', '.join(theirs) or 'none'}) are not the controller's "
                                f"({', '.join(mine) or 'none'})", **plant.where(kind))
    missing = [st.name for st in model.states if st.name not in {p.name for p in plant.states}]
    if missing:
        raise ScenarioError(f"the plant has no state {', '.join(missing)} (the controller needs every state "
                            "of its model, by name)", **where)
    plant_params = {p.name for p in plant.parameters}
    unknown = [name for name in scenario.plant.parameters if name not in plant_params]
    if unknown:
        raise ScenarioError(f"scenario '{scenario.name}' varies {', '.join(unknown)}, which the plant does not "
                            "have", **plant.where("parameters"))
    plant_states = {p.name for p in plant.states}
    for lim in scenario.plant.limits:
        for name in (lim.state, lim.stop):
            if name is not None and name not in plant_states:
                raise ScenarioError(f"scenario '{scenario.name}' limits {name}, which the plant does not have",
                                    **where)


def _intervals(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) sample indices of each run of True (from the mask's edges: a design computes
    the metrics of thousands of runs, and a loop over every sample took 6 % of its time)."""
    flags = np.asarray(mask, dtype=bool).ravel()
    edges = np.diff(np.concatenate(([False], flags, [False])).astype(np.int8))
    return [(int(a), int(b)) for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1)]


def _metrics(r: SimulationResult, wall: float, diverged: bool, substeps: int) -> dict:
    m = r.law.model
    period = r.scenario.sample_time
    e = r.y_ref - r.y
    saturated = (r.status & BITS["SATURATED"]) != 0
    fallback = (r.status & BITS["FALLBACK"]) != 0
    violations = []
    for j, s in enumerate(m.states):
        for bound, limit, values, worse in (("min", s.min, r.x_lo[:, j], np.min),
                                            ("max", s.max, r.x_hi[:, j], np.max)):
            if limit is None:
                continue
            outside = values < limit if bound == "min" else values > limit
            for a, b in _intervals(outside):
                violations.append({"state": s.name, "bound": bound, "t_start": round(float(r.t[a]), 9),
                                   "t_end": round(float(r.t[b] + period), 9),
                                   "extreme": float(worse(values[a:b + 1]))})
    contacts = []   # the plant's acting limits (scenario `plant: limits`): where the state sat on one
    index = {st.name: j for j, st in enumerate(m.states)}
    for lim in r.scenario.plant.limits:
        j = index[lim.state]
        for bound, limit, values in (("min", lim.min, r.x_lo[:, j]), ("max", lim.max, r.x_hi[:, j])):
            if limit is None:
                continue
            touching = values <= limit if bound == "min" else values >= limit
            for a, b in _intervals(touching):
                contacts.append({"state": lim.state, "bound": bound, "t_start": round(float(r.t[a]), 9),
                                 "t_end": round(float(r.t[b] + period), 9)})
    counts = {"OK": int((r.status == 0).sum())}
    for name, bit, _ in STATUS:
        counts[name] = int(((r.status & bit) != 0).sum())
    return {
        "scenario": r.scenario.name,
        "max_abs_error": {o.name: float(np.max(np.abs(e[:, i]))) for i, o in enumerate(m.outputs)},
        "rms_error": {o.name: rms(e[:, i]) for i, o in enumerate(m.outputs)},
        "saturated_fraction": float(saturated.mean()),
        "saturation_intervals": [[round(float(r.t[a]), 9), round(float(r.t[b] + period), 9)]
                                 for a, b in _intervals(saturated)],
        "fallback_fraction": float(fallback.mean()),
        "fallback_intervals": [
            [round(float(r.t[a]), 9), round(float(r.t[b] + period), 9),
             [name for name in FALLBACK_REASONS if (np.bitwise_or.reduce(r.status[a:b + 1]) & BITS[name])]]
            for a, b in _intervals(fallback)],
        "state_violations": violations,
        "limit_contacts": contacts,
        "plant_parameters": dict(r.scenario.plant.parameters),
        "status_counts": counts,
        "steps": int(len(r.t)),
        "diverged": diverged,
        "disturbance_derivatives": r.scenario.disturbance_derivatives,
        "substeps": substeps,
        "wall_time_s": round(wall, 6),
        "internal_dynamics": _internal_drift(r),
    }


def _internal_drift(r: SimulationResult) -> list[dict]:
    """How far and how fast the internal dynamics' states (the zero dynamics' coordinates) moved over
    the run: start, end, least and largest value, the mean drift rate (end - start per time unit)
    and the largest rate over a tenth of the run; empty where the model has none."""
    zd = r.law.analysis.zero_dynamics
    if zd is None or not zd.coordinates or len(r.t) < 2:
        return []
    names = [s.name for s in r.law.model.states]
    span = float(r.t[-1] - r.t[0]) or 1.0
    window = max(1, len(r.t) // 10)
    out = []
    for name in zd.coordinates:
        v = r.x[:, names.index(name)]
        rates = (v[window:] - v[:-window]) / float(r.t[window] - r.t[0]) if len(v) > window else np.zeros(1)
        out.append({"state": name, "start": float(v[0]), "end": float(v[-1]), "min": float(np.min(v)),
                    "max": float(np.max(v)), "mean_rate": float((v[-1] - v[0]) / span),
                    "max_rate": float(np.max(np.abs(rates)))})
    return out


def write_result(result: SimulationResult, directory: str | Path) -> list[Path]:
    """Write NAME.csv, NAME.json and NAME.png of a result into `directory`.

    Example:
        >>> import tempfile
        >>> from synth import load_model
        >>> r = run_scenario(load_model("examples/hydraulic_cylinder.yaml"), "bell")
        >>> [p.name for p in write_result(r, tempfile.mkdtemp())]
        ['bell.csv', 'bell.json', 'bell.png']
    """
    from synth.sim.plotting import plot_result
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    name = result.scenario.name
    m = result.law.model
    from synth.model.quantities import QuantityUnits
    q = QuantityUnits(m)

    def col(name: str, unit: str) -> str:     # a column and its unit: "x2 [m/s]"
        return f"{name} [{unit}]" if unit else name
    readings = getattr(result, "readings", None)
    # on sensors the law is fed the estimator's disturbances, not the plant's: named `<d>_fed` there
    fed = "_fed" if readings is not None else ""
    columns = ([col("t", str(q.time) if q.checked else "")] + [col(s.name, q.of(s.name)) for s in m.states]
               + [col(f"{o.name}_ref", q.of(o.name)) for o in m.outputs]
               + [col(u.name, q.of(u.name)) for u in m.inputs]
               + [col(f"{s.sym}{fed}", q.derivative(s.signal, s.order)) for s in result.law.disturbances]
               + [col(f"e_{o.name}", q.of(o.name)) for o in m.outputs] + ["status"])
    parts = [result.t[:, None], result.x, result.y_ref, result.u, result.dist, result.y_ref - result.y]
    estimates = getattr(result, "estimates", None) or {}
    if estimates:   # a scenario on sensors: each estimate beside the true values above
        columns[-1:-1] = [col(f"{name}_est", q.derivative(*q.z(None, name))) for name in estimates]
        parts += [np.stack([e for e, _ in estimates.values()], axis=1)]
    if readings is not None:   # the sensors' readings as the firmware got them: a record `synth identify` reads
        units = {mm.name: mm.unit for mm in m.measurements}
        columns[-1:-1] = [col(name, units.get(name, "")) for name in result.reading_names]
        parts += [readings]
    table = np.hstack(parts + [result.status[:, None]])
    csv = directory / f"{name}.csv"
    with csv.open("w", encoding="utf-8", newline="\n") as fh:
        fh.write(",".join(columns) + "\n")
        for row in table:
            fh.write(",".join(f"{v:.10g}" for v in row[:-1]) + f",{int(row[-1])}\n")
    js = directory / f"{name}.json"
    js.write_text(json.dumps(result.metrics, indent=2) + "\n", encoding="utf-8")
    png = directory / f"{name}.png"
    plot_result(result, png)
    return [csv, js, png]


def run_scenarios(model: Model, which: str, directory: str | Path, plant: Model | None = None,
                  law: ControlLaw | None = None, firmware: str = "double") -> list[SimulationResult]:
    """Run one scenario (or 'all') and write its files; returns the results.  `law` is the controller
    (default: the model's own law; `synth simulate` passes the one a build ships); `firmware` as
    for run_scenario.

    Example:
        >>> import tempfile
        >>> from synth import load_model
        >>> results = run_scenarios(load_model("examples/hydraulic_cylinder.yaml"), "all", tempfile.mkdtemp())
        >>> [r.scenario.name for r in results]
        ['bell', 'damped', 'damped_physical', 'bell_estimated', 'bell_measured', 'damped_measured', 'bell_no_force_sensor']
    """
    if not model.scenarios:
        raise ScenarioError("the model has no 'scenarios' section", file=model.source, line=1, key="scenarios")
    names = [s.name for s in model.scenarios] if which == "all" else [which]
    law = law or derive_law(analyze(model))
    results = []
    for name in names:
        result = run_scenario(model, name, law, plant=plant, firmware=firmware)
        write_result(result, directory)
        results.append(result)
    return results


def check_results(results: list[SimulationResult], directory: str | Path) -> None:
    """Raise a located error if a scenario fell back in more than FALLBACK_LIMIT of its samples."""
    for r in results:
        m = r.metrics
        if m["fallback_fraction"] > FALLBACK_LIMIT:
            why = ", ".join(f"{k} {v}" for k, v in m["status_counts"].items() if k in FALLBACK_REASONS and v)
            model = r.law.model
            raise ScenarioError(f"the law fell back to the safe input in {100 * m['fallback_fraction']:.0f}% "
                                f"of the samples ({why}); see {Path(directory) / r.scenario.name}.png",
                                **model.where(f"scenarios.{r.scenario.name}"))


__all__ = ["SimulationResult", "run_scenario", "run_scenarios", "write_result", "T_SYM"]
