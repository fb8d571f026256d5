"""`synth tune`: poles of each output's error ODE optimized against closed-loop runs.

The poles of an output with relative degree r are parametrized as in the
paper: one real pole -a per odd order and complex pairs -b (cos t +- j sin t)
(for r = 3: -a and -b e^(+-jt)), with a, b > 0 and 0 < t < pi/2 kept by
optimizing log a, log b and a logistic angle.  The coefficients follow from
the poles and are fields of the params struct, so no candidate recompiles
anything: each cost evaluation is a few ScenarioRunner runs.

The cost of a candidate is the worst case over the scenarios and the plant
variations (the nominal plant and each variation given) of

    max_y max|e_y| / scale_y + 10 * saturated_fraction + 100 * fallback_fraction
    + 100 * (state violations > 0) + 1000 * diverged,

with scale_y the nominal design's max|e_y|, and a candidate whose sampled error
loop (at the controller's sample time) is not stable costs 1e6.  Nelder-Mead
(scipy.optimize) from the model's own poles.

The pole family and its coordinates live in `synth.design.poles`.
"""
from __future__ import annotations

import numpy as np

from synth.design.poles import decode_poles, encode_poles, gain_fields, pole_parameters, poles_of
from synth.errors import ScenarioError


def tune(model, scenarios: list[str], variations: list[dict] | None = None, max_runs: int = 300):
    """Tuned poles per output and a report: (poles dict, {"cost": ..., "nominal_cost": ..., ...})."""
    from scipy.optimize import minimize
    from synth.sim.simulate import ScenarioRunner
    from synth.symbolic.analysis import analyze
    from synth.symbolic.gains import coefficients_from_poles, sampled_loop_stable
    from synth.symbolic.law import derive_law, gain_symbol, step_gain_symbol
    if model.controller is None or model.controller.poles is None:
        raise ScenarioError("tune needs a controller with poles", **model.where("controller"))
    law = derive_law(analyze(model))
    runners = [ScenarioRunner(model, name, law) for name in scenarios]
    plants = [{}] + list(variations or [])
    outputs = [(o.name, o.relative_degree) for o in law.analysis.outputs]
    start_poles = {name: model.controller.poles[name] for name, _ in outputs}
    gain_symbol_of = gain_symbol
    if law.schedule_gains and any(r.scenario.sensors for r in runners):
        raise ScenarioError("the model schedules the gains of <name>_step (controller.schedule): tune tunes one set "
                            "of poles, `synth design` the schedule's corners; tune the full-state scenarios, or run "
                            "synth design", **model.where("controller.schedule"))
    if law.step_gains:     # the model gives step_poles: the gains of the configuration the scenarios run
        measured = {bool(r.scenario.sensors) for r in runners}
        if len(measured) > 1:
            raise ScenarioError("the model gives step_poles, so the full state and the measurements run their own "
                                "gains: tune scenarios of one kind at a time", **model.where("controller.step_poles"))
        if measured == {True}:
            start_poles = {name: model.controller.step_poles[name] for name, _ in outputs}
            gain_symbol_of = step_gain_symbol
    sample_time = model.controller.sample_time

    def gains(values_per_output) -> dict | None:
        """The params fields of these poles (`design.poles.gain_fields`, as the design gives a law its
        poles); None where a sampled error loop would be unstable."""
        poles = {name: poles_of(values, r) for (name, r), values in zip(outputs, values_per_output)}
        if sample_time and not all(sampled_loop_stable(coefficients_from_poles(p), sample_time)
                                   for p in poles.values()):
            return None
        return gain_fields(poles, gain_symbol_of)

    def evaluate(fields, scale=None):
        worst, detail = 0.0, None
        for runner in runners:
            for plant in plants:
                m = runner.run(controller=fields, plant=plant).metrics
                errors = [m["max_abs_error"][o] / (scale[o] if scale else 1.0) for o, _ in outputs]
                cost = max(errors) + 10 * m["saturated_fraction"] + 100 * m["fallback_fraction"] + \
                    100 * (len(m["state_violations"]) > 0) + 1000 * m["diverged"]
                if not np.isfinite(cost):
                    cost = 1e6
                if cost >= worst:
                    worst, detail = cost, (runner.scenario.name, plant, m["max_abs_error"])
        return worst, detail

    start = [pole_parameters(start_poles[name]) for name, _ in outputs]
    sizes = [len(encode_poles(v, r)) for v, (_, r) in zip(start, outputs)]
    # scale: the nominal design's worst max|e| per output, so outputs weigh alike
    base_fields = gains(start) or {}
    scale = {}
    for o, _ in outputs:
        scale[o] = max(runner.run(controller=base_fields, plant=plant).metrics["max_abs_error"][o]
                       for runner in runners for plant in plants) or 1.0
    nominal_cost, nominal_detail = evaluate(base_fields, scale)

    def split(z):
        out, k = [], 0
        for size, (_, r) in zip(sizes, outputs):
            out.append(decode_poles(z[k:k + size], r))
            k += size
        return out

    def cost(z):
        fields = gains(split(z))
        return 1e6 if fields is None else evaluate(fields, scale)[0]

    z0 = np.concatenate([encode_poles(v, r) for v, (_, r) in zip(start, outputs)])
    evals = max(1, max_runs // max(1, len(runners) * len(plants)))
    result = minimize(cost, z0, method="Nelder-Mead", options={"maxfev": evals, "xatol": 1e-3, "fatol": 1e-4})
    best = split(result.x)
    tuned = {name: poles_of(values, r) for (name, r), values in zip(outputs, best)}
    final_cost, detail = evaluate(gains(best) or base_fields, scale)
    if final_cost > nominal_cost:    # never worse than the start
        tuned, final_cost, detail = {k: list(v) for k, v in start_poles.items()}, nominal_cost, nominal_detail
    return tuned, {"cost": final_cost, "nominal_cost": nominal_cost, "evaluations": int(result.nfev),
                   "worst_case": detail, "nominal_worst_case": nominal_detail, "scale": scale,
                   "section": "step_poles" if gain_symbol_of is step_gain_symbol else "poles"}


def controller_section(poles: dict, sample_time: float | None, section: str = "poles",
                       others: dict | None = None, schedule=None) -> str:
    """The tuned `controller:` section as model-file YAML (`section`: poles, or step_poles where the
    tuned scenarios run `<name>_step` and the model gives step_poles); `others` are the model's other
    sets of poles ({"step_poles": ...}) and `schedule` its controller.schedule, written as they are."""
    def text(p: complex) -> str:
        if abs(p.imag) < 1e-9:
            return f"{p.real:.6g}"
        return f'"{p.real:.6g}{p.imag:+.6g}j"'
    sets = dict(others or {}, **{section: poles})
    lines = ["controller:"]
    for key in ("poles", "step_poles"):
        if key in sets:
            lines.append(f"  {key}:")
            lines += [f"    {name}: [{', '.join(text(complex(p)) for p in values)}]" for name, values in sets[key].items()]
    if sample_time:
        lines.append(f"  sample_time: {sample_time:g}")
    if schedule is not None:
        lines += ["  schedule:", f"    over: [{', '.join(schedule.over)}]"]
        if schedule.step_poles is not None:
            lines.append("    step_poles:")
            for k, corner in enumerate(schedule.step_poles):
                at = ", ".join(f"{n}: {side}" for n, side in schedule.corner_at(k).items())
                lines += [f"      - {{at: {{{at}}}, " + ", ".join(
                    f"{name}: [{', '.join(text(complex(p)) for p in values)}]" for name, values in corner.items()) + "}"]
    return "\n".join(lines) + "\n"
