"""C of `<name>_step`: EstimatorDesign -> template context (estimator, filters, overlap compensation).

`c_code.emit_c` adds this context when the model has measurements; the
template `c_step.c.j2` lays it out.  The Python side plans the model-specific
statements (the augmented right-hand side with its scaled Jacobian, the
measurement functions, where the law's x[] and dist[] come from, cascade
outputs); the template holds the fixed algorithms (RK4 with its tangent, the
sequential measurement update, the closed-form cascade update).

Example:
    >>> from synth import analyze, derive_law, load_model
    >>> from synth.symbolic.estimator import design_estimator
    >>> law = derive_law(analyze(load_model("examples/hydraulic_cylinder.yaml")))
    >>> [(name, size) for name, size, _ in state_layout(design_estimator(law))][:5]
    [('x', 4), ('dist', 2), ('ref', 4), ('u', 1), ('z', 9)]
"""
from __future__ import annotations

import math

import sympy

from synth.emit.cprinter import CPrinter, c_name, real_literal, used_guards
from synth.emit.cstatements import Scope
from synth.symbolic.estimator import EstimatorDesign

#: status bits of `<name>_step` beyond those of `<name>_control`
STEP_STATUS = (
    ("MEAS_NONFINITE", 64, "a measurement or raw setpoint was NaN or Inf: it was skipped, the last estimate kept"),
    ("ESTIMATOR", 128, "an estimator step was not finite (or an innovation variance not positive): "
                       "it was skipped, the last estimate kept"),
)


def state_layout(design: EstimatorDesign) -> list[tuple[str, int, str]]:
    """(member, size, meaning) of `<name>_state_t`, in order; all members are real_t arrays."""
    law, m = design.law, design.model
    nz = len(design.z)
    rows = [("x", len(m.states), "the states passed to <name>_control (estimated or measured)"),
            ("dist", len(law.disturbances), "the disturbances and derivatives passed to <name>_control"),
            ("ref", len(law.references), "the reference and derivatives passed to <name>_control"),
            ("u", len(m.inputs), "the law's input as the estimator's model assumes it (before overlap "
                                 "compensation, inside the limits)"),
            ("z", nz, "EKF: the augmented state predicted for the next sample"),
            ("P", nz * nz, "EKF: its covariance in scaled coordinates (row-major)"),
            ("filt", sum(f.order for f in design.filters), "derivative filters' cascades"),
            ("rfilt", sum(f.order for f in design.reference_filters), "reference filters' cascades")]
    return [r for r in rows if r[1] > 0]


def _function_body(m, real: str, real_t: str, loads, outputs, definitions, needs_u: bool = False,
                   jump_fields=()) -> str:
    """Statements computing `outputs` ((lhs, expr)) from `loads` ((sym, source)) through `definitions`
    (only those the outputs need); model parameters are read in place (p->name)."""
    printer = CPrinter({q.sym: f"p->{c_name(q.name)}" for q in m.parameters}, real)
    printer.names.update({f.sym: f"p->{c_name(str(f.sym))}" for f in jump_fields})
    scope = Scope(printer, real_t, indent=1)
    exprs = [e for _, e in outputs]
    needed = set().union(*(sympy.sympify(e).free_symbols for e in exprs)) if exprs else set()
    defs = list(definitions)
    for sym, expr in reversed(defs):
        if sym in needed:
            needed |= expr.free_symbols
    used_arrays = set()
    for sym, src in loads:
        printer.names[sym] = c_name(str(sym))
        if sym in needed:
            scope.line(f"const {real_t} {c_name(str(sym))} = {src};")
            used_arrays.add(src.split("[")[0])
    for sym, _ in defs:
        printer.names[sym] = c_name(str(sym))
    scope.define([(s, e) for s, e in defs if s in needed])
    scope.assign(list(outputs), [False] * len(outputs))
    if needs_u and "synth__u" not in used_arrays:
        scope.line("(void)synth__u;")
    return "\n".join(scope.lines)


def _cascade_derivative(w: str, base: str, order: int, k: int, lit) -> str:
    """Text of the k-th derivative of a binomial cascade's last element: w^k sum_i (-1)^i C(k,i) xi[L-k+i]."""
    last = order - 1
    if k == 0:
        return f"{base}[{last}]"
    terms = []
    for i in range(k + 1):
        coef = math.comb(k, i) * (-1) ** i
        idx = f"{base}[{last - k + i}]"
        if coef == 1:
            terms.append(f"+ {idx}")
        elif coef == -1:
            terms.append(f"- {idx}")
        else:
            terms.append(f"{'+' if coef > 0 else '-'} {lit(abs(coef))} * {idx}")
    text = " ".join(terms).lstrip("+ ").strip()
    if text.startswith("- "):
        text = "-" + text[2:]
    power = " * ".join([w] * k)
    return f"{power} * ({text})"


def step_context(design: EstimatorDesign, real: str, real_t: str) -> dict:
    """Template variables of `c_step.c.j2` (and the header's step part)."""
    m, law = design.model, design.law
    lit = lambda v: real_literal(v, real)  # noqa: E731
    ctx: dict = {"kind": design.kind, "zero": lit(0.0), "half": lit(0.5), "two": lit(2.0), "six": lit(6.0),
                 "eighty": lit(80.0), "eps": lit(1e-17 if real == "double" else 1e-8), "nz": len(design.z),
                 "nm": len(design.measurements),
                 "layout": [(member, size, meaning.replace("<name>", m.name))
                            for member, size, meaning in state_layout(design)],
                 "z_names": list(design.z_names), "step_status": STEP_STATUS, "ny": len(m.outputs),
                 "meas": [{"name": mm.name, "c": mm.name, "expr": sympy.sstr(mm.expr), "unit": mm.unit,
                           "index": i} for i, mm in enumerate(design.measurements)]}
    bodies = []
    if design.kind == "ekf":
        nz = len(design.z)
        loads = [(s, f"synth__z[{i}]") for i, s in enumerate(design.z)]
        loads += [(u.sym, f"synth__u[{j}]") for j, u in enumerate(m.inputs)]
        outputs = [(f"synth__dz[{i}]", f) for i, f in enumerate(design.f)]
        outputs += [(f"synth__A[{i * nz + j}]", a) for i, row in enumerate(design.jac)
                    for j, a in enumerate(row) if a != 0]
        ctx["model_body"] = _function_body(m, real, real_t, loads, outputs, design.definitions, True,
                                           law.jump_fields)
        # the tangent's product A M over A's structural nonzeros only (the cylinder's A: 12 of 36)
        tangent = []
        for i, row in enumerate(design.jac):
            cols = [k for k, a in enumerate(row) if a != 0]
            for j in range(nz):
                terms = " + ".join(f"a[{i * nz + k}] * m[{k * nz + j}]" for k in cols) or ctx["zero"]
                tangent.append(f"    out[{i * nz + j}] = {terms};")
        ctx["tangent_body"] = "\n".join(tangent)
        zl = [(s, f"synth__z[{i}]") for i, s in enumerate(design.z)]
        houts = [(f"synth__h[{i}]", h) for i, h in enumerate(design.h)]
        houts += [(f"synth__H[{i * nz + j}]", a) for i, row in enumerate(design.hjac)
                  for j, a in enumerate(row) if a != 0]
        ctx["meas_body"] = _function_body(m, real, real_t, zl, houts, design.definitions,
                                          jump_fields=law.jump_fields)
        bodies += [ctx["model_body"], ctx["meas_body"]]
        ctx["inv_scale"] = [lit(1.0 / s) for s in design.z_scale]
        ctx["diag"] = [i * (nz + 1) for i in range(nz)]     # P[i][i] in the row-major array
        ctx["scale"] = [lit(s) for s in design.z_scale]
        ctx["initial"] = [lit(v) for v in design.z_initial]
        for name, i, _, _ in design.parameters_estimated:   # an estimate starts at the params' value
            ctx["initial"][i] = f"p->{c_name(name)}"
        ctx["projections"] = [{"index": i, "name": name, "min": lit(lo), "max": lit(hi), "diag": i * (nz + 1),
                               "inv_scale": lit(1.0 / design.z_scale[i])}
                              for name, i, lo, hi in design.parameters_estimated]
        ctx["law_params"] = [{"field": c_name(name), "src": f"s->z[{i}]"}
                             for name, i, _, _ in design.parameters_estimated]
        if law.jump_fields:
            # the law takes its jumps in expectation over the posterior std of the estimate
            for f in law.jump_fields:
                i = [s.name for s in m.states].index(f.state)
                d = f"s->P[{i * (nz + 1)}]"
                ctx["law_params"].append({"field": c_name(str(f.sym)),
                                          "src": f"isgreater({d}, {lit(0.0)}) ? {lit(design.z_scale[i])} * "
                                                 f"sqrt{'f' if real == 'float' else ''}({d}) : {lit(0.0)}"})
        ctx["from_meas"] = list(design.z_from_meas)
        ctx["q"] = [c_name(f) for f, _ in design.process_noise]
        ctx["sigma0"] = [c_name(f) for f, _ in design.initial_std]
        ctx["r"] = [c_name(f) for f, _ in design.meas_noise]
        ctx["substeps"] = design.substeps
        ctx["inv_substeps"] = lit(1.0 / design.substeps)
        ctx["r_of_z"] = [ctx["r"][i] if i is not None else None for i in design.z_from_meas]
    # where the law's arrays come from
    def source(src) -> str:
        if src[0] == "z":
            return f"s->z[{src[1]}]"
        if src[0] == "meas":
            return f"meas[{src[1]}]"
        if src[0] == "filter":
            fl = design.filters[src[1]]
            offset = sum(f.order for f in design.filters[:src[1]])
            return _cascade_derivative(f"p->{fl.corner}", f"(s->filt + {offset})", fl.order, src[2], lit)
        return lit(0.0)
    ctx["x_src"] = [{"src": source(s), "meas": s[1] if s[0] == "meas" else None} for s in design.x_source]
    ctx["dist_src"] = [{"src": source(s), "meas": s[1] if s[0] == "meas" else None} for s in design.dist_source]
    offsets, pos = [], 0
    for c in design.filters:
        offsets.append(pos)
        pos += 2 * c.order
    ctx["cascades"] = [{"order": c.order, "corner": c.corner, "offset": o} for c, o in zip(design.filters, offsets)]
    prefilters = []
    for rf in design.reference_filters:
        prefilters.append({"order": rf.order, "corner": rf.corner, "offset": pos,
                           "coefficients": [c_name(f) for f, _ in rf.coefficients]})
        pos += rf.n_values
    ctx["prefilters"] = prefilters
    ctx["nfilter"] = pos
    ctx["max_prefilter"] = max([rf.order for rf in design.reference_filters] or [0]) + 1
    ctx["max_prefilter_square"] = ctx["max_prefilter"] ** 2
    filt_offsets, pos = [], 0
    for f in design.filters:
        filt_offsets.append(pos)
        pos += f.order
    ctx["filters"] = [{"meas": f.meas, "order": f.order, "offset": o, "cascade": k}
                      for k, (f, o) in enumerate(zip(design.filters, filt_offsets))]
    # reference: one raw setpoint per output where filtered, else the law's layout as it is
    refs = []
    rpos = 0
    for k, rf in enumerate(design.reference_filters):
        cols = [n for n, s in enumerate(law.references) if s.signal == rf.output]
        # y_f^(i) = w^i xi_i (the prefilter's state is scaled by its time scale w)
        refs.append({"raw": k, "offset": rpos, "order": rf.order, "filter": prefilters[k]["offset"],
                     "out": [{"col": c, "src": " * ".join([f"p->{rf.corner}"] * law.references[c].order +
                                                          [f"s->rfilt[{rpos + law.references[c].order}]"])}
                             for c in cols],
                     "output": [o.name for o in m.outputs].index(rf.output)})
        rpos += rf.order
    ctx["ref_filters"] = refs
    ctx["nref_step"] = len(refs) if refs else len(law.references)
    if refs:
        ctx["outputs_body"] = _outputs_body(m, real, real_t)
        bodies.append(ctx["outputs_body"])
    ctx["overlaps"] = [{"index": j, "field": c_name(f), "band": c_name(bf), "name": m.inputs[j].name}
                       for j, f, _, bf, _ in design.overlaps]
    ctx.setdefault("projections", [])
    ctx.setdefault("law_params", [])
    ctx["derived_update"] = ""      # c_code fills it: the derived[] terms of the estimated parameters
    ctx["law_p"] = "&law_p" if ctx["law_params"] else "p"
    ctx["step_guards"] = used_guards("\n".join(bodies))
    return ctx


def _outputs_body(m, real: str, real_t: str) -> str:
    """y = h(x) through the model's definitions (for the reference filters' initial value)."""
    return _function_body(m, real, real_t, [(st.sym, f"synth__x[{i}]") for i, st in enumerate(m.states)],
                          [(f"synth__y[{i}]", o.expr) for i, o in enumerate(m.outputs)],
                          [(d.sym, d.expr) for d in m.definitions])
