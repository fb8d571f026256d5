"""Manifest emitter: ControlLaw -> manifest.json, the machine-readable contract of the generated C.

Array layouts, the params struct's order and units, status bits, the `_step` state and its fallbacks,
the analysis, and where the shipped poles and the proof come from.

Example:
    >>> import json
    >>> from synth import analyze, derive_law, load_model
    >>> law = derive_law(analyze(load_model("tests/models/pendulum.yaml")))
    >>> sorted(json.loads(emit_manifest(law)["manifest.json"])["files"])
    ['casadi', 'header', 'report', 'source']
"""
from __future__ import annotations

import json

import sympy

from synth.emit.analysis.summary import analysis_data
from synth.emit.c.code import derived_terms, operation_costs
from synth.symbolic.contract import STATUS, fallback_value
from synth.symbolic.interface import Interface
from synth.emit.c.printer import c_name
from synth.emit.interface_units import interface_units
from synth.model.quantities import QuantityUnits
from synth.symbolic.law import ControlLaw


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
        "costs": {f: c.as_dict() for f, c in operation_costs(law, real).items()},
        **_step_data(law),
    }


def _step_data(law: ControlLaw) -> dict:
    """The manifest's `step` entry: the contract of <name>_init/_step (none without measurements)."""
    from synth.emit.c.estimator import REACH_STDS, STEADY_STDS, state_layout, step_status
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
    """`c.estimator.reach_plan` with the rate bound and the cap as text in the quantity's unit."""
    from synth.emit.c.estimator import reach_plan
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
        from synth.emit.fmu import export as fmu_module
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
