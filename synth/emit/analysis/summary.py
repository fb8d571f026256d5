"""Analysis -> plain data (for `synth analyze --json` and the manifest) and readable text.

Example:
    >>> from synth import api
    >>> data = analysis_data(api.analyze(api.load_model("examples/hydraulic_cylinder.yaml")))  # doctest: +SKIP
    >>> data["relative_degree"], data["disturbance_relative_degree"]  # doctest: +SKIP
    ([3], [2])
"""
from __future__ import annotations

import json

from typing import Any

import sympy

from synth.symbolic.analysis import Analysis
from synth.emit.templating import render


def _text(expr: sympy.Basic) -> str:
    return sympy.sstr(expr)


_LAST: list = [None, None]   # the last analysis rendered (by identity): a build renders it three times


def analysis_data(a: Analysis, robustness: dict | None = None, design: dict | None = None) -> dict[str, Any]:
    """The analysis as JSON-ready data (a fresh copy of a cached rendering); `robustness` is the
    sampled-loop analysis (`sim.sampled_loop.robustness_data`) where it was run, `design` which
    poles it verified (those a build ships: `poles`, `source`, and `stale` where a design file was
    made for another version of the model and set aside)."""
    if _LAST[0] is not a:
        _LAST[:] = [a, json.dumps(_analysis_data(a))]
    data = json.loads(_LAST[1])
    data["robustness"] = robustness
    if design is not None:
        data["design"] = design
        if design.get("stale"):
            data["warnings"] = data["warnings"] + [f"the design file is set aside: {design['stale']} (the analysis "
                                                   "shows the model's own poles; a build refuses until then)"]
    if robustness is not None:
        data["warnings"] = data["warnings"] + list(robustness["warnings"])
    verified = [c["verdict"] for c in (robustness or {}).get("cases", [])] or \
        [c["verdict"] for c in (design or {}).get("verified", [])]
    data["notes"] = []
    if verified and "unstable" not in verified:     # the loop as it runs was checked on every declared plant
        data["notes"] = [n for n in (chain_note(a, w) for w in data["warnings"]) if n is not None]
        data["warnings"] = [w for w in data["warnings"] if chain_note(a, w) is None]
    return data


#: what a chain warning becomes where the loop as it runs is stable on every declared plant
CHAIN_VERIFIED = ("the sampled loop as it runs (the plant, the law and the estimator) is stable on every declared "
                  "plant, and that is what runs")


def chain_note(a: Analysis, warning: str) -> str | None:
    """The note a warning of the error ODE's integrator chain (`Analysis.chain_warnings`) becomes where
    the loop as it runs was verified stable on every declared plant; None for any other warning."""
    finding = next((f for f in a.chain_warnings if warning.startswith(f)), None)
    return None if finding is None else f"{finding}; {CHAIN_VERIFIED}"


def _analysis_data(a: Analysis) -> dict[str, Any]:
    """The analysis as JSON-ready data; key order is fixed so output is deterministic.

    Example:
        >>> from synth import analyze, load_model
        >>> analysis_data(analyze(load_model("tests/models/mimo.yaml")))["disturbance_relative_degree"]
        [2, 3]
    """
    m = a.model
    rho = [o.difference_relative_degree for o in a.outputs]
    blocks = []
    for block in a.blocks:
        blocks.append({
            "outputs": [m.outputs[i].name for i in block.outputs],
            "inputs": [m.inputs[j].name for j in block.inputs],
            "branches": [{
                "condition": br.condition,
                "definitions": {str(sym): _text(e) for sym, e in br.definitions},
                "matrix": [[_text(e) for e in br.matrix.row(r)] for r in range(br.matrix.rows)],
                "determinant": _text(br.determinant),
                "nonsingular": True,
                "singular_where": br.singular_where,
                "singular_variables": list(br.singular_variables),
                "singular_inside_ranges": br.singular_inside_ranges,
            } for br in block.branches],
        })
    branches = [br.condition for block in a.blocks for br in block.branches if br.condition != "always"]
    data: dict[str, Any] = {
        "name": m.name,
        "states": [s.name for s in m.states],
        "inputs": [u.name for u in m.inputs],
        "outputs": [o.name for o in m.outputs],
        "disturbances": [d.name for d in m.disturbances],
        "relative_degree": list(a.relative_degrees),
        "disturbance_relative_degree": [o.disturbance_relative_degree for o in a.outputs],
        "disturbance_relative_degree_by_disturbance": {
            d.name: [o.disturbance_relative_degrees[k] for o in a.outputs]
            for k, d in enumerate(m.disturbances)},
        "difference_relative_degree": rho,
        "max_difference_relative_degree": a.max_difference_relative_degree,
        "disturbance_decouplable": a.disturbance_decouplable,
        "internal_dynamics_dim": a.internal_dynamics_dim,
        "branches": branches,
        "decoupling_matrix": {
            "nonsingular": True,
            "note": "generically nonsingular on every branch (checked symbolically and at random points); "
                    "singular_where gives the factors of det A that can vanish for some real values "
                    "(factors interval arithmetic shows never vanish are dropped), singular_variables "
                    "what they depend on, singular_inside_ranges false when they cannot vanish inside "
                    "the declared ranges",
            "blocks": blocks,
        },
        "zero_dynamics": zero_dynamics_data(a),
        "output_derivatives": {o.name: [_text(e) for e in o.derivatives] for o in a.outputs},
        "definitions": {str(s): _text(e) for s, e in a.definitions},
        "controller": None,
        "units": units_summary(m),
        "warnings": list(a.warnings),
    }
    if a.gains is not None:
        g = a.gains
        data["controller"] = {
            "coefficients": {o.name: list(c) for o, c in zip(a.outputs, g.coefficients)},
            "poles": None if g.poles is None else {
                o.name: [_pole(p) for p in ps] for o, ps in zip(a.outputs, g.poles)},
            "sample_time": g.sample_time,
            "discrete_eigenvalue_magnitudes": None if g.sampled_magnitudes is None else {
                o.name: [round(x, 6) for x in mags] for o, mags in zip(a.outputs, g.sampled_magnitudes)},
            "sampled_loop_stable": None if g.sampled_stable is None else all(g.sampled_stable),
        }
        if g.schedule_poles is not None:  # the gains <name>_step mixes (controller.schedule)
            sc = a.model.controller.schedule
            data["controller"]["schedule"] = {
                "over": list(sc.over),
                "corners": [{"at": sc.corner_at(k),
                             "coefficients": {o.name: list(c) for o, c in zip(a.outputs, coeffs)},
                             "poles": {o.name: [_pole(p) for p in ps] for o, ps in zip(a.outputs, poles)}}
                            for k, (coeffs, poles) in enumerate(zip(g.schedule_coefficients, g.schedule_poles))]}
        if g.step_poles is not None:      # the gains <name>_step runs (controller.step_poles)
            data["controller"]["step_coefficients"] = {o.name: list(c) for o, c in zip(a.outputs, g.step_coefficients)}
            data["controller"]["step_poles"] = {o.name: [_pole(p) for p in ps] for o, ps in zip(a.outputs, g.step_poles)}
    return data


def units_summary(m) -> dict[str, Any]:
    """The model's units as data: each quantity's (declared or inferred), what the check inferred
    and could not fix, the time unit and the values converted from a quantity ("80 bar")."""
    r = m.units
    if r is None or not r.checked:
        return {"checked": False, "quantities": {}, "inferred": {}, "undetermined": [],
                "conversions": _conversions(r), "time": str(r.time_unit) if r is not None else "s"}
    names = [v.name for v in m.states + m.inputs + m.disturbances] + [p.name for p in m.parameters] + \
        [d.name for d in m.definitions] + [o.name for o in m.outputs]
    quantities = {n: str(r.units[n]) for n in names if n in r.units}
    quantities.update({f"measurements.{mm.name}": str(r.units[f"measurements.{mm.name}"])
                       for mm in m.measurements if f"measurements.{mm.name}" in r.units})
    return {"checked": True, "time": str(r.time_unit), "quantities": quantities,
            "inferred": {n: str(u) for n, u in r.inferred.items()}, "undetermined": list(r.undetermined),
            "conversions": _conversions(r)}


def _conversions(r) -> list[dict]:
    return [{"key": key, "written": text, "value": value, "unit": unit}
            for key, text, value, unit in (r.conversions if r is not None else ())]


def _stable(flag: bool | None) -> bool | str:
    return "unknown" if flag is None else flag


def zero_dynamics_data(a: Analysis) -> dict[str, Any] | None:
    """The zero dynamics as JSON-ready data (None when the analysis has none)."""
    z = a.zero_dynamics
    if z is None:
        return None
    m = a.model
    equilibria = [{
        "scenario": e.scenario,
        "reference": dict(zip([o.name for o in m.outputs], e.reference)),
        "state": dict(zip([s.name for s in m.states], e.state)),
        "input": dict(zip([u.name for u in m.inputs], e.inputs)),
        "eigenvalues": [{"re": float(v.real), "im": float(v.imag)} for v in e.eigenvalues],
        "stable": _stable(e.stable),
    } for e in z.equilibria]
    note = None
    if z.dimension and z.stable is None and z.equilibria and all(
            max(abs(v) for v in e.eigenvalues) < 1e-6 for e in z.equilibria):
        note = ("eigenvalue 0 at every equilibrium checked: the equilibria are not isolated (the internal "
                f"state {', '.join(z.coordinates)} can rest at any level on the tracking manifold); it neither "
                "returns nor runs off at rest, and the linearization cannot decide more")
    return {
        "dimension": z.dimension,
        "coordinates": list(z.coordinates),
        "equations": dict(z.equations),
        "constraints": list(z.constraints),
        "inputs": "the law at zero error: u solves A(x) u = y_rt^(r) - b(x) on the branch that agrees "
                  "with its own sign",
        "inputs_in_equations": list(z.inputs_in_equations),
        "equilibria": equilibria,
        "unresolved": [f"{where}: {why}" for where, why in z.unresolved],
        "stable_by_operating_point": {**{e.scenario or "sampled point": _stable(e.stable) for e in z.equilibria},
                                      **{where: "unknown" for where, _ in z.unresolved}},
        "stable": _stable(z.stable),
        "note": note,
        **_acceptance(a),
    }


def _acceptance(a: Analysis) -> dict[str, Any]:
    """{"accepted": ...} where the model declares its internal dynamics accepted
    (controller.internal_dynamics): the scenarios at whose equilibrium they are unstable, and what
    that means for the law it ships; {} otherwise (the data of other models is as it was)."""
    if not a.model.internal_dynamics_accepted:
        return {}
    where = [e.scenario or "the sampled operating point" for e in a.zero_dynamics.unstable_equilibria]
    text = ("declared accepted (controller.internal_dynamics): the law ships with them"
            + (f"; unstable at the equilibrium of {', '.join(where)}, where exact tracking leaves the plant's "
               "internal states to run off (the loop is unstable there whatever its poles)" if where else ""))
    return {"accepted": {"unstable_at_equilibrium": where, "text": text}}


def _pole(p: complex) -> str | float:
    return p.real if p.imag == 0 else f"{p.real:g}{p.imag:+g}j"


def robustness_rows(robustness: dict) -> list[str]:
    """The sampled loop's table, one line per declared plant: rho per scenario ("!" unstable, "?"
    marginal) and the verdict."""
    names = robustness["scenarios"]
    width = max([len(c["label"]) for c in robustness["cases"]] + [30 if robustness.get("internal") else 0])
    mark = {"stable": " ", "marginal": "?", "unstable": "!"}
    rows = [f"{'plant':<{width}}  " + " ".join(f"{n[:12]:>12}" for n in names) + "  verdict"]
    for c in robustness["cases"]:
        cells = " ".join(("        inf!" if c["radius"][n] is None else
                          f"{c['radius'][n]:>11.3f}" + mark[c["verdicts"][n]]) for n in names)
        rows.append(f"{c['label']:<{width}}  {cells}  {c['verdict'].upper() if c['verdict'] != 'stable' else 'stable'}")
    internal = robustness.get("internal")
    if internal:
        label = "internal dynamics, worst plant"
        cells = " ".join(("        inf!" if internal["worst"][n] is None else
                          f"{internal['worst'][n]:>11.4f}" + mark[internal["verdicts"][n]]) for n in names)
        verdict = internal["verdict"]
        rows.append(f"{label:<{width}}  {cells}  {verdict.upper() if verdict != 'stable' else 'stable'}")
    return rows


def analysis_text(a: Analysis, robustness: dict | None = None, design: dict | None = None) -> str:
    """A readable summary for the terminal.

    Example:
        >>> from synth import analyze, load_model
        >>> analysis_text(analyze(load_model("tests/models/pendulum.yaml"))).splitlines()[0]
        'Model pendulum: 2 states, 1 input(s), 1 output(s), 1 disturbance(s)'
    """
    data = analysis_data(a, robustness, design)
    rows = robustness_rows(robustness) if robustness is not None else []
    zero = data.get("zero_dynamics")
    sections = ["units", "outputs"] + (["zero_dynamics"] if zero and zero.get("dimension") else []) + ["decoupling"] \
        + (["controller"] if data.get("controller") else []) + (["robustness"] if data.get("robustness") else []) + ["notes"]
    for block in data["decoupling_matrix"]["blocks"]:
        for br in block["branches"]:
            br["matrix_text"] = "".join(f"[{', '.join(str(v) for v in row)}]" for row in br["matrix"])
    return render("analysis/analysis.txt.j2", sections=[f"analysis/{s}.txt.j2" for s in sections],
                  lists=_text_lists(data), data=data, model=a.model, robustness_rows=rows)


def _text_lists(data: dict) -> dict:
    """The lists analyze writes in a line, as text: the units, the zero dynamics' equilibria and their
    eigenvalues, the schedule's corners."""
    un = data["units"]
    zero = data.get("zero_dynamics") or {}
    schedule = (data.get("controller") or {}).get("schedule") or {}
    return {
        "quantities": ", ".join(f"{k} [{v}]" for k, v in (un.get("quantities") or {}).items()
                                if not k.startswith("measurements.")),
        "inferred": ", ".join(f"{k} [{v}]" for k, v in (un.get("inferred") or {}).items()),
        "equilibria": [", ".join(f"{k} = {v:.6g}" for k, v in e["state"].items()) for e in zero.get("equilibria", [])],
        "eigenvalues": [", ".join("%.4g%+.4gj" % (v["re"], v["im"]) for v in e["eigenvalues"])
                        for e in zero.get("equilibria", [])],
        "schedule": [f"{o} at {', '.join(f'{n} {side}' for n, side in corner['at'].items())}: {', '.join(str(v) for v in c)}"
                     for corner in schedule.get("corners", []) for o, c in corner["coefficients"].items()],
    }
