"""C of `<name>_step`: EstimatorDesign -> template context (estimator, filters, overlap compensation).

`c.code.emit_c` adds this context when the model has measurements; the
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

from synth.emit.c.printer import FLT_MAX, CPrinter, c_name, real_literal, used_guards
from synth.emit.c.statements import Scope
from synth.model.model import inline_definitions
from synth.symbolic.contract import VARIANCE_BOUNDS  # noqa: F401 (the harness reads it here)
from synth.symbolic.estimator import TANGENT_LIMIT, EstimatorDesign, domain_bounds
from synth.model.quantities import QuantityUnits

#: status bits of `<name>_step` beyond those of `<name>_control`
STEP_STATUS = (
    ("MEAS_NONFINITE", 64, "a measurement or raw setpoint was NaN or Inf: it was skipped, the last value kept"),
    ("ESTIMATOR", 128, "an estimator step was not finite (or an innovation variance not positive, or the "
                       "covariance not positive definite): it was skipped or repaired"),
    ("REJECTED", 256, "a reading was outside its innovation gate or its physical range: it was not fused; or "
                      "a setpoint was outside its output's declared range: the last one was held"),
    ("RESET", 512, "the quantities a sensor observes were re-initialized from it (back after a dropout, or "
                   "rejected but consistent, for longer than its reset time)"),
    ("UNREACHABLE", 1024, "a reading was farther from the estimate than the machine could have moved since "
                          "the sensor's last fused reading: not fused, and no reset to it made"),
)
#: the status bit of a model whose inputs declare a fallback (`inputs.<u>.fallback`)
TIMEOUT_STATUS = ("TIMEOUT", 2048, "a sensor an input's fallback watches had no fused reading for longer than "
                                   "its time-out: that input's command was held, 0 or rate limited as declared")


def step_status(design: EstimatorDesign) -> tuple[tuple[str, int, str], ...]:
    """The status bits `<name>_step` may set beyond `<name>_control`'s."""
    return STEP_STATUS + ((TIMEOUT_STATUS,) if design.fallbacks else ())




def tangent_bound(real: str, nz: int) -> float:
    """The bound of Phi's entries (scaled coordinates) a float32 prediction may need: the largest power
    of two B with 4 nz^2 B^2 var_max <= FLT_MAX (with |Phi_ij| <= B and |P_ij| <= var_max,
    Phi P Phi' + Q is finite, and each RK4 stage's tangent bounded the same keeps the next stage's
    products finite).  A Phi that reaches B (a scaled deviation grown 1e15 times in one sample for
    nz = 5: a linearization no substep follows) is not a prediction: it is held as one that is not
    finite."""
    high = VARIANCE_BOUNDS[real][1]
    return float(2.0 ** math.floor(math.log2(math.sqrt(FLT_MAX / (4.0 * nz * nz * high)))))


#: squarings a reference prefilter's matrix exponential may take (its w T times the companion
#: matrix's norm up to 2^15): beyond that the discretization is a pass-through to rounding, the
#: filter holds with DOMAIN, and params_update's work is bounded whatever the parameters hold
MAX_SQUARINGS = 16
#: the missing count _init gives a sensor it could not use: its first plausible reading resets
NEVER_SEEN = 1e6
#: a run of rejected readings is steady (the estimate has drifted from the sensor by an offset) while
#: its innovation stays within this many stds of the run's first: the noise and an estimate's drift
#: stay inside, a stuck sensor on a moving axis or a noise burst leaves it
STEADY_STDS = 5.0
#: filters: a reading is plausible up to this fraction of the state's declared span outside it
FILTER_RANGE_MARGIN = 0.05


#: the state's members the invariant holds finite (beyond z and P, which it bounds), and its counts
#: (in [0, NEVER_SEEN])
FINITE_MEMBERS = ("filt", "rfilt", "setpoint")
COUNT_MEMBERS = ("missing", "rejected", "consistent", "quiet", "probation", "unfused")
#: a sensor's reach is at most this many spans of its quantity's domain (10^3 scales where the domain is
#: open): the widest a quantity can be from its estimate, for the invariant's bound
REACH_SPANS = 1.0
REACH_SCALES = 1e3
#: a sensor's reach grows each sample by this many stds of its quantity's change over the sample (the
#: prediction's uncertainty, accumulated linearly: a velocity error persists); not the innovation gate,
#: whose width (50 stds) is for a model that is off, and at which the cylinder's encoder reach grew by
#: 86 mm/s and followed a stuck encoder on an axis moving at 70 mm/s
REACH_STDS = 5.0


def real_max(real: str) -> str:
    """The C macro of the largest finite value of `real`."""
    return "FLT_MAX" if real == "float" else "DBL_MAX"


def z_bounds(design: EstimatorDesign) -> list[tuple[float | None, float | None]]:
    """Each z[i]'s bounds in the step's invariant (None: any finite value): a state's declared range
    widened by DOMAIN_MARGIN of its span (by ten times its scale where one bound is open) - the
    model's domain, where an estimate beyond is lost -, an estimated parameter's declared range (the
    projection keeps it there); the disturbances' chains unbounded. Empty for the filters (no z)."""
    bounds: list[tuple[float | None, float | None]] = [(None, None) for _ in design.z]
    if not bounds:
        return bounds
    bounds[:len(design.model.states)] = domain_bounds(design.model, design.z_scale)
    for _, i, lo, hi in design.parameters_estimated:
        bounds[i] = (lo, hi)
    return bounds


def state_layout(design: EstimatorDesign) -> list[tuple[str, int, str]]:
    """(member, size, meaning) of `<name>_state_t`, in order; all members are real_t arrays."""
    law, m = design.law, design.model
    nz = len(design.z)
    # per measurement of an estimated quantity as it is: its reach and probation
    reached = len(design.measurements) if any(j is not None for j in direct_indices(design)) else 0
    rows = [("x", len(m.states), "the states passed to <name>_control (estimated or measured)"),
            ("dist", len(law.disturbances), "the disturbances and derivatives passed to <name>_control"),
            ("ref", len(law.references), "the reference and derivatives passed to <name>_control"),
            ("u", len(m.inputs), "the law's input as the estimator's model assumes it (before overlap "
                                 "compensation, inside the limits)"),
            ("z", nz, "EKF: the augmented state predicted for the next sample"),
            ("P", nz * nz, "EKF: its covariance in scaled coordinates (row-major)"),
            ("filt", sum(f.order for f in design.filters), "derivative filters' cascades"),
            ("rfilt", sum(f.order for f in design.reference_filters), "reference filters' cascades"),
            ("missing", len(design.measurements), "per measurement: samples in a row without a usable reading (not "
                                                  "finite, or outside its physical range)"),
            ("rejected", len(design.measurements), "per measurement: readings in a row rejected (gate or range)"),
            ("consistent", len(design.measurements) if nz else 0,
             "EKF, per measurement: the latest run of those gate rejections that stayed consistent (a sensor "
             "of an estimated quantity as it is: each reading within its reach; another: its innovation within "
             "STEADY_STDS stds of the run's first); this long, and the sensor resets what it observes"),
            ("run_innovation", len(design.measurements) if nz else 0, "EKF, per measurement: that run's first innovation"),
            ("reach", reached,
             "EKF, per measurement of an estimated quantity as it is: how far the quantity may be from its "
             "estimate since the sensor's last fused reading (the prediction's uncertainty accumulated, each "
             "sample at most the declared bound of its rate); a reading beyond it is never reset to"),
            ("probation", reached,
             "EKF, per measurement of an estimated quantity as it is: samples since the sensor's last reset "
             "(NEVER_SEEN: none); its fused readings narrow its reach only after its reset time"),
            ("setpoint", len(design.reference_filters), "per filtered output: the last usable raw setpoint (held "
                                                          "through NaN, Inf or one outside the output's range)"),
            ("quiet", 1 if design.parameter_hold else 0, "EKF: samples since a reading was last missing, rejected "
                                                         "or reset (the estimated parameters learn after their hold)"),
            ("unfused", len(design.measurements) if design.fallbacks else 0,
             "EKF with an input's fallback, per measurement: samples since its last fused reading (NEVER_SEEN: none)")]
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


def _clamped(src: str, box, lit) -> str:
    """`src` held inside the model's box (EstimatorDesign.model_box; a NaN stays a NaN)."""
    if box is None:
        return src
    lo, hi = box
    text = src
    if hi is not None:
        text = f"(isgreater({src}, {lit(hi)}) != 0) ? {lit(hi)} : {src}"
    if lo is not None:
        text = f"(isless({src}, {lit(lo)}) != 0) ? {lit(lo)} : ({text})" if hi is not None else \
            f"(isless({src}, {lit(lo)}) != 0) ? {lit(lo)} : {src}"
    return text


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
    """Template variables of `c_step.c.j2` (and the header's step part): the state's layout and the
    measurements, the EKF's model and tangent (`_ekf_model_context`), its state and tuning
    (`_ekf_state_context`), where the law's arrays come from (`_sources`), the filters and the
    reference's (`_filter_context`), and what every step has (`_step_tail`)."""
    m = design.model
    units = QuantityUnits(m)
    lit = lambda v: real_literal(v, real)  # noqa: E731
    ctx: dict = {"kind": design.kind, "zero": lit(0.0), "half": lit(0.5), "two": lit(2.0), "six": lit(6.0),
                 "eighty": lit(80.0), "eps": lit(1e-17 if real == "double" else 1e-8), "nz": len(design.z),
                 "nm": len(design.measurements),
                 "layout": [(member, size, meaning.replace("<name>", m.name))
                            for member, size, meaning in state_layout(design)],
                 "z_names": list(design.z_names), "step_status": step_status(design), "ny": len(m.outputs),
                 "fallbacks": [],
                 "z_notes": [f"  /* [{units.z_unit(design, n)}] */" if units.z_unit(design, n) else ""
                             for n in design.z_names],
                 "meas": [{"name": mm.name, "c": mm.name, "expr": sympy.sstr(mm.expr),
                           "unit": units.measurement(mm.name) or mm.unit,
                           "description": mm.description.replace("*/", "* /"),
                           "index": i} for i, mm in enumerate(design.measurements)]}
    bodies = []
    if design.kind == "ekf":
        bodies += _ekf_model_context(ctx, design, real, real_t, lit)
        bodies += _ekf_state_context(ctx, design, real, real_t, lit)
    ctx["x_src"], ctx["dist_src"] = _sources(design, lit)
    bodies += _filter_context(ctx, design, real, real_t)
    _step_tail(ctx, design, real, lit)
    ctx["step_guards"] = used_guards("\n".join(bodies))
    return ctx


def step_pieces(design: EstimatorDesign, ctx: dict) -> tuple[str, ...]:
    """The templates of `<name>_step`'s C in order (`templates/c_step.c.j2` includes them): what the
    estimator's kind and the model's reference filters, finite members and estimated derived terms
    ask for, decided here rather than in the templates."""
    ekf, rf = design.kind == "ekf", bool(ctx["ref_filters"])
    helpers = [("step_outputs", rf), ("step_finite", ekf or rf), ("step_count", True),
               ("step_zero_nonfinite", bool(ctx["finite_members"])), ("c_ekf", ekf),
               ("step_derived", bool(ctx.get("derived_update")))]
    if ekf:
        kind = ["step_ekf_start", "step_ekf_bounds", "step_ekf_keep", "step_init_readings", "step_ekf_init_sources"]
        run = ["step_ekf_begin", "step_ekf_readings", "step_ekf_update", "step_ekf_sources"]
        end = "step_ekf_predict"
    else:
        kind = ["step_filters_keep", "step_init_readings", "step_filters_init_sources"]
        run = ["step_filters_begin", "step_filters_readings", "step_filters_update", "step_filters_sources"]
        end = "step_filters_end"
    names = [name for name, used in helpers if used] + kind + (["step_init_ref_filters"] if rf else []) \
        + ["step_init_end"] + run + ["step_ref_filtered" if rf else "step_ref_raw", "step_command", end]
    return tuple(f"c/{name}.c.j2" for name in names)


def _fallback_context(fb, design: EstimatorDesign, lit) -> dict:
    """One input's fallback as `_step` runs it: the sensors it watches, its time-out field, the command
    while one of them is stale (from s->u, the last command, and the law's u[]) and the input's limits."""
    m = design.model
    name, i, u = m.name, fb.input, m.inputs[fb.input]
    last = f"s->u[{i}]"       # the last command, as the model sees it
    command = {"hold": last, "close": lit(0.0),
               "rate": f"{last} + {name}_clip(u[{i}] - {last}, p->{c_name(fb.rate_field or '')} * p->T_s)"}[fb.then]
    return {"index": i, "name": u.name, "then": fb.then, "after": c_name(fb.after_field), "command": command,
            "sensors": list(fb.sensors), "watched": ", ".join(design.measurements[k].name for k in fb.sensors),
            "min": u.min is not None, "max": u.max is not None}


def _ekf_model_context(ctx: dict, design: EstimatorDesign, real: str, real_t: str, lit) -> list[str]:
    """The EKF's model and its Jacobian, Phi's structural nonzeros, one RK4 stage of the tangent
    (bounded in float32), the measurements and their Jacobian, into `ctx`; the bodies written."""
    m, law = design.model, design.law
    nz = len(design.z)
    loads = [(s, _clamped(f"synth__z[{i}]", box, lit)) for i, (s, box) in
             enumerate(zip(design.z, design.model_box or (None,) * nz))]
    loads += [(u.sym, f"synth__u[{j}]") for j, u in enumerate(m.inputs)]
    outputs = [(f"synth__dz[{i}]", f) for i, f in enumerate(design.f)]
    outputs += [(f"synth__A[{i * nz + j}]", a) for i, row in enumerate(design.jac)
                for j, a in enumerate(row) if a != 0]
    ctx["model_body"] = _function_body(m, real, real_t, loads, outputs, design.definitions, True,
                                       law.jump_fields)
    ctx["steep"] = [i * nz + j for i, j in design.jac_steep]
    ctx["tangent_limit"] = lit(TANGENT_LIMIT)
    # float32, whose range does not carry every tangent the model's box allows: Phi bounded
    bound = tangent_bound(real, nz) if real == "float" else None
    ctx["tangent_bound"] = None if bound is None else lit(bound)
    ctx["predict_type"] = "void" if bound is None else "int"
    # Phi's structural nonzeros: what each quantity's row reaches through A's (the identity where
    # a row of A is zero: an estimated parameter, the top of a disturbance chain); the tangent,
    # the RK4 combinations and Phi P Phi' run over those only
    pattern = phi_pattern(design.jac)
    ctx["phi_nz"] = [i * nz + j for i, row in enumerate(pattern) for j in row]
    ctx["phi_col"] = [j for row in pattern for j in row]
    ctx["phi_row"] = [sum(len(r) for r in pattern[:i]) for i in range(nz + 1)]
    ctx["tangent_body"] = _tangent_body(design, pattern, None if bound is None else m.name)
    ctx["tangent_uses_t"] = " t = " in ctx["tangent_body"]
    # each measurement's row of H: its structural nonzeros (CSR)
    hrows = [[j for j, a in enumerate(row) if a != 0] for row in design.hjac]
    ctx["h_col"] = [j for row in hrows for j in row] or [0]
    ctx["h_row"] = [sum(len(r) for r in hrows[:i]) for i in range(len(hrows) + 1)]
    zl = [(s, f"synth__z[{i}]") for i, s in enumerate(design.z)]
    houts = [(f"synth__h[{i}]", h) for i, h in enumerate(design.h)]
    houts += [(f"synth__H[{i * nz + j}]", a) for i, row in enumerate(design.hjac)
              for j, a in enumerate(row) if a != 0]
    ctx["meas_body"] = _function_body(m, real, real_t, zl, houts, design.definitions,
                                      jump_fields=law.jump_fields)
    return [ctx["model_body"], ctx["meas_body"]]


def _tangent_body(design: EstimatorDesign, pattern, bounded_by: str | None) -> str:
    """One RK4 stage of the tangent at Phi's nonzeros: t = (A M)[i][j] over A's structural nonzeros
    and M's, accumulated and advanced to the next stage's M (through `<bounded_by>_bounded` where
    given: the float32 bound)."""
    nz = len(design.z)
    tangent = []
    for i, row in enumerate(design.jac):
        cols = [k for k, a in enumerate(row) if a != 0]
        for j in pattern[i]:
            terms = " + ".join(f"a[{i * nz + k}] * m[{k * nz + j}]" for k in cols if j in pattern[k])
            e = i * nz + j
            if not terms:     # a row of A that is zero: its tangent is 0
                tangent.append(f"    next[{e}] = phi[{e}];")
                continue
            advanced = f"phi[{e}] + offset * t"
            if bounded_by is not None:
                advanced = f"{bounded_by}_bounded({advanced}, &bounded)"
            tangent.append(f"    t = {terms};\n    acc[{e}] += weight * t;\n"
                           f"    next[{e}] = {advanced};")
    return "\n".join(tangent)


def _ekf_state_context(ctx: dict, design: EstimatorDesign, real: str, real_t: str, lit) -> list[str]:
    """The EKF's state and tuning into `ctx`: scales, initial values, projections of the estimated
    parameters, the divisors' signs, the variances' bounds, what each sensor observes, the
    estimate's domain and the invariant's bounds, the params the law receives, the noise fields;
    the bodies written."""
    m, law = design.model, design.law
    nz = len(design.z)
    ctx["inv_scale"] = [lit(1.0 / s) for s in design.z_scale]
    ctx["diag"] = [i * (nz + 1) for i in range(nz)]     # P[i][i] in the row-major array
    ctx["scale"] = [lit(s) for s in design.z_scale]
    ctx["initial"] = [lit(v) for v in design.z_initial]
    for name, i, _, _ in design.parameters_estimated:   # an estimate starts at the params' value
        ctx["initial"][i] = f"p->{c_name(name)}"
    ctx["projections"] = [{"index": i, "name": name, "field": c_name(name), "min": lit(lo), "max": lit(hi), "diag": i * (nz + 1),
                           "inv_scale": lit(1.0 / design.z_scale[i])}
                          for name, i, lo, hi in design.parameters_estimated]
    # the model's divisors keep the sign they have at the design point, else no prediction
    dl = [(sym, f"synth__z[{i}]") for i, sym in enumerate(design.z)]
    douts = [(f"synth__v[{k}]", base) for k, (base, _) in enumerate(design.divisors)]
    ctx["divisor_body"] = _function_body(m, real, real_t, dl, douts, design.definitions,
                                         jump_fields=law.jump_fields) if douts else ""
    ctx["divisor_signs"] = [{"index": k, "positive": sign > 0, "text": sympy.sstr(base)}
                            for k, (base, sign) in enumerate(design.divisors)]
    # _model_valid's comment and test: each divisor's sign at the design point
    ctx["divisor_list"] = f" ({', '.join(d['text'] for d in ctx['divisor_signs'])})" if ctx["divisor_signs"] else ""
    ctx["divisor_test"] = " && ".join(f"{'isgreater' if d['positive'] else 'isless'}(synth__v[{d['index']}], {lit(0.0)})"
                                      for d in ctx["divisor_signs"])
    low, high = VARIANCE_BOUNDS[real]
    ctx["var_min"], ctx["var_max"] = lit(low), lit(high)
    # what each sensor observes (the structural nonzeros of its row of H), for its reset
    ctx["observes"] = [[j for j, a in enumerate(row) if a != 0] for row in design.hjac]
    # each observed z[j] with its row's and column's offset in P (row-major, NZ by NZ)
    nz_macro = f"{design.model.name.upper()}_NZ"
    ctx["observes_at"] = [[{"j": j, "row": f"{j} * {nz_macro} + " if j else "", "col": f" + {j}" if j else ""}
                           for j in row] for row in ctx["observes"]]
    ctx["gates"] = [c_name(f) for f, _ in design.gates]
    # the model's domain for the estimate (_in_domain's tests); the invariant's bounds of each
    # z[i] (any finite value where None) and the value a NaN is given (0 where inside, else the
    # nearer bound)
    bounds = z_bounds(design)
    big = real_max(real)
    ctx["z_domain"] = [{"index": i, "lo": None if st.min is None else lit(bounds[i][0]),
                        "hi": None if st.max is None else lit(bounds[i][1])}
                       for i, st in enumerate(m.states) if st.min is not None or st.max is not None]
    ctx["z_lo"] = ["-" + big if lo is None else lit(lo) for lo, _ in bounds]
    ctx["z_hi"] = [big if hi is None else lit(hi) for _, hi in bounds]
    ctx["z_rest"] = [lit(min(max(0.0, -math.inf if lo is None else lo), math.inf if hi is None else hi))
                     for lo, hi in bounds]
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
    return [ctx["divisor_body"]]


def _sources(design: EstimatorDesign, lit) -> tuple[list[dict], list[dict]]:
    """Where the law's state and disturbance arrays come from: an estimate (inside the model's
    box), a measurement, a derivative filter's output, or 0."""
    box = design.model_box or ()

    def source(src) -> str:
        if src[0] == "z":       # the law, like the estimator's model, sees an estimate inside the model's box
            return _clamped(f"s->z[{src[1]}]", box[src[1]] if src[1] < len(box) else None, lit)
        if src[0] == "meas":
            return f"meas[{src[1]}]"
        if src[0] == "filter":
            fl = design.filters[src[1]]
            offset = sum(f.order for f in design.filters[:src[1]])
            at = "s->filt" if offset == 0 else f"(&s->filt[{offset}])"   # no `+ 0` (MISRA 2.2, 18.4)
            return _cascade_derivative(f"p->{fl.corner}", at, fl.order, src[2], lit)
        return lit(0.0)
    return ([{"src": source(s), "meas": s[1] if s[0] == "meas" else None} for s in design.x_source],
            [{"src": source(s), "meas": s[1] if s[0] == "meas" else None} for s in design.dist_source])


def _filter_context(ctx: dict, design: EstimatorDesign, real: str, real_t: str) -> list[str]:
    """The derivative filters' cascades, the reference prefilters and the raw setpoints each output
    takes, with the setpoints' usable ranges, into `ctx`; the bodies written."""
    m, law = design.model, design.law
    offsets, pos = [], 0
    for c in design.filters:
        offsets.append(pos)
        pos += 2 * c.order
    ctx["cascades"] = [{"order": c.order, "corner": c.corner, "offset": o} for c, o in zip(design.filters, offsets)]
    prefilters = []
    for rf in design.reference_filters:
        prefilters.append({"order": rf.order, "corner": rf.corner, "offset": pos,
                           "coefficients": [c_name(f) for f, _ in rf.coefficients],
                           "coefficient_list": ", ".join(f"p->{c_name(f)}" for f, _ in rf.coefficients)})
        pos += rf.n_values
    ctx["prefilters"] = prefilters
    ctx["nfilter"] = pos
    ctx["max_prefilter"] = max([rf.order for rf in design.reference_filters] or [0]) + 1
    ctx["max_prefilter_square"] = ctx["max_prefilter"] ** 2
    ctx["max_squarings"] = MAX_SQUARINGS
    ctx["max_expm_norm"] = f"{2 ** MAX_SQUARINGS // 2:d}"
    filt_offsets, pos = [], 0
    for f in design.filters:
        filt_offsets.append(pos)
        pos += f.order
    ctx["filters"] = [{"meas": f.meas, "order": f.order, "offset": o, "cascade": k, "at": f"{o} + " if o else ""}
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
    # a setpoint outside the declared range of the output's state is not usable (held, REJECTED)
    ranges = _output_ranges(m)
    if refs:
        for r in refs:
            r["usable"] = _range_condition(ranges.get(r["output"]), real)
        ctx["ref_usable"] = []
    else:
        outputs = [o.name for o in m.outputs]
        ctx["ref_usable"] = [{"col": c, "cond": _range_condition(ranges.get(outputs.index(sig.signal)), real)}
                             for c, sig in enumerate(law.references) if sig.order == 0]
        ctx["ref_usable"] = [r for r in ctx["ref_usable"] if r["cond"]]
    if refs:
        ctx["outputs_body"] = _outputs_body(m, real, real_t)
        return [ctx["outputs_body"]]
    return []


def _step_tail(ctx: dict, design: EstimatorDesign, real: str, lit) -> None:
    """What every step has, into `ctx`: the valve overlaps, the members the invariant holds finite,
    the params the law receives (its own step gains, a schedule's mixture), the counts' and the
    gates' constants, the measurement checks."""
    m, law = design.model, design.law
    ctx["overlaps"] = [{"index": j, "field": c_name(f), "band": c_name(bf), "name": m.inputs[j].name}
                       for j, f, _, bf, _ in design.overlaps]
    # the members the invariant holds finite (beyond z and P, which it bounds)
    ctx["finite_members"] = [(member, size) for member, size, _ in state_layout(design)
                             if member in FINITE_MEMBERS]
    ctx["real_max"] = real_max(real)
    ctx.setdefault("projections", [])
    ctx.setdefault("law_params", [])
    # the gains _step runs where the model gives step_poles, or its schedule's mixture
    ctx["law_params"] += [{"field": c_name(g), "src": f"p->{c_name(sg)}"} for g, sg in law.step_overrides]
    ctx["schedule_t"] = []
    if law.schedule_gains:
        ctx["schedule_t"], mixed = schedule_terms(design, lit, "s->z[{}]", "sched_t[{}]")
        ctx["law_params"] += [{"field": c_name(str(g.sym)), "src": src} for g, src in zip(law.gains, mixed)]
    ctx["never_seen"] = lit(NEVER_SEEN)
    ctx["steady_stds"] = f"{STEADY_STDS:g}"
    ctx["steady_s2"] = lit(STEADY_STDS ** 2)
    ctx["hold"] = c_name(design.parameter_hold[0]) if design.parameter_hold else None
    ctx["resets"] = [c_name(f) for f, _ in design.resets]
    ctx["fallbacks"] = [_fallback_context(fb, design, lit) for fb in design.fallbacks]
    ctx["meas_checks"] = _measurement_checks(design, real)
    # the sensors of an estimated quantity as it is (a reach: reset only to a reading within it) and the
    # others (reset after a run of steady innovations)
    ctx["direct_of"] = [-1 if c["direct"] is None else c["direct"] for c in ctx["meas_checks"]]
    ctx["reach_sensors"] = [c for c in ctx["meas_checks"] if c["direct"] is not None]
    ctx["reach_stds"] = f"{REACH_STDS:g}"
    ctx["reach_s2"] = lit(REACH_STDS ** 2)
    ctx["reach_cap_of"] = [lit(0.0) if cap is None else lit(cap) for cap in reach_caps(design)]
    # per measurement with a reach: REACH_STDS x the scale of its quantity (the widening per scaled std)
    for c in ctx["reach_sensors"]:
        j = c["direct"]
        c["unit"] = lit(REACH_STDS * design.z_scale[j])
        q = c_name(design.process_noise[j][0]) if design.process_noise and design.process_noise[j][0] else None
        # the process noise's REACH_STDS stds over a sample, squared, in the quantity's unit
        c["noise2"] = f"({lit(REACH_STDS)} * p->{q}) * ({lit(REACH_STDS)} * p->{q}) * p->T_s" if q else lit(0.0)
        # how far the quantity may move in a sample: its rate's bound over T_s, else the cap
        c["sample_bound"] = f"{c['rate']} * p->T_s" if c["rate"] is not None else c["cap"]
    ctx["offset_sensors"] = [c for c in ctx["meas_checks"] if c["direct"] is None] if design.kind == "ekf" else []
    ctx["derived_update"] = ""      # c.code fills it: the derived[] terms of the estimated parameters
    ctx["law_p"] = "&law_p" if ctx["law_params"] else "p"


def schedule_terms(design: EstimatorDesign, lit, z_of: str, t_of: str):
    """The schedule in C: per scheduled parameter {"z": its estimate, "lo": its min, "span": max -
    min}, and per gain of the law's `gains` the mixture of the corners' fields (`t_of` names the clamped
    position t_i in [0, 1]; corner k weighs the product of t_i where bit i of k is set, else 1 - t_i,
    multiplied left to right as `casadi.function.schedule_gains` does)."""
    law = design.law
    sc = law.model.controller.schedule
    estimated = {name: (i, lo, hi) for name, i, lo, hi in design.parameters_estimated}
    ts = [{"z": z_of.format(i), "lo": lit(lo), "span": lit(hi - lo)}
          for i, lo, hi in (estimated[name] for name in sc.over)]
    one = lit(1.0)
    mixed = []
    for j in range(len(law.gains)):
        terms = []
        for k, corner in enumerate(law.schedule_gains):
            factors = [t_of.format(i) if k >> i & 1 else f"({one} - {t_of.format(i)})" for i in range(len(sc.over))]
            terms.append(" * ".join(factors + [f"p->{c_name(corner[j].sym)}"]))
        mixed.append(" + ".join(terms))
    return ts, mixed


def _measurement_checks(design: EstimatorDesign, real: str) -> list[dict]:
    """Per measurement: the C condition under which reading `v` is plausible (inside the physical
    range of the state it measures as it is, widened by its gate x noise for the EKF, by
    FILTER_RANGE_MARGIN of the span or 10 noise stds for the filters), the z index it gives directly
    (EKF) and the sensor's reset plan."""
    out = []
    reach = reach_plan(design)
    for i, (mm, rng) in enumerate(zip(design.measurements, design.plausible)):
        if design.kind == "ekf":
            margin = f"p->{c_name(design.gates[i][0])} * p->{c_name(design.meas_noise[i][0])}"
        else:
            span = rng[1] - rng[0] if rng is not None and None not in rng else 0.0
            width = max(FILTER_RANGE_MARGIN * span, 10 * (mm.noise or 0.0))
            margin = real_literal(width, real) if width > 0 else ""
        plausible = _range_condition(rng, real, margin=margin)
        plan = reach[i]
        entry = {"index": i, "name": mm.name, "plausible": plausible, "direct": plan["z_index"]}
        if plan["z_index"] is not None:
            entry.update(rate=None if plan["rate_bound"] is None else real_literal(plan["rate_bound"], real),
                         cap=real_literal(plan["cap"], real))
        out.append(entry)
    return out


def direct_indices(design: EstimatorDesign) -> list[int | None]:
    """Per measurement the z index of the quantity it measures as it is (EKF), else None."""
    out: list[int | None] = [None] * len(design.measurements)
    for j, i in enumerate(design.z_from_meas if design.kind == "ekf" else ()):
        if i is not None:
            out[i] = j
    return out


def reach_plan(design: EstimatorDesign) -> list[dict]:
    """Per measurement how `<name>_step` decides a reset (manifest, report and the C): a sensor of an
    estimated quantity as it is has a reach (the quantity and its z index, the declared bound of its
    rate [its unit per second] or None where nothing bounds it, the reach's cap: REACH_SPANS of the
    quantity's domain, REACH_SCALES of its scale where the domain is open); another resets after a
    steady innovation (quantity, z index and cap None)."""
    bounds = z_bounds(design)
    out = []
    for mm, j in zip(design.measurements, direct_indices(design)):
        entry = {"measurement": mm.name, "quantity": None, "z_index": j, "rate_bound": None, "cap": None}
        if j is not None:
            lo, hi = bounds[j]
            entry.update(quantity=design.z_names[j], rate_bound=design.rate_bounds[j] if design.rate_bounds else None,
                         cap=REACH_SPANS * (hi - lo) if lo is not None and hi is not None
                         else REACH_SCALES * design.z_scale[j])
        out.append(entry)
    return out


def reach_caps(design: EstimatorDesign) -> list[float | None]:
    """Per measurement the largest reach it keeps (`reach_plan`), None for a sensor without one."""
    return [r["cap"] for r in reach_plan(design)]


def reach_bound(design: EstimatorDesign) -> float:
    """The largest reach of any sensor: the invariant's bound of every entry of `reach`."""
    return max(c for c in reach_caps(design) if c is not None)


def phi_pattern(jac) -> list[list[int]]:
    """Per row of Phi = d z(T) / d z(0): the columns that can be nonzero, the reflexive transitive
    closure of the Jacobian's structural nonzeros (row i depends on k where A[i][k] != 0)."""
    n = len(jac)
    direct = [{k for k, a in enumerate(row) if a != 0} for row in jac]
    out = []
    for i in range(n):
        seen, todo = {i}, [i]
        while todo:
            for k in direct[todo.pop()] - seen:
                seen.add(k)
                todo.append(k)
        out.append(sorted(seen))
    return out


def _output_ranges(m) -> dict[int, tuple[float | None, float | None]]:
    """Output index -> the declared range of the state it is (outputs that are one state with a range)."""
    inline = inline_definitions(m.definitions)
    states = {s.sym: s for s in m.states}
    out = {}
    for k, o in enumerate(m.outputs):
        e = sympy.sympify(o.expr).xreplace(inline)
        st = states.get(e)
        if st is not None and (st.min is not None or st.max is not None):
            out[k] = (st.min, st.max)
    return out


def _range_condition(rng, real: str, var: str = "v", margin: str = "") -> str | None:
    """C condition: `var` inside [min - margin, max + margin] (either bound may be None)."""
    if rng is None:
        return None
    lo, hi = rng
    terms = []
    if lo is not None:
        terms.append(f"isgreaterequal({var}, {real_literal(lo, real)}{' - ' + margin if margin else ''})")
    if hi is not None:
        terms.append(f"islessequal({var}, {real_literal(hi, real)}{' + ' + margin if margin else ''})")
    return " && ".join(terms) or None


def _outputs_body(m, real: str, real_t: str) -> str:
    """y = h(x) through the model's definitions (for the reference filters' initial value)."""
    return _function_body(m, real, real_t, [(st.sym, f"synth__x[{i}]") for i, st in enumerate(m.states)],
                          [(f"synth__y[{i}]", o.expr) for i, o in enumerate(m.outputs)],
                          [(d.sym, d.expr) for d in m.definitions])
