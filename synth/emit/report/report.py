"""Report emitter: ControlLaw -> report.md, for people: model, analysis, the law on every branch in
LaTeX, gains, the design, the proof and usage (the manifest, `emit.manifest`, is its data).

Example:
    >>> latex_name("F_d__1"), latex_name("y__ref3"), latex_name("dF_f__dx2")
    ('\\\\dot{F_{d}}', 'y_{\\\\mathrm{rt}}^{(3)}', '\\\\frac{\\\\partial F_{f}}{\\\\partial x_{2}}')
"""
from __future__ import annotations

import re

import sympy

from synth.emit.analysis.summary import analysis_data
from synth.symbolic.contract import STATUS
from synth.emit.manifest.contract import manifest_data
from synth.emit.templating import render
from synth.model.numbers import poles_line
from synth.model.quantities import QuantityUnits
from synth.symbolic.law import ControlLaw

_DOTS = {1: r"\dot", 2: r"\ddot", 3: r"\dddot"}


def latex_name(name: str) -> str:
    """LaTeX for a symbol name, including synth's generated ones."""
    if m := re.fullmatch(r"(.+)__ref(\d+)", name):
        k = int(m[2])
        base = latex_name(m[1]) + r"_{\mathrm{rt}}"
        return base if k == 0 else f"{base}^{{({k})}}"
    if m := re.fullmatch(r"d(.+)__d([^_]+(?:_[^_]+)*)", name):
        return rf"\frac{{\partial {latex_name(m[1])}}}{{\partial {latex_name(m[2])}}}"
    if m := re.fullmatch(r"(.+)__(\d+)", name):
        k = int(m[2])
        base = latex_name(m[1])
        return f"{_DOTS[k]}{{{base}}}" if k in _DOTS else f"{base}^{{({k})}}"
    if m := re.fullmatch(r"c(\d+)_(.+)", name):
        return f"c_{{{m[1]},{latex_name(m[2])}}}"
    return sympy.latex(sympy.Symbol(name))


def _latex(expr: sympy.Basic) -> str:
    names = {s: latex_name(str(s)) for s in expr.free_symbols}
    return sympy.latex(expr, symbol_names=names)


def _solution(block, br, model) -> list[tuple[str, str]]:
    names = [latex_name(model.inputs[j].name) for j in block.inputs]
    if len(names) == 1:
        return [(names[0], r"\frac{w_{0}}{A}")]
    return [(n, _latex(s)) for n, s in zip(names, br.solution)]


def emit_report(law: ControlLaw, real: str = "double", design: dict | None = None,
                proof: dict | None = None) -> dict[str, str]:
    """`{"report.md": ...}`: analysis and law in LaTeX, parameters, gains, usage.

    Example:
        >>> from synth import analyze, derive_law, load_model
        >>> law = derive_law(analyze(load_model("tests/models/pendulum.yaml")))
        >>> emit_report(law)["report.md"].splitlines()[0]
        '# pendulum: synthesized disturbance-attenuation controller'
    """
    m = law.model
    a = law.analysis
    outputs = []
    for o in a.outputs:
        outputs.append({"name": o.name, "derivatives": [_latex(e) for e in o.derivatives],
                        "r": o.relative_degree, "rd": o.disturbance_relative_degree,
                        "rho": o.difference_relative_degree})
    blocks = []
    for block in law.blocks:
        blocks.append({
            "outputs": [m.outputs[i].name for i in block.outputs],
            "inputs": [latex_name(m.inputs[j].name) for j in block.inputs],
            "rhs": [_latex(w) for w in block.branches[0].rhs] if block.rhs_shared else [],
            "branches": [{
                "condition": br.condition,
                "definitions": [(latex_name(str(s)), _latex(e)) for s, e in br.definitions],
                "matrix": _latex(br.matrix),
                "rhs": [] if block.rhs_shared else [_latex(w) for w in br.rhs],
                "solution": _solution(block, br, m),
            } for br in block.branches]})
    data = analysis_data(a, design=design)
    manifest = manifest_data(law, real)
    # `controller: jump_side`: the definitions the law evaluates where they differ from the analysis'
    plain = dict(a.definitions)
    side_definitions = [(latex_name(str(sym)), _latex(e)) for sym, e in law.definitions
                        if m.controller is not None and m.controller.jump_side and plain.get(sym) != e]
    # which gains each configuration of the firmware runs, and on which scenarios the design verified them
    configurations = []
    if m.measurements:
        step_gains = law.step_gains or law.gains
        step_poles = a.gains.step_poles or a.gains.poles
        for label, scenarios, poles, gains in (
                ("`_control` on the full state", [sc.name for sc in m.scenarios if not sc.sensors], a.gains.poles,
                 law.gains),
                ("`_step` on the measurements", [sc.name for sc in m.scenarios if sc.sensors], step_poles, step_gains)):
            configurations.append({"label": label, "scenarios": scenarios, "fields": [str(g.sym) for g in gains],
                                   "poles": _poles_text(a, poles)})
        if law.schedule_gains:      # _step mixes the corners' gains at the estimates
            sc = m.controller.schedule
            ranges = {p.name: (p.min, p.max) for p in m.parameters}
            configurations[-1].update(
                fields=[str(g.sym) for corner in law.schedule_gains for g in corner],
                poles="scheduled on the estimate of " + ", ".join(f"{n} ({ranges[n][0]:g} .. {ranges[n][1]:g})"
                                                                   for n in sc.over)
                + ", the gains mixed multilinearly between " + "; ".join(
                    f"{_poles_text(a, c)} at {sc.corner_label(k)}" for k, c in enumerate(a.gains.schedule_poles)))
    for c in configurations:
        c["fields_text"] = ", ".join(f"`{f}`" for f in c["fields"])
    step = manifest.get("step")
    units_of = _units_of(m)
    sections = ["model", "analysis", "law", "gains"] + (["design"] if design else []) + (["proof"] if proof else []) \
        + ["usage"] + (["step"] if step else [])
    return {"report.md": render(
        "report/report.md.j2", sections=[f"report/{s}.md.j2" for s in sections],
        lists=_lists(manifest, data, units_of),
        model=m, data=data, outputs=outputs, blocks=blocks, real=real,
        configurations=configurations, split_gains=bool(law.step_gains or law.schedule_gains),
        schedule_gains=[(g, law.schedule_corner[str(g.sym)]) for corner in law.schedule_gains for g in corner],
        definitions=[(latex_name(str(s)), _latex(e)) for s, e in a.definitions],
        jump_side=m.controller.jump_side if m.controller is not None else (), side_definitions=side_definitions,
        gains=law.gains, step_gains=law.step_gains, status=STATUS, manifest=manifest, step=step,
        step_raw_setpoints=any(r.get("raw") for r in manifest.get("step", {}).get("ref", [])),
        tuning=[p for p in manifest["params"] if p["role"] == "estimator"], parameters=m.parameters,
        units_of=units_of, field_units={p["name"]: p["unit"] for p in manifest["params"]},
        design=design, design_rows=_design_rows(design), design_given=_poles_line(design, "given_poles"),
        design_shipped=_shipped_line(design), proof=proof, proof_rows=_proof_rows(proof),
        proof_alarms=_proof_alarms(proof))}


def _with_units(pairs) -> str:
    """`a [m], b` of (name, unit) pairs (no brackets for a unit that is empty)."""
    return ", ".join(f"{n} [{u}]" if u else str(n) for n, u in pairs)


def _lists(manifest: dict, data: dict, units_of: dict) -> dict:
    """The lists the report writes in a sentence, as text: the arrays with their units, the units the
    check inferred, the sampled loops' eigenvalues, the step's reaches and fallbacks."""
    step = manifest.get("step") or {}
    dist = _with_units((f"{d['signal']}^({d['order']})", d["unit"]) for d in manifest["dist"])
    units = data["units"]
    controller = data.get("controller") or {}
    sampled = "; ".join(f"`{o}`: {', '.join(str(round(v, 3)) for v in mags)}"
                        for o, mags in (controller.get("discrete_eigenvalue_magnitudes") or {}).items())
    return {
        "x": _with_units((s, units_of[s]) for s in manifest["x"]),
        "ref": _with_units((f"{r['signal']}^({r['order']})", r["unit"]) for r in manifest["ref"]),
        "dist_part": f", dist = [{dist}]" if manifest["dist"] else "",
        "u": _with_units((u["name"], u["unit"]) for u in manifest["u"]),
        "z": _with_units(zip(step.get("estimated", []), step.get("estimated_units", []))),
        "meas": _with_units((mm["name"], mm["unit"]) for mm in step.get("meas", [])),
        "inferred": ("; inferred from the equations: " + ", ".join(f"`{k}` [{v}]" for k, v in units["inferred"].items())
                     if units.get("inferred") else ""),
        "sampled": sampled,
        "reach_of": [f"`{r['quantity']}`" if r["quantity"] else
                     f"none: reset after a steady innovation (within {step['steady_stds']} stds)"
                     for r in step.get("reach", [])],
        "fallback_then": [f"`{f['then']}`" + (f" ({f['rate']['value']} {f['rate']['unit']}, `{f['rate']['field']}`)"
                                              if f.get("rate") else "") for f in step.get("fallback", [])],
    }


def _proof_rows(proof: dict | None) -> list[str]:
    """Each Eva run as a Markdown table row: what it assumed, its alarms, its contracts."""
    rows = []
    for e in (proof or {}).get("entries", []):
        statuses = [(f"{f}.{label}", s) for f, d in e["ensures"].items() for label, s in d.items()]
        valid = sum(s == "valid" for _, s in statuses)
        others = ", ".join(f"`{n}` {s}" for n, s in statuses if s != "valid")
        kinds = ", ".join(f"{n} {k}" for k, n in e["alarms_by_kind"].items()) or "0"
        rows.append(f"| `{e['entry']}` | {e['checks']} | {kinds} | {valid} of {len(statuses)} valid"
                    f"{'; ' + others if others else ''} |")
    return rows


def _proof_alarms(proof: dict | None) -> list[dict]:
    """The alarms of the runs, grouped by function and guard, with their lines."""
    groups: dict = {}
    for e in (proof or {}).get("entries", []):
        for a in e["alarms"]:
            key = (e["entry"], a["function"], a["guard"])
            groups.setdefault(key, []).append(a)
    return [{"entry": entry, "function": function, "guard": (guard or "none named").replace("|", "\\|"),
             "count": len(alarms), "kinds": sorted({a["kind"] for a in alarms}),
             "lines": sorted({a["line"] for a in alarms})}
            for (entry, function, guard), alarms in groups.items()]


def _units_of(m) -> dict[str, str]:
    """Each state's, input's, disturbance's and parameter's unit as the report shows it (declared or
    inferred; "" where neither)."""
    q = QuantityUnits(m)
    return {v.name: q.of(v.name) or v.unit for v in m.states + m.inputs + m.disturbances + m.parameters}


def _design_rows(design: dict | None) -> list[str]:
    """What a recorded design verified, as Markdown table rows (worst rho per plant)."""
    if not design or design.get("source") != "recorded":
        return []
    rows = []
    for c in design["verified"]:
        radius = {n: (float("inf") if v is None else v) for n, v in c["rho"].items()}
        worst = max(radius, key=radius.get)
        rows.append(f"| {c['plant']} | {radius[worst]:.4f} | {worst} | {c['verdict']} |")
    return rows


def _poles_text(analysis, poles) -> str:
    """`y: [-49.3, -75.6+228j, -75.6-228j]` of one set of poles (output by output), or the
    coefficients where the model gives none."""
    if poles is None:
        return "the model's coefficients"
    return poles_line({o.name: ps for o, ps in zip(analysis.outputs, poles)})


def _shipped_line(design: dict | None) -> str:
    """The shipped poles: `_control`'s, and `_step`'s or its schedule's corners where they differ."""
    text = _poles_line(design, "poles")
    if text and design.get("step_poles"):
        text = f"{text} in `_control`, {_poles_line(design, 'step_poles')} in `_step`"
    if text and design.get("schedule"):
        corners = "; ".join(f"{_pairs_line(c['poles'])} at {c['at']}" for c in design["schedule"]["corners"])
        text = f"{text} in `_control`, in `_step` scheduled on {', '.join(design['schedule']['over'])}: {corners}"
    return text


def _poles_line(design: dict | None, key: str) -> str:
    """`y: [-89.5, -89+89j, -89-89j]` from the design data's poles (pairs of real and imaginary parts)."""
    if not design or not design.get(key):
        return ""
    return _pairs_line(design[key])


def _pairs_line(poles: dict) -> str:
    """`y: [...]` of poles given per output as pairs of real and imaginary parts (the design data)."""
    return poles_line({name: [complex(re, im) for re, im in values] for name, values in poles.items()})
