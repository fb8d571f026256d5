"""Fault injection for `<name>_step`: seeded sequences of sensor, setpoint and tuning faults, the plant
integrated beside the firmware, the contract checked after every call, the recovery timed.

Everything runs in C: the generated firmware (double or float), the simulation plant of `synth
simulate` (double, its RK4 and substeps) and a harness generated here that, per sequence, starts at a
random sample of a scenario's nominal run (the plant's state there, the firmware's `_init` on its
measurements), lets the firmware settle, injects one fault event and runs on.  After every call it
checks the contract: u finite and inside its limits, only the declared status bits, every member of
the state finite; every sixteenth sequence also runs a second instance and checks that the two stay
bit-identical.  After the event it finds the recovery: the first sample from which the output's
estimate stays within twice the nominal run's largest tracking error and the tracking error within
the model's tracking accuracy (that, or the largest error over the declared plants), both to the
end; a sequence that has not recovered 1 s after the event is a lock-up.

Event classes (EVENTS): one sensor NaN or +-Inf (1-20 samples), a huge finite value or a raw bit
pattern (1-5), a denormal (1-20), stuck at its last value (20-400), offset by 5-50 % of its scale
(7-400), a spike of 10-100 % of its scale (1), a dropout (20-400), every sensor out (20 samples to
2 s), a noise burst of 100x its noise (50), a NaN, Inf or huge setpoint (1-50), wild tuning
(a time constant of 4000 s, a noise of 1e30, a negative gate, a NaN overlap or prefilter coefficient,
an unstable prefilter) through `_params_update` (1-50, then the defaults again), readings of zero
(20-400), and multi-fault bursts (2 to MULTI_FAULTS sensor faults of those classes, each on a random
sensor, starting within MULTI_SPREAD samples of the first).  Beyond the recovery, every burst has
the machine's criterion: the tracking error from RECOVERY_S after the readings are clean to the end
(`late_over`: more than TRACK_LIMIT).  `scripted` runs one given fault.
"""
from __future__ import annotations

import ctypes
import math
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from synth.emit.c.code import STATUS, Interface, emit_c, params_struct
from synth.emit.c.estimator import state_layout, step_status
from synth.emit.c.printer import c_name
from synth.emit.plant.code import emit_plant
from synth.sim.sampled_loop import declared_plants
from synth.sim.simulate import ScenarioRunner, lag_gains

EVENTS = ("nan", "inf", "huge", "bits", "denormal", "stuck", "offset", "spike", "dropout", "all_out",
          "noise_burst", "setpoint", "tuning", "zero", "multi", "none")
SETTLE_S = 0.5          # before the event
AFTER_S = 1.5           # after it: recovery within RECOVERY_S, then held to the end
RECOVERY_S = 1.0
CALIBRATION = 32        # clean sequences per plant that set the tolerances
CALIBRATION_SEED = 7919
NRES = 14               # result columns per sequence (see run_sequences)
#: the tracking criterion of a burst: back within this [m, the output's unit] RECOVERY_S after the
#: readings are clean, and held to the end
TRACK_LIMIT = 5e-3
#: a multi-fault burst: up to this many faults, each starting within MULTI_SPREAD samples of the first
MULTI_FAULTS = 4
MULTI_SPREAD = 200

HARNESS = r"""
#include <math.h>
#include <stdint.h>
#include <string.h>
#include "{name}.h"

int {plant}_plant_advance(const double *p, const double *x_in, double *x, const double *command,
                          const double *lag, double *a, const double *dgrid, int n, double h, double *lo,
                          double *hi);

typedef {name}_real_t real_t;
{guards}

static void plant_meas(const double *p, const double *synth__x, const double *synth__d, double *synth__m)
{{
    (void)p;
    (void)synth__x;
    (void)synth__d;
{meas_body}
}}

static void est_output(const double *p, const double *synth__x, double *synth__y)
{{
    (void)p;
{out_body}
}}

static uint64_t next_u64(uint64_t *s)
{{
    uint64_t x = *s;
    x ^= x >> 12; x ^= x << 25; x ^= x >> 27;
    *s = x;
    return x * 2685821657736338717ULL;
}}

static double uniform(uint64_t *s) {{ return (double)(next_u64(s) >> 11) * (1.0 / 9007199254740992.0); }}

static double normal(uint64_t *s)
{{
    double a = uniform(s), b = uniform(s);
    if (a < 1e-300) a = 1e-300;
    return sqrt(-2.0 * log(a)) * cos(6.283185307179586 * b);
}}

static const int ref_col[{NY}] = {{ {ref_cols} }};   /* the law's reference of each output in s.ref */

static int between(uint64_t *s, int lo, int hi) {{ return lo + (int)(uniform(s) * (double)(hi - lo + 1)); }}

static int finite_state(const {name}_state_t *st)
{{
    const real_t *v = (const real_t *)st;
    size_t i;
    for (i = 0; i < sizeof(*st) / sizeof(real_t); ++i) {{
        if (!(v[i] - v[i] == 0)) return 0;
    }}
    return 1;
}}

static int inside_limits(const real_t u[])
{{
    (void)u;
{limit_checks}
    return 1;
}}

/* one fault of class e on reading v (k the sample, b its slot: its held value, offset, sign) */
static double faulted(int e, double v, double held, double offset, double scale, double sign, double value,
                      uint64_t *rng)
{{
    uint64_t bits;
    double raw;
    switch (e) {{
    case 0: case 8: case 9: return NAN;
    case 1: return sign * INFINITY;
    case 2: return sign * {huge};
    case 3: bits = next_u64(rng); memcpy(&raw, &bits, sizeof raw); return raw;
    case 4: return sign * 1e-310;
    case 5: return held;
    case 6: case 7: return v + offset * scale;
    case 13: return value;
    default: return v;
    }}
}}

/* a fault's duration [samples] by its class (offset and sign drawn where it has them) */
static int duration_of(int e, uint64_t *rng, double h, int substeps, double *offset, double sign)
{{
    switch (e) {{
    case 0: case 1: return between(rng, 1, 20);            /* nan, inf */
    case 2: case 3: return between(rng, 1, 5);             /* huge, bits */
    case 4: return between(rng, 1, 20);                    /* denormal */
    case 5: return between(rng, 20, 400);                  /* stuck */
    case 6: {{ const int d = between(rng, 7, 400); *offset = sign * (0.05 + 0.45 * uniform(rng)); return d; }}
    case 7: *offset = sign * (0.1 + 0.9 * uniform(rng)); return 1;                        /* spike */
    case 8: return between(rng, 20, 400);                  /* dropout */
    case 9: return between(rng, 20, (int)(2.0 / (h * substeps)));    /* all out */
    case 10: return 50;                                    /* noise burst */
    case 11: case 12: return between(rng, 1, 50);          /* setpoint, tuning */
    case 13: return between(rng, 20, 400);                 /* zero */
    default: return 1;                                     /* none: the control class */
    }}
}}

/* results[NRES] per sequence: event, duration, violations, estimate recovered (1/0), its recovery samples,
   twin mismatch, ESTIMATOR samples after the event, tracking recovered (1/0), its recovery samples,
   the sensor (of single-sensor events), the largest estimate and tracking errors from the event on, the
   largest tracking error from {recovery} s after the readings are clean to the end.
   script (or NULL): start, first faulted sample, duration, sensor, event class, value (of "zero") */
void run_sequences(const double *pp, const {name}_params_t *defaults, const double *xs, const double *steps_ref,
                   const double *dgrid, int n_total, int substeps, double h, const double *noise,
                   const double *scale, double tol_est, double tol_track,
                   uint64_t seed, int first, int count, int only_event, int seq_len, double *results,
                   double *trace, const double *script)
{{
    const int nd_stride = 2 * substeps + 1;
    int q;
    for (q = first; q < first + count; ++q) {{
        uint64_t rng = seed * 0x9E3779B97F4A7C15ULL + (uint64_t)q * 0xD1B54A32D192ED03ULL + 1;
        int event = only_event >= 0 ? only_event : (int)(next_u64(&rng) % {n_events});
        int sensor = (int)(next_u64(&rng) % {NAME}_NM);
        int duration = 1;
        int start = between(&rng, 0, n_total - seq_len - 1);
        int k0 = {settle} + between(&rng, 0, {settle} / 2);
        int k1, k, i, b, violations = 0, mismatch = 0, last_bad_est = -1, last_bad_track = -1, estimator_after = 0;
        int nsub = 1, sub_event[{multi}], sub_sensor[{multi}], sub_k0[{multi}], sub_k1[{multi}];
        double max_est = 0.0, max_track = 0.0, late_track = 0.0, value = 0.0;
        int back = -1;     /* samples from clean readings until every faulted sensor is used again */
        int twin = (q % 16) == 0;
        double x[{NX}], xn[{NX}], lo[{NX}], hi[{NX}], m_true[{NM}], held[{multi}][{NM}], sub_offset[{multi}];
        /* the inputs' declared lags: their gains follow the plant's parameters in pp, their outputs
         * start closed (the settling samples before the first fault absorb it) */
        const double *lag = pp + {NPP};
        double lag_out[{NU}] = {{0.0}};
        double offset = 0.0, sign = (next_u64(&rng) & 1) ? 1.0 : -1.0;
        {name}_params_t p = *defaults;
        {name}_state_t s, s2;
        real_t meas[{NM}], ref[{NREF}], u[{NU}], u2[{NU}];
        if (event == 14) {{
            /* multi: 2 to {multi} faults of the sensor classes, each on its own random sensor */
            static const int classes[] = {{0, 2, 3, 4, 5, 6, 7, 8, 13}};
            nsub = between(&rng, 2, {multi});
            for (b = 0; b < nsub; ++b) {{
                sub_event[b] = classes[between(&rng, 0, (int)(sizeof classes / sizeof classes[0]) - 1)];
                sub_sensor[b] = (int)(next_u64(&rng) % {NAME}_NM);
                sub_offset[b] = 0.0;
                sub_k0[b] = k0 + (b == 0 ? 0 : between(&rng, 0, {spread}));
                sub_k1[b] = sub_k0[b] + duration_of(sub_event[b], &rng, h, substeps, &sub_offset[b], sign);
            }}
        }} else {{
            duration = duration_of(event, &rng, h, substeps, &offset, sign);
            if (script) {{
                start = (int)script[0]; k0 = (int)script[1]; duration = (int)script[2];
                sensor = (int)script[3]; event = (int)script[4]; value = script[5];
            }}
            sub_event[0] = event; sub_sensor[0] = sensor; sub_offset[0] = offset;
            sub_k0[0] = k0; sub_k1[0] = k0 + duration;
        }}
        k1 = k0;
        for (b = 0; b < nsub; ++b) {{
            if (sub_k1[b] > k1) k1 = sub_k1[b];
        }}
        duration = k1 - k0;
        for (i = 0; i < {NX}; ++i) x[i] = xs[(size_t)start * {NX} + (size_t)i];
        for (k = 0; k < seq_len; ++k) {{
            const int g = start + k;
            const double *dg = dgrid + (size_t)g * (size_t)nd_stride * {ND};
            int status, status2 = 0, j;
            const int active = k >= k0 && k < k1;
            plant_meas(pp, x, dg, m_true);
            for (i = 0; i < {NM}; ++i) {{
                double v = m_true[i] + noise[i] * normal(&rng) * (event == 10 && active ? 100.0 : 1.0);
                for (b = 0; b < nsub; ++b) {{
                    if (k == sub_k0[b]) held[b][i] = v;
                    if (k >= sub_k0[b] && k < sub_k1[b] && (i == sub_sensor[b] || sub_event[b] == 9))
                        v = faulted(sub_event[b], v, held[b][i], sub_offset[b], scale[i], sign, value, &rng);
                }}
                meas[i] = (real_t)v;
            }}
            for (i = 0; i < {NREF}; ++i) {{
                ref[i] = (real_t)steps_ref[(size_t)g * {NREF} + (size_t)i];
                if (event == 11 && active) ref[i] = (real_t)(k % 3 == 0 ? NAN : k % 3 == 1 ? sign * INFINITY : sign * {huge});
            }}
            if (event == 12) {{
                if (k == k0) {{
{wild}
                    (void){name}_params_update(&p);
                }}
                if (k == k1) {{
                    p = *defaults;
                }}
            }}
            if (k == 0) {{
                (void){name}_init(&s, &p, meas);
                if (twin) (void){name}_init(&s2, &p, meas);
            }}
            status = {name}_step(&p, &s, meas, ref, u);
            if (twin) {{
                status2 = {name}_step(&p, &s2, meas, ref, u2);
                if (status2 != status || memcmp(&s, &s2, sizeof s) != 0 || memcmp(u, u2, sizeof u) != 0) mismatch = 1;
            }}
            for (j = 0; j < {NU}; ++j) {{
                if (!(u[j] - u[j] == 0)) violations++;
            }}
            if (!inside_limits(u)) violations++;
            if (status & ~{allowed}) violations++;
            if (!finite_state(&s)) violations++;
            if (!(p.valid == 1) && (status & ({NAME}_STATUS_FALLBACK | {NAME}_STATUS_DOMAIN)) !=
                ({NAME}_STATUS_FALLBACK | {NAME}_STATUS_DOMAIN)) violations++;   /* unsafe tuning: the fallback */
            if (k >= k1 && (status & {NAME}_STATUS_ESTIMATOR)) estimator_after++;
            if (k >= k1 && back < 0) {{
                /* back in: neither missing nor rejected (fused, or reset to) */
                int in = 1;
                for (b = 0; b < nsub; ++b) {{
                    for (i = 0; i < {NM}; ++i) {{
                        if ((i == sub_sensor[b] || sub_event[b] == 9) && !(s.missing[i] == 0 && s.rejected[i] == 0)) in = 0;
                    }}
                }}
                if (in) back = k - k1;
            }}
            {{
                double xe[{NX}], ye[{NY}], yt[{NY}], worst_est = 0.0, worst_track = 0.0;
                for (i = 0; i < {NX}; ++i) xe[i] = (double)s.x[i];
                est_output(pp, xe, ye);
                est_output(pp, x, yt);
                for (i = 0; i < {NY}; ++i) {{
                    const double de = fabs(ye[i] - yt[i]);
                    const double dt = fabs((double)s.ref[ref_col[i]] - yt[i]);
                    if (!(de <= worst_est)) worst_est = de;
                    if (!(dt <= worst_track)) worst_track = dt;
                }}
                if (k >= k0 && !(worst_est <= max_est)) max_est = worst_est;
                if (k >= k0 && !(worst_track <= max_track)) max_track = worst_track;
                if (k >= k0 && !(worst_est <= tol_est)) last_bad_est = k;
                if (k >= k0 && !(worst_track <= tol_track)) last_bad_track = k;
                if (k >= k1 + (int)({recovery} / (h * substeps)) && !(worst_track <= late_track)) late_track = worst_track;
                if (trace) {{
                    double *row = trace + (size_t)k * {TRACE};
                    row[0] = worst_est;
                    row[1] = worst_track;
                    row[2] = status;
                    row[3] = active;
                    for (i = 0; i < {NX}; ++i) row[4 + i] = x[i];
                    for (i = 0; i < {NS}; ++i) row[4 + {NX} + {NM} + i] = (double)((const real_t *)&s)[i];
                    for (i = 0; i < {NM}; ++i) row[4 + {NX} + i] = (double)meas[i];
                }}
            }}
            {{
                double ud[{NU}];
                for (j = 0; j < {NU}; ++j) ud[j] = (double)u[j];
                if ({plant}_plant_advance(pp, x, xn, ud, lag, lag_out, dg, substeps, h, lo, hi)) {{
                    violations++;
                    break;
                }}
                for (i = 0; i < {NX}; ++i) x[i] = xn[i];
            }}
        }}
        {{
            double *res = results + (size_t)(q - first) * {NRES};
            const int window = (int)({recovery} / (h * substeps));
            res[0] = event;
            res[1] = duration;
            res[2] = violations;
            res[3] = last_bad_est < k1 + window ? 1.0 : 0.0;
            res[4] = last_bad_est < k1 ? 0.0 : (double)(last_bad_est + 1 - k1);
            res[5] = mismatch;
            res[6] = estimator_after;
            res[7] = last_bad_track < k1 + window ? 1.0 : 0.0;
            res[8] = last_bad_track < k1 ? 0.0 : (double)(last_bad_track + 1 - k1);
            res[9] = sensor;
            res[10] = max_est;
            res[11] = max_track;
            res[12] = late_track;
            res[13] = back;
        }}
    }}
}}
"""


@dataclass
class FaultResults:
    """One row per sequence: event class, its duration [samples], contract violations, estimate
    recovered (1/0), its recovery [samples], twin mismatch, ESTIMATOR samples after the event,
    tracking recovered (1/0), its recovery [samples], the faulted sensor, the largest estimate and
    tracking errors from the event on, the largest tracking error from RECOVERY_S after the readings
    are clean to the end."""
    table: np.ndarray
    sample_time: float

    def per_event(self) -> dict:
        """Per event class: sequences, violations, lock-ups (the estimate not back within 1 s),
        twin mismatches, estimate recovery p99/max [s], tracking slow (not back within 1 s) and
        tracking recovery p99/max [s], bursts after which the loop is more than TRACK_LIMIT off from
        RECOVERY_S after clean readings on (late_over) and the largest such error [m]."""
        out = {}
        for k, name in enumerate(EVENTS):
            rows = self.table[self.table[:, 0] == k]
            if not len(rows):
                continue
            est, track = rows[:, 4] * self.sample_time, rows[:, 8] * self.sample_time
            out[name] = {"sequences": int(len(rows)), "violations": int(rows[:, 2].sum()),
                         "lockups": int((rows[:, 3] == 0).sum()), "mismatches": int(rows[:, 5].sum()),
                         "estimate_p99_s": float(np.quantile(est, 0.99)), "estimate_max_s": float(est.max()),
                         "tracking_slow": int((rows[:, 7] == 0).sum()),
                         "tracking_p99_s": float(np.quantile(track, 0.99)), "tracking_max_s": float(track.max()),
                         "late_over": int((rows[:, 12] > TRACK_LIMIT).sum()), "late_max_m": float(rows[:, 12].max()),
                         **_back_in(rows[:, 13], self.sample_time)}
        return out


def _back_in(samples: np.ndarray, period: float) -> dict:
    """How fast the faulted sensors are used again once their readings are clean: p99 and max [s] over
    the sequences where they were, and in how many they were not by the sequence's end."""
    back = samples[samples >= 0] * period
    return {"back_p99_s": float(np.quantile(back, 0.99)) if back.size else math.nan,
            "back_max_s": float(back.max()) if back.size else math.nan, "never_back": int((samples < 0).sum())}


class FaultHarness:
    """The firmware of a model's scenario (double or float), its plant and the harness, compiled."""

    def __init__(self, model, scenario: str, real: str, directory: Path, law=None, cc: str = "gcc",
                 flags=("-O2",), calibrate: bool = True):
        directory.mkdir(parents=True, exist_ok=True)
        runner = ScenarioRunner(model, scenario, law)
        self.runner, law = runner, runner.law
        nominal = runner.run()
        m = law.model
        design = runner.sensors.design
        name = m.name
        for rel, text in emit_c(law, real).items():
            (directory / rel).write_text(text)
        (directory / "plant.c").write_text(emit_plant(runner.plant, runner.scenario.plant.limits))
        iface = Interface.of(law)
        plant = runner.plant
        # the plant's measurements (model expressions on the plant's state, disturbances, parameters)
        loads = [(s.sym, f"synth__x[{i}]") for i, s in enumerate(plant.states)]
        loads += [(d.sym, f"synth__d[{i}]") for i, d in enumerate(plant.disturbances)]
        loads += [(p.sym, f"p[{i}]") for i, p in enumerate(plant.parameters)]
        meas_body = _plain_body(loads, [(f"synth__m[{i}]", e) for i, e in enumerate(design.meas_exprs)])
        out_loads = [(s.sym, f"synth__x[{i}]") for i, s in enumerate(m.states)]
        out_loads += [(p.sym, f"p[{i}]") for i, p in enumerate(plant.parameters)]
        from synth.model.model import inline_definitions
        inline = inline_definitions(m.definitions)
        out_body = _plain_body(out_loads, [(f"synth__y[{i}]", o.expr.xreplace(inline)) for i, o in enumerate(m.outputs)])
        NAME = name.upper()
        checks = []
        for j, (uname, lo, hi) in enumerate(iface.inputs):
            if lo is not None:
                checks.append(f"    if (!(u[{j}] >= {NAME}_MIN_{uname})) return 0;")
            if hi is not None:
                checks.append(f"    if (!(u[{j}] <= {NAME}_MAX_{uname})) return 0;")
        allowed = 0
        for _, bit, _ in STATUS + step_status(design):
            allowed |= bit
        fields = [f[0] for f in iface.params]
        # one wild tuning per sequence, drawn from these (each the kind the issue met)
        wild = []
        first = design.measurements[0].name
        for field, value in (("T_s", "4000.0"), ("T_s", "1e-30"), (design.process_noise[0][0] if design.process_noise
                             else "", "1e30"), (f"gate_{first}", "-1.0"), (f"gate_{first}", "0.0"),
                             (f"r_{first}", "1e-30"), (f"t_reset_{first}", "NAN"), ("t_hold_parameters", "1e30")):
            if field in fields:
                wild.append(f"p.{c_name(field)} = ({name}_real_t){value};")
        for _, f, _, bf, _ in design.overlaps:
            wild += [f"p.{c_name(f)} = ({name}_real_t)NAN;", f"p.{c_name(bf)} = ({name}_real_t)-1.0;"]
        # the nominal of an estimated parameter (where its estimate starts): infinite, out of its range
        for pname, _, lo, hi in design.parameters_estimated:
            wild += [f"p.{c_name(pname)} = ({name}_real_t)INFINITY;",
                     f"p.{c_name(pname)} = ({name}_real_t){hi + (hi - lo)!r};"]
        for rf in design.reference_filters:
            wild += [f"p.{c_name(rf.coefficients[0][0])} = ({name}_real_t)-10.0;",
                     f"p.{c_name(rf.corner)} = ({name}_real_t)1e30;"]
        wild_cases = "\n".join(f"                    case {k}: {w} break;" for k, w in enumerate(wild))
        wild = (f"                    switch (between(&rng, 0, {len(wild) - 1})) {{\n{wild_cases}\n"
                "                    default: break;\n                    }") if wild else "                    (void)0;"
        self.period = runner.scenario.sample_time
        steps = int(round((SETTLE_S * 1.5 + AFTER_S) / self.period))
        self.seq_len = steps + int(round(2.0 / self.period)) + 10
        from synth.emit.c.code import guard_source
        from synth.emit.c.printer import used_guards
        guards = guard_source("double", "double", used_guards(meas_body + "\n" + out_body))
        n_state = sum(size for _, size, _ in state_layout(design))
        text = HARNESS.format(
            guards=guards,
            name=name, NAME=NAME, plant=plant.name, meas_body=meas_body, out_body=out_body,
            limit_checks="\n".join(checks), NX=len(plant.states), NPP=max(len(plant.parameters), 1), NM=len(design.measurements),
            NREF=runner.sensors.step_reference(runner.ref, runner.times).shape[1], NU=len(m.inputs),
            NY=len(m.outputs), NS=n_state, TRACE=4 + len(plant.states) + len(design.measurements) + n_state, ND=max(len(plant.disturbances), 1), n_events=len(EVENTS), NRES=NRES,
            ref_cols=", ".join(str(next(k for k, sg in enumerate(law.references) if sg.signal == o.name and sg.order == 0)) for o in m.outputs),
            settle=int(round(SETTLE_S / self.period)), huge="1e300" if real == "double" else "1e30",
            allowed=allowed, wild=wild, recovery=repr(RECOVERY_S), multi=MULTI_FAULTS, spread=MULTI_SPREAD)
        (directory / "harness.c").write_text(text)
        lib = directory / f"libfault_{real}.so"
        proc = subprocess.run([cc, "-std=c99", *flags, "-shared", "-fPIC", str(directory / f"{name}.c"),
                               str(directory / "plant.c"), str(directory / "harness.c"), "-o", str(lib), "-lm"],
                              capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(proc.stderr[:4000])
        self.dll = ctypes.CDLL(str(lib))
        dtype = np.float64 if real == "double" else np.float32
        self.defaults = params_struct(self.dll, law, runner.field_values, dtype)
        if any(u.delay is not None for u in m.inputs):
            raise NotImplementedError("the fault harness's plant has no command delay (inputs: delay)")
        self.plant_vector = lambda changes: np.concatenate([
            np.array([dict(runner.plant_values, **changes).get(p.name) for p in plant.parameters] or [0.0]),
            lag_gains(m, dict(runner.lags, **{k: v for k, v in changes.items() if k in runner.lags}),
                      runner.scenario.sample_time / runner.substeps)])
        self.pp = self.plant_vector({})
        # the nominal run's plant states: each sequence starts at one of them
        self.xs = np.ascontiguousarray(nominal.plant_x)
        self.step_ref = np.ascontiguousarray(runner.sensors.step_reference(runner.ref, runner.times), dtype=float)
        self.dgrid = np.ascontiguousarray(runner.dgrid)
        self.noise = np.array([se.noise if se else (mm.noise or 0.0) for se, mm in
                               zip(runner.sensors.specs, design.measurements)])
        # a sensor's scale: the size of its signal along the nominal run (offsets and spikes are fractions)
        meas = np.array([runner.sensors._fn(list(x), list(d)) for x, d in zip(nominal.plant_x, self.dgrid[:, 0])])
        self.scale = np.maximum(np.max(np.abs(meas), axis=0), 1e-9)
        self.n_total = len(self.xs) - 1
        if self.n_total <= self.seq_len + 1:
            raise ValueError(f"scenario {scenario} is too short for sequences of {self.seq_len} samples")
        fn = self.dll.run_sequences
        vp = ctypes.c_void_p
        fn.argtypes = [vp, vp, vp, vp, vp, ctypes.c_int, ctypes.c_int, ctypes.c_double, vp, vp, ctypes.c_double,
                       ctypes.c_double, ctypes.c_uint64, ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_int,
                       vp, vp, vp]
        self._fn = fn
        self.trace_width = 4 + len(plant.states) + len(design.measurements) + n_state
        # back "within the model's tracking accuracy", measured on clean sequences (no event) of this
        # harness from the same starts: the output's estimate within twice the largest tracking error
        # there (against the reference the law gets); the tracking error within that, or within the
        # largest on a declared plant (after a fault the estimated parameters may sit anywhere in
        # their declared ranges, where the law is as good as on those plants)
        self.tol_est = self.tol_track = math.inf
        if not calibrate:       # scripted sequences judge by their own criteria
            return
        clean = self.run(CALIBRATION, seed=CALIBRATION_SEED, event="none").table
        self.tol_est = track = float(2 * max(clean[:, 11].max(), 1e-12))
        nominal_pp = self.pp.copy()
        for _, changes in declared_plants(m)[1:]:
            self.pp = self.plant_vector(changes)
            track = max(track, float(self.run(CALIBRATION, seed=CALIBRATION_SEED, event="none").table[:, 11].max()))
        self.pp = nominal_pp
        self.tol_track = track


    def run(self, count: int, seed: int = 0, event: str | None = None, first: int = 0) -> FaultResults:
        """Sequences first .. first+count-1 of `seed` (each one's faults depend on seed and index only)."""
        out = np.zeros((count, NRES))
        self._call(seed, first, count, event, out, None)
        return FaultResults(out, self.period)

    def trace(self, seed: int, index: int, event: str | None = None) -> tuple[np.ndarray, np.ndarray]:
        """One sequence, sample by sample: (its result row, rows of [estimate error, tracking error,
        status, event active, plant state..., the readings passed..., the step's state struct...])."""
        out = np.zeros((1, NRES))
        rows = np.zeros((self.seq_len, self.trace_width))
        self._call(seed, index, 1, event, out, rows)
        return out[0], rows

    def scripted(self, start: int, k0: int, duration: int, sensor: int, event: str, value: float = 0.0):
        """One sequence of a given fault (no random draw decides it): from the nominal run's sample
        `start`, `event` on `sensor` over samples k0 .. k0+duration-1 ("zero": the reading `value`).
        Returns (its result row, its trace as `trace`)."""
        out = np.zeros((1, NRES))
        rows = np.zeros((self.seq_len, self.trace_width))
        script = np.array([start, k0, duration, sensor, EVENTS.index(event), value], dtype=float)
        self._call(0, 0, 1, None, out, rows, script)
        return out[0], rows

    def _call(self, seed, first, count, event, out, trace, script=None):
        h = self.period / self.runner.substeps
        self._fn(self.pp.ctypes.data, self.defaults.ctypes.data, self.xs.ctypes.data, self.step_ref.ctypes.data,
                 self.dgrid.ctypes.data, self.n_total, self.runner.substeps, h, self.noise.ctypes.data,
                 self.scale.ctypes.data, self.tol_est, self.tol_track, seed, first, count,
                 -1 if event is None else EVENTS.index(event), self.seq_len, out.ctypes.data,
                 None if trace is None else trace.ctypes.data, None if script is None else script.ctypes.data)


def _plain_body(loads, outputs) -> str:
    """C statements (double) computing outputs from loads; every symbol is a load."""
    from synth.emit.c.printer import CPrinter
    from synth.emit.c.statements import Scope
    printer = CPrinter({sym: src for sym, src in loads}, "double")
    scope = Scope(printer, "double", indent=1)
    scope.assign(list(outputs), [False] * len(outputs))
    return "\n".join(scope.lines)
