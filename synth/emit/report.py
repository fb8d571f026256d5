"""Report and manifest emitters: ControlLaw -> report.md (LaTeX per branch) and manifest.json.

The manifest is the machine-readable contract of the generated C (array
layouts, params struct order, status bits) plus the analysis; the report is
for people: model, analysis, the law on every branch, gains and usage.

Example:
    >>> latex_name("F_d__1"), latex_name("y__ref3"), latex_name("dF_f__dx2")
    ('\\\\dot{F_{d}}', 'y_{\\\\mathrm{rt}}^{(3)}', '\\\\frac{\\\\partial F_{f}}{\\\\partial x_{2}}')
"""
from __future__ import annotations

import json
import re

import sympy

from synth.emit.interface_units import interface_units
from synth.model.numbers import poles_line
from synth.model.quantities import QuantityUnits
from synth.emit.cprinter import c_name
from synth.emit.c_code import STATUS, Interface, derived_terms, fallback_value
from synth.symbolic.law import ControlLaw
from synth.emit.summary import analysis_data
from synth.emit.templating import render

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


def units_data(model, units) -> dict:
    """The manifest's `units`: the time unit, each state's unit, what the dimensional check inferred
    and could not fix, and the values written with a unit and converted."""
    report = model.units
    checked = bool(report is not None and report.checked)
    return {
        "checked": checked,
        "time": units.time,
        "x": dict(zip([s.name for s in model.states], units.x)),
        "inferred": {n: str(u) for n, u in report.inferred.items()} if checked else {},
        "undetermined": list(report.undetermined) if checked else [],
        "conversions": [{"key": key, "written": text, "value": value, "unit": unit}
                        for key, text, value, unit in (report.conversions if report is not None else ())],
    }


def manifest_data(law: ControlLaw, real: str) -> dict:
    """The manifest as data (see the C interface contract)."""
    iface = Interface.of(law)
    units = interface_units(law)
    params = []
    for name, value, role, output, order in iface.params:
        item = {"name": name, "value": value, "role": role, "unit": units.fields[name]}
        if c_name(name) != name:
            item["field"] = c_name(name)
        if role in ("gain", "step_gain", "scheduled_gain"):
            item.update({"output": output, "order": order})
        if role == "scheduled_gain":
            item["corner"] = law.schedule_corner[name]
        params.append(item)
    return {
        "name": law.model.name,
        "real": real,
        "function": f"{law.model.name}_control",
        "x": list(iface.states),
        "u": [{"name": n, "min": lo, "max": hi, "fallback": fallback_value(lo, hi), "unit": units.u[j],
               **({"on_singular": iface.on_singular[j]} if iface.on_singular[j] is not None else {})}
              for j, (n, lo, hi) in enumerate(iface.inputs)],
        "ref": [{"signal": s, "order": k, "unit": unit} for (s, k), unit in zip(iface.ref, units.ref)],
        "dist": [{"signal": s, "order": k, "unit": unit} for (s, k), unit in zip(iface.dist, units.dist)],
        "units": units_data(law.model, units),
        "params": params,
        "params_update": f"{law.model.name}_params_update",
        "derived": [sympy.sstr(e) for _, e in derived_terms(law)],
        "status": {name: bit for name, bit, _ in STATUS},
        "status_meaning": {name: text for name, _, text in STATUS},
        "files": {"header": f"{law.model.name}.h", "source": f"{law.model.name}.c",
                  "casadi": f"{law.model.name}.casadi", "report": "report.md"},
        "analysis": analysis_data(law.analysis),
        **_step_data(law),
    }


def _step_data(law: ControlLaw) -> dict:
    """The manifest's `step` entry: the contract of <name>_init/_step (none without measurements)."""
    from synth.emit.c_estimator import REACH_STDS, STEADY_STDS, state_layout, step_status
    from synth.symbolic.estimator import estimator_of
    design = estimator_of(law)
    if design is None:
        return {}
    name = law.model.name
    units = interface_units(law)
    if design.reference_filters:
        q = QuantityUnits(law.model)
        ref = [{"signal": rf.output, "order": 0, "raw": True, "unit": q.of(rf.output)}
               for rf in design.reference_filters]
    else:
        ref = [{"signal": s.signal, "order": s.order, "unit": unit} for s, unit in zip(law.references, units.ref)]
    return {"step": {
        "casadi": f"{name}_estimator.casadi",
        "function": f"{name}_step", "init": f"{name}_init", "state_type": f"{name}_state_t",
        "estimator": design.kind,
        "meas": [{"name": mm.name, "expr": sympy.sstr(mm.expr), "unit": unit}
                 for mm, unit in zip(design.measurements, units.meas)],
        "ref": ref,
        "estimated": list(design.z_names) if design.kind == "ekf" else list(design.estimated),
        "estimated_units": list(units.z),
        "state": [{"member": member, "size": size, "meaning": meaning}
                  for member, size, meaning in state_layout(design)],
        "status": {n: bit for n, bit, _ in step_status(design)},
        "status_meaning": {n: text for n, _, text in step_status(design)},
        "overlap": {law.model.inputs[j].name: {"overlap": v, "band": b} for j, _, v, _, b in design.overlaps},
        "reach": _reach_rows(design, units) if design.kind == "ekf" else [],
        "reach_stds": REACH_STDS, "steady_stds": STEADY_STDS,
        **({"fallback": [{"input": fb.name, "then": fb.then,
                          "after": {"field": fb.after_field, "value": fb.after, "unit": units.fields[fb.after_field]},
                          **({"rate": {"field": fb.rate_field, "value": fb.rate, "unit": units.fields[fb.rate_field]}}
                             if fb.rate_field else {}),
                          "sensors": [design.measurements[i].name for i in fb.sensors]}
                         for fb in design.fallbacks]} if design.fallbacks else {}),
        "warnings": list(design.warnings),
    }}


def _reach_rows(design, units) -> list[dict]:
    """`c_estimator.reach_plan` with the rate bound and the cap as text in the quantity's unit."""
    from synth.emit.c_estimator import reach_plan
    rows = []
    for r in reach_plan(design):
        unit = units.z[r["z_index"]] if r["z_index"] is not None else ""
        rows.append({**r, "unit": unit,
                     "rate_text": "" if r["quantity"] is None else "none: the estimate's uncertainty alone bounds it"
                     if r["rate_bound"] is None else f"{r['rate_bound']:.4g} {unit}/s",
                     "cap_text": "" if r["cap"] is None else f"{r['cap']:.4g} {unit}".strip()})
    return rows


def emit_manifest(law: ControlLaw, real: str = "double", fmu: bool = False,
                  fmu_plant: bool = False, design: dict | None = None, proof: dict | None = None) -> dict[str, str]:
    """`{"manifest.json": ...}`.

    Example:
        >>> import json
        >>> from synth import analyze, derive_law, load_model
        >>> law = derive_law(analyze(load_model("tests/models/pendulum.yaml")))
        >>> json.loads(emit_manifest(law)["manifest.json"])["ref"]
        [{'signal': 'y', 'order': 0, 'unit': 'rad'}, {'signal': 'y', 'order': 1, 'unit': 'rad/s'}, {'signal': 'y', 'order': 2, 'unit': 'rad/s^2'}]
    """
    data = manifest_data(law, real)
    if design is not None:
        data["design"] = design
    if proof is not None:
        data["proof"] = proof
    if fmu or fmu_plant:
        from synth.emit import fmu as fmu_module
    if fmu:
        data["fmu"] = fmu_module.manifest_entry(f"{fmu_module.controller_identifier(law)}.fmu",
                                                fmu_module.fmu_variables(law))
        if law.model.measurements:
            data["fmu_firmware"] = fmu_module.manifest_entry(f"{fmu_module.firmware_identifier(law)}.fmu",
                                                             fmu_module.firmware_fmu_variables(law))
    if fmu_plant:
        data["fmu_plant"] = fmu_module.manifest_entry(f"{fmu_module.plant_identifier(law.model)}.fmu",
                                                      fmu_module.plant_fmu_variables(law.model))
    return {"manifest.json": json.dumps(data, indent=2) + "\n"}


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
    return {"report.md": render(
        "report.md.j2", model=m, data=data, outputs=outputs, blocks=blocks, real=real,
        configurations=configurations, split_gains=bool(law.step_gains or law.schedule_gains),
        schedule_gains=[(g, law.schedule_corner[str(g.sym)]) for corner in law.schedule_gains for g in corner],
        definitions=[(latex_name(str(s)), _latex(e)) for s, e in a.definitions],
        jump_side=m.controller.jump_side if m.controller is not None else (), side_definitions=side_definitions,
        gains=law.gains, step_gains=law.step_gains, status=STATUS, manifest=manifest, step=manifest.get("step"),
        step_raw_setpoints=any(r.get("raw") for r in manifest.get("step", {}).get("ref", [])),
        tuning=[p for p in manifest["params"] if p["role"] == "estimator"], parameters=m.parameters,
        units_of=_units_of(m), field_units={p["name"]: p["unit"] for p in manifest["params"]},
        design=design, design_rows=_design_rows(design), design_given=_poles_line(design, "given_poles"),
        design_shipped=_shipped_line(design), proof=proof, proof_rows=_proof_rows(proof),
        proof_alarms=_proof_alarms(proof))}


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
