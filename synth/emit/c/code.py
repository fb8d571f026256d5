"""C emitter: ControlLaw -> {"<name>.h": ..., "<name>.c": ...} for firmware.

The Python side plans every statement (definitions as named locals, if/else
groups, CSE, branch choice, saturation, fallbacks); the templates in
`templates/` only lay them out.  The generated function is C99, reentrant,
heap- and global-free, and returns a status bitmask (see `STATUS`).

Example:
    >>> from synth import api
    >>> files = emit_c(api.derive_law(api.analyze(api.load_model("examples/hydraulic_cylinder.yaml"))))  # doctest: +SKIP
    >>> sorted(files)  # doctest: +SKIP
    ['hydraulic_cylinder.c', 'hydraulic_cylinder.h']
"""
from __future__ import annotations

import math
from collections import ChainMap

import numpy as np
import sympy

from synth.emit.c.costs import Counts, cost_lines, operation_counts
from synth.emit.c.params import ParameterLift
from synth.emit.c.printer import GUARDS, MATH, CPrinter, c_name, limit_literals, real_literal, used_guards
from synth.emit.c.statements import Scope, hoist
from synth.emit.templating import render
from synth.errors import BuildError
from synth.symbolic.branches import Atom
from synth.symbolic.domain import sample
from synth.symbolic.contract import (SINGULAR_FLOOR, SINGULAR_LIMIT, SINGULAR_TOL, STATUS,  # noqa: F401
                                     fallback_value)
from synth.symbolic.interface import Interface  # noqa: F401 (the emitters read it here)
from synth.symbolic.estimator import cascade_coefficients, estimator_of, prefilter_matrices
from synth.symbolic.special_functions import erfc_
from synth.symbolic.law import BlockLaw, ControlLaw, per_law
from synth.symbolic.numeric import Points
from synth.model.quantities import QuantityUnits

def emit_c(law: ControlLaw, real: str = "double") -> dict[str, str]:
    """Header and source of the controller; `real` is "double" or "float".

    Example:
        >>> from synth import analyze, derive_law, load_model
        >>> files = emit_c(derive_law(analyze(load_model("tests/models/pendulum.yaml"))), "float")
        >>> "typedef float pendulum_real_t;" in files["pendulum.h"]
        True
    """
    if real not in SINGULAR_LIMIT:
        raise ValueError(f"real must be 'double' or 'float', not {real!r}")
    return dict(_emitted_c(law, real)[0])


def _emitted_c(law: ControlLaw, real: str) -> tuple[dict[str, str], dict[str, Counts]]:
    """The C of `law` in `real` and its operation counts, emitted once."""
    emitted = _emitted(law)
    if real not in emitted:
        emitted[real] = _emit_c(law, real)
    return emitted[real]


@per_law(8)
def _emitted(law: ControlLaw) -> dict[str, tuple[dict[str, str], dict[str, Counts]]]:
    """The C already emitted for this law and its operation counts, per real type (a build, its
    checks, its manifest and report and each scenario's simulation ask for the same)."""
    return {}


def _emit_c(law: ControlLaw, real: str) -> tuple[dict[str, str], dict[str, Counts]]:
    name = law.model.name
    context = _prepare(law, real)
    design = estimator_of(law)
    context["step"] = None
    context["filter"] = []
    context["overlap_checks"] = []
    if design is not None:
        from synth.emit.c.estimator import step_context, step_pieces
        step = step_context(design, real, context["real_t"])
        context["step"] = step
        for o in step["overlaps"]:      # the input's limits the compensated command is clipped to
            o["limit_max"] = context["inputs"][o["index"]]["max"] is not None
            o["limit_min"] = context["inputs"][o["index"]]["min"] is not None
        context["step_bits"] = context["control_bits"] + sum(bit for _, bit, _ in step["step_status"])
        context.update({k: step[k] for k in ("half", "two", "six", "eighty", "eps")})
        context["guards"] = tuple(sorted(set(context["guards"]) | set(step["step_guards"])))
        defaults = dict((f, v) for f, v, _ in design.parameters())
        values = []
        for c in design.filters:
            phi, gamma = cascade_coefficients(defaults[c.corner], defaults["T_s"], c.order)
            values += [real_literal(v, real) for v in list(phi) + list(gamma)]
        for rf in design.reference_filters:
            phi, gamma = prefilter_matrices(defaults[rf.corner], [v for _, v in rf.coefficients], defaults["T_s"])
            values += [real_literal(v, real) for v in list(phi.ravel()) + list(gamma)]
        context["filter"] = values
        context["estimator_checks"] = _tuning_checks(design)
        context["sample_time_range"] = [real_literal(design.sample_time / SAMPLE_TIME_FACTOR, real),
                                        real_literal(design.sample_time * SAMPLE_TIME_FACTOR, real)]
        context["overlap_checks"] = [
            {"overlap": c_name(f), "band": c_name(bf), "positive_band": True,
             "span": real_literal(min(abs(b) for b in bounds), real)}
            for j, f, _, bf, _ in design.overlaps
            for bounds in [[b for b in (law.model.inputs[j].min, law.model.inputs[j].max) if b is not None]]
            if bounds]
        # _step's copy of the params for the law: the estimated parameters, and the derived[]
        # terms that depend on them recomputed (not the whole _params_update)
        estimated = {sympy.Symbol(n, real=True) for n, *_ in design.parameters_estimated}
        picked = [(k, e) for k, (_, e) in enumerate(_lifted(law)[0].derived) if e.free_symbols & estimated]
        step["derived_update"] = _derived_assignments(law, picked, real, context["real_t"]) if picked else ""
        step["pieces"] = step_pieces(design, step)
        step["invariant"] = _invariant_clauses(step, design, real, name.upper())
    source = render("c/c_source.c.j2", **context)
    # the header's table of operation counts is read from the source and the header's own macros
    bare = render("c/c_header.h.j2", **context, cost_lines=[])
    counts = operation_counts(source + bare, public_functions(law))
    return ({f"{name}.h": render("c/c_header.h.j2", **context, cost_lines=cost_lines(counts)), f"{name}.c": source},
            counts)


def public_functions(law: ControlLaw) -> tuple[str, ...]:
    """The functions the header declares for firmware, in the header's order."""
    name = law.model.name
    step = (f"{name}_init", f"{name}_step") if estimator_of(law) is not None else ()
    return (f"{name}_params_update", f"{name}_control") + step


def operation_costs(law: ControlLaw, real: str = "double") -> dict[str, Counts]:
    """The operation counts of one call of each public function of the C in `real` (`emit.c.costs`):
    those the header's table shows, counted once with the C."""
    return dict(_emitted_c(law, real)[1])


def _prepare(law: ControlLaw, real: str) -> dict:
    m = law.model
    iface = Interface.of(law)
    units = QuantityUnits(m)
    real_t = f"{m.name}_real_t"
    names: dict[sympy.Symbol, str] = {}
    loads: list[tuple[sympy.Symbol, str]] = []
    for k, s in enumerate(m.states):
        loads.append((s.sym, f"x[{k}]"))
    for k, sig in enumerate(law.references):
        loads.append((sig.sym, f"ref[{k}]"))
    for k, sig in enumerate(law.disturbances):
        loads.append((sig.sym, f"dist[{k}]"))
    for p in iface.params:
        loads.append((sympy.Symbol(p.field, real=True), f"p->{c_name(p.field)}"))
    lift, definitions, blocks = _lifted(law)
    for k, (sym, _) in enumerate(lift.derived):
        loads.append((sym, f"p->derived[{k}]"))
    for sym, _ in definitions:
        names[sym] = c_name(str(sym))
    for block in blocks:
        for br in block.branches:
            names.update({sym: c_name(str(sym)) for sym, _ in br.definitions})
    for u in m.inputs:
        names[u.sym] = c_name(u.name)
    for sym, _ in loads:
        names[sym] = c_name(str(sym))
    # Parameters are read where they are used (p->m_ta), not copied into locals at the top:
    # a call such as exp() may, for all the compiler knows, change *p, so locals loaded before it
    # would be kept across it in spilled registers (about 2 instructions each per call).
    params = {sym: src for sym, src in loads if src.startswith("p->")}
    names.update(params)
    printer = CPrinter(names, real)
    body = Scope(printer, real_t, indent=2)

    needed = _needed_symbols(blocks, definitions)
    defs = [(s, e) for s, e in definitions if s in needed]
    early_defs = _calls_first(defs, {sym for sym, src in loads if sym in needed and sym not in params})
    early_syms = set().union(*(e.free_symbols for _, e in early_defs)) if early_defs else set()
    loaded = {src: names[sym] for sym, src in loads if sym in needed and sym not in params}
    load_of = {src: sym for sym, src in loads}
    load_lines = [f"    const {real_t} {name} = {src};" for src, name in loaded.items()
                  if load_of[src] not in early_syms]
    # The definitions that call a library function (the friction's exp) come first, with only the
    # inputs they need loaded: nothing else is live across the call, so nothing is spilled to
    # the stack and read back (about 28 instructions of the cylinder's 253).
    early = Scope(printer, real_t, indent=1, counter=body.counter)
    for src, name_ in loaded.items():
        if load_of[src] in early_syms:
            early.line(f"const {real_t} {name_} = {src};")
    early.define(early_defs)
    body.define([d for d in defs if d not in early_defs])
    base = sample(m, count=32, typical=True) if any(len(b.inputs) == 1 and len(b.branches) == 2 for b in blocks) else None
    for b, block in enumerate(blocks):
        _block(body, law, b, block, real, m.name, _sign_of_gain(law, b, base))
    update, derived_values = _params_update(law, lift.derived, real, real_t)
    lit = lambda v: real_literal(v, real)  # noqa: E731
    inputs = [dict(zip(("min", "max", "fallback"), limit_literals(lo, hi, fallback_value(lo, hi), real)),
                   name=n, c=c_name(n), index=j,
                   exact=dict(zip(("min", "max"), (None if v is None else exact_decimal(v, real)
                                                   for v in limit_literals(lo, hi, 0.0, real)[:2]))),
                   on_singular=None if iface.on_singular[j] is None else
                   limit_literals(lo, hi, iface.on_singular[j], real)[2])
              for j, (n, lo, hi) in enumerate(iface.inputs)]
    source = "\n".join(body.lines)
    # The probe reads the locals where there are some, so every input is loaded once.
    arguments = [loaded.get(f"{a}[{k}]", f"{a}[{k}]") for a, n in
                 (("x", len(m.states)), ("ref", len(law.references)), ("dist", len(law.disturbances)))
                 for k in range(n)]
    return {
        "name": m.name, "NAME": m.name.upper(), "real": real, "real_t": real_t,
        "description": m.description, "iface": iface, "inputs": inputs,
        "x_notes": [_note(s.description, units.of(s.name)) for s in m.states],
        "u_notes": [_note(u.description, units.of(u.name)) for u in m.inputs],
        "ref_notes": [_note("", units.derivative(signal, order)) for signal, order in iface.ref],
        "dist_notes": [_note("", units.derivative(signal, order)) for signal, order in iface.dist],
        "status": STATUS, "control_bits": sum(bit for _, bit, _ in STATUS), "tol": lit(SINGULAR_TOL[real]), "limit": lit(SINGULAR_LIMIT[real]),
        "floor": lit(SINGULAR_FLOOR[real]),
        "zero": lit(0.0), "one": lit(1.0),
        "params": [{"name": c_name(p.field), "value": lit(p.value), "comment": comment,
                    "probe": f"(p->{c_name(p.field)} - p->{c_name(p.field)})"}
                   for p, comment in zip(iface.params, _param_comments(law))],
        "input_sum": " + ".join(arguments),
        "input_probe": "(" + " + ".join(f"({a} - {a})" for a in arguments) + ")",
        "early": "\n".join(early.lines), "loads": "\n".join(load_lines), "body": source,
        "guards": used_guards(source + "\n" + update + "\n" + "\n".join(early.lines)),
        "suffix": "f" if real == "float" else "", "update": update,
        "derived": [{"value": v, "expr": sympy.sstr(e).replace("*/", "* /"), "sep": "," if k < len(lift.derived) - 1 else ""}
                    for k, (v, (_, e)) in enumerate(zip(derived_values, lift.derived))],
        "uses_solve": f"{m.name}_solve(" in source,
        "fabs": "fabsf" if real == "float" else "fabs",
        "max_block": max(len(b.inputs) for b in law.blocks),
        "blocks": [{"outputs": [m.outputs[i].name for i in b.outputs],
                    "inputs": [m.inputs[j].name for j in b.inputs],
                    "conditions": [br.condition for br in b.branches]} for b in law.blocks],
    }


def _invariant_clauses(step: dict, design, real: str, NAME: str) -> list[str]:
    """The ACSL clauses of `<name>_invariant(s)`: what every state _init and _step leave satisfies
    (the bounds _keep tests, the counts _count bounds), limits as their literals' exact values."""
    from synth.emit.c.estimator import COUNT_MEMBERS, reach_bound, z_bounds
    exact = lambda v: exact_decimal(real_literal(v, real), real)  # noqa: E731
    out = []
    n = f"{NAME}_NZ"
    if step["kind"] == "ekf":
        for i, (lo, hi) in enumerate(z_bounds(design)):
            clause = f"\\is_finite(s->z[{i}])"
            if lo is not None:
                clause += f" && {exact(lo)} <= s->z[{i}]"
            if hi is not None:
                clause += f" && s->z[{i}] <= {exact(hi)}"
            out.append(clause)
        vmin, vmax = exact_decimal(step["var_min"], real), exact_decimal(step["var_max"], real)
        out.append(f"\\forall integer i; 0 <= i < {n} * {n} ==> \\is_finite(s->P[i]) && "
                   f"-{vmax} <= s->P[i] <= {vmax}")
        out.append(f"\\forall integer i; 0 <= i < {n} ==> {vmin} <= s->P[i * ({n} + 1)]")
    for member, size in step["finite_members"]:
        out.append(f"\\forall integer i; 0 <= i < {size} ==> \\is_finite(s->{member}[i])")
    never = exact_decimal(step["never_seen"], real)
    for member, size, _ in step["layout"]:
        if member in COUNT_MEMBERS:
            out.append(f"\\forall integer i; 0 <= i < {size} ==> 0.0 <= s->{member}[i] <= {never}")
        if member == "reach":
            most = exact(reach_bound(design))
            out.append(f"\\forall integer i; 0 <= i < {size} ==> 0.0 <= s->reach[i] <= {most}")
    return out


def exact_decimal(literal: str, real: str) -> str:
    """The exact decimal value of a C literal of `real` (as ACSL, which reads 0.1 as the real
    number, must be given a limit to compare it with the stored value)."""
    import decimal
    value = float(literal.rstrip("f"))
    if real == "float":
        value = float(np.float32(value))
    text = format(decimal.Decimal(value), "f")
    return text if "." in text else text + ".0"


#: `<name>_step`'s sample time T_s is accepted within this factor of the design's (either way): beyond,
#: its prediction and reaches are not the machine's (a T_s of 1e-30 s froze the estimate while the
#: machine moved 30 mm, and no reach grew)
SAMPLE_TIME_FACTOR = 100.0


def _tuning_checks(design) -> list[dict]:
    """params_update's tests of the estimator's tuning: (field, strict) -- strict means > 0, else >= 0."""
    out = [{"field": "T_s", "strict": True}]
    out += [{"field": c_name(f), "strict": False} for f, _ in design.process_noise]
    out += [{"field": c_name(f), "strict": True} for f, _ in design.initial_std + design.meas_noise]
    out += [{"field": c_name(f), "strict": True} for f, _ in design.gates + design.resets]
    if design.parameter_hold:
        out.append({"field": c_name(design.parameter_hold[0]), "strict": False})
    for fb in design.fallbacks:
        out += [{"field": c_name(f), "strict": True} for f in (fb.after_field, fb.rate_field) if f]
    # a prefilter's coefficients may take any finite value (a wrong one shows in its matrices)
    for _, f, _, bf, _ in design.overlaps:
        out += [{"field": c_name(f), "strict": False}, {"field": c_name(bf), "strict": False}]
    return out


def _note(description: str, unit: str) -> str:
    """A C comment of a quantity: its description and unit (empty where neither is known)."""
    text = ", ".join(x for x in (description, f"[{unit}]" if unit else "") if x).replace("*/", "* /")
    return f"  /* {text} */" if text else ""


def _param_comments(law: ControlLaw) -> list[str]:
    q = QuantityUnits(law.model)
    degree = {o.name: o.relative_degree for o in law.analysis.outputs}
    comments = [", ".join(x for x in (p.description, f"[{q.of(p.name)}]" if q.of(p.name) else "") if x)
                for p in law.model.parameters]
    comments += [f"gain c{g.order} of output {g.output}{q.bracket(q.gain(g.order, degree[g.output]))}"
                 for g in law.gains]
    comments += [f"gain c{g.order} of output {g.output} in <name>_step (step_poles)"
                 f"{q.bracket(q.gain(g.order, degree[g.output]))}".replace("<name>", law.model.name)
                 for g in law.step_gains]
    corners = law.schedule_corner
    comments += [f"gain c{g.order} of output {g.output} in <name>_step at the schedule's corner "
                 f"{corners[str(g.sym)]}{q.bracket(q.gain(g.order, degree[g.output]))}".replace("<name>", law.model.name)
                 for corner in law.schedule_gains for g in corner]
    comments += [f"std of the estimate of {f.state}: its jumps taken in expectation (0: plain; set by "
                 f"<name>_step)".replace("<name>", law.model.name) for f in law.jump_fields]
    design = estimator_of(law)
    if design is not None:
        comments += [c.replace("<name>", law.model.name) for _, _, c in design.parameters()]
    return [c.replace("*/", "* /") for c in comments]


def guard_source(real_t: str, real: str, guards=GUARDS) -> str:
    """C definitions of the guarded operations (templates/c_guards.j2), for code printed outside a model."""
    return render("c/c_guards.j2", guards=guards, real_t=real_t, zero=real_literal(0.0, real),
                  one=real_literal(1.0, real), suffix="f" if real == "float" else "")


def _derived_assignments(law: ControlLaw, entries, real: str, real_t: str) -> str:
    """Statements `p->derived[k] = <term>` for the (k, term) entries, reading the parameters from p."""
    m = law.model
    names = {p.sym: c_name(p.name) for p in m.parameters}
    scope = Scope(CPrinter(names, real), real_t, indent=1)
    used = set().union(*(e.free_symbols for _, e in entries)) if entries else set()
    for p in m.parameters:
        if p.sym in used:
            scope.line(f"const {real_t} {names[p.sym]} = p->{c_name(p.name)};")
    scope.assign([(f"p->derived[{k}]", e) for k, e in entries], [False] * len(entries))
    return "\n".join(scope.lines)


def _params_update(law: ControlLaw, derived, real: str, real_t: str) -> tuple[str, list[str]]:
    """The body of <name>_params_update() and the derived values at the model's parameters (literals)."""
    m = law.model
    body = _derived_assignments(law, [(k, e) for k, (_, e) in enumerate(derived)], real, real_t)
    values = []
    for sym, e in derived:
        value = complex(e.xreplace(m.parameter_values).evalf(30))
        if value.imag != 0 or not math.isfinite(value.real):
            raise BuildError(f"the parameter values make {sympy.sstr(e)} (a constant of the law) not finite",
                             **m.where("parameters"))
        values.append(real_literal(value.real, real))
    return body, values


@per_law()
def _lifted(law: ControlLaw):
    """The law's definitions and blocks with parameter-only subexpressions lifted (c.params); the C,
    manifest and report emitters of one build all need it."""
    lift = ParameterLift({p.sym for p in law.model.parameters})
    definitions = [(s, lift(e)) for s, e in law.definitions]
    blocks = [lift.block(block) for block in law.blocks]
    return lift, definitions, blocks


def derived_terms(law: ControlLaw) -> list[tuple[sympy.Symbol, sympy.Expr]]:
    """The parameter-only terms kept in `derived[]` of the params struct, in field order."""
    return list(_lifted(law)[0].derived)


def params_buffer(law: ControlLaw, values=None, dtype=np.float64) -> np.ndarray:
    """A `<name>_params_t` as an array: `values` (default: the model's) in the fields, `derived[]`,
    the filter coefficients and `valid` still zero (`<name>_params_update` fills them)."""
    iface = Interface.of(law)
    values = [f.value for f in iface.params] if values is None else list(values)
    n_derived = len(derived_terms(law))
    design = estimator_of(law)
    n_filter = design.n_filter_values if design is not None else 0
    n_valid = 1 if design is not None else 0      # the step's `valid`, written by params_update
    buf = np.zeros(len(iface.params) + n_derived + n_filter + n_valid, dtype=dtype)
    buf[:len(iface.params)] = values
    return buf


def params_update_function(dll, law: ControlLaw):
    """The library's `<name>_params_update` (ctypes: a pointer to the params array in, status out)."""
    import ctypes
    update = getattr(dll, f"{law.model.name}_params_update")
    update.argtypes = [ctypes.c_void_p]
    update.restype = ctypes.c_int
    return update


def params_struct(dll, law: ControlLaw, values=None, dtype=np.float64) -> np.ndarray:
    """A `<name>_params_t` for the compiled C of `law` (ctypes callers): `values` (default: the
    model's) in the fields, then `derived[]` filled by the library's own `<name>_params_update`."""
    buf = params_buffer(law, values, dtype)
    params_update_function(dll, law)(buf.ctypes.data)
    return buf


def _sign_of_gain(law: ControlLaw, b: int, base) -> str | None:
    """'positive'/'negative' when block b has one input u, two branches u >= 0 / u < 0, and its
    gain a has that sign on both branches at 3/4 of the points where the plant usually is (the
    sampling domain around the nominal values and the scenarios' initial states, `sample(typical=True)`:
    a declared range says what the machine may see, not where it works).

    Only the order in which the branches are tried depends on it (every branch still checks
    its own condition), so a sign that is wrong at some points costs time, never correctness.
    For the cylinder, a > 0 wherever both chamber pressures lie between pt and p0."""
    block = law.blocks[b]
    if len(block.inputs) != 1 or len(block.branches) != 2 or not block.rhs_shared:
        return None
    u = law.model.inputs[block.inputs[0]].sym
    sides = [(br.sides.atoms, br.sides.values) for br in block.branches]
    if sides != [((Atom(u),), (True,)), ((Atom(u),), (False,))]:
        return None
    values = []
    for br in block.branches:
        pts = Points(ChainMap(dict(br.definitions), dict(law.definitions)), base)
        with np.errstate(all="ignore"):
            values.append(pts.value(br.matrix[0, 0]))
    a = np.concatenate(values)
    for sign, name in ((1, "positive"), (-1, "negative")):
        if np.mean(np.sign(a) == sign) >= 0.75:
            return name
    return None


#: functions that are library calls in the generated C: the printer's math.h table (sqrt, fabs and
#: copysign, instructions, are not in it)
_CALLS = tuple(erfc_ if name == "erfc_" else getattr(sympy, name) for name in MATH)


def _calls_first(defs, inputs: set) -> list:
    """The definitions (with the ones they depend on) that call a library function, when they need
    fewer than all of the loaded inputs: the C computes them before loading the others."""
    by_sym = dict(defs)
    calls = [s for s, e in defs if any(e.atoms(f) for f in _CALLS)]
    if not calls:
        return []
    chosen = set()
    todo = list(calls)
    while todo:
        sym = todo.pop()
        if sym in chosen:
            continue
        chosen.add(sym)
        todo.extend(d for d in by_sym[sym].free_symbols if d in by_sym)
    early = [(s, e) for s, e in defs if s in chosen]
    used = set().union(*(e.free_symbols for _, e in early)) & inputs
    if len(used) >= len(inputs):
        return []
    return early


def _needed_symbols(blocks, definitions) -> set:
    exprs = []
    for block in blocks:
        for br in block.branches:
            exprs += list(br.matrix) + list(br.rhs) + [e for _, e in br.definitions]
            exprs += [a.g for a in br.sides.atoms]
    needed = set().union(*(e.free_symbols for e in exprs))
    for sym, expr in reversed(definitions):
        if sym in needed:
            needed |= expr.free_symbols
    return needed


def _block(body: Scope, law: ControlLaw, b: int, block: BlockLaw, real: str, name: str,
           predict: str | None = None) -> None:
    """One block of the law in C: its shared terms, per branch the solve of A u = w with its sign
    conditions and clips (`_solve_one`, `_solve_system`), the branches in the order the sign of w
    suggests where `predict` gives it (`_lay_out`), and the fallback's status (`_fallback`)."""
    m = law.model
    k = len(block.inputs)
    fabs = "fabsf" if real == "float" else "fabs"
    outs = ", ".join(m.outputs[i].name for i in block.outputs)
    ins = ", ".join(m.inputs[j].name for j in block.inputs)
    body.line("")
    body.line(f"/* block {b}: outputs {outs}; inputs {ins} */")
    # Generated locals carry "synth__": model names cannot contain "__", so they never clash.
    solved, failed = f"synth__solved{b}", f"synth__failed{b}"
    body.line(f"int {solved} = 0;")
    # why a branch's solution was refused: STATUS_DOMAIN (NaN terms) or STATUS_SINGULAR, or'd
    body.line(f"int {failed} = 0;")
    # the fallback first: a branch that solves overwrites it, so u is written on every path
    # (visibly to a static analyser, which cannot tie `solved` to the stores)
    body.line(" ".join(f"u[{j}] = {name.upper()}_FALLBACK_{m.inputs[j].name};" for j in block.inputs))
    rhs_names = [f"synth__w{b}_{r}" for r in range(k)]
    # Branch-local definitions (a1, a2) get a distinct symbol per branch so that
    # common subexpressions across branches never mix them up; they print alike.
    renames = [{sym: sympy.Symbol(f"synth__b{n}_{sym}", real=True) for sym, _ in br.definitions}
               for n, br in enumerate(block.branches)]
    for mapping in renames:
        body.printer.names.update({new: body.printer.names[old] for old, new in mapping.items()})
    pieces = [[e.xreplace(mapping) for e in list(br.matrix) + ([] if block.rhs_shared else list(br.rhs))]
              for br, mapping in zip(block.branches, renames)]
    shared, before, per_branch = hoist(pieces, [set(mp.values()) for mp in renames], f"synth__h{b}_",
                                       block.branches[0].rhs if block.rhs_shared else ())
    body.declare(shared)
    for name_w, expr in zip(rhs_names, before):
        body.line(f"const {body.real} {name_w} = {body.c(expr)};")
    NAME = name.upper()
    codes = []
    for n, br in enumerate(block.branches):
        # a predicted block lays its branches out one level deeper (inside the test of w's sign)
        scope = body.sub() if predict is None else body.sub().sub()
        scope.define(list(br.definitions))
        reduced, temps = per_branch[n]
        matrix, rhs = reduced[:k * k], reduced[k * k:]
        if not block.rhs_shared:
            scope.assign(list(zip(rhs_names, rhs)), available=temps)
        cand = [c_name(m.inputs[j].name) for j in block.inputs]
        cond = " && ".join(f"{_c_side(scope, a.g, v)}" for a, v in zip(br.sides.atoms, br.sides.values)) or "1"
        stores = " ".join(f"u[{j}] = {c};" for j, c in zip(block.inputs, cand)) + _clips(m, block, br, name)
        # u stored only when finite: a side no limit clips is tested against LIMIT (visibly to an
        # analyser; |w| < LIMIT |a| bounds it too, but only relationally)
        open_sides = [t for j, c in zip(block.inputs, cand) for t in
                      ([f"isgreater({c}, -{NAME}_SINGULAR_LIMIT) != 0"] if m.inputs[j].min is None else []) +
                      ([f"isless({c}, {NAME}_SINGULAR_LIMIT) != 0"] if m.inputs[j].max is None else [])]
        take = f"{{ {stores} {solved} = 1; }}" if cond == "1" else f"if ({cond}) {{ {stores} {solved} = 1; }}"
        if k == 1 and open_sides:
            take = f"if ({' && '.join(open_sides)}) {{ {take} }} else {{ {failed} |= {NAME}_STATUS_SINGULAR; }}"
        if k == 1:
            _solve_one(scope, f"synth__a{b}", matrix[0], temps, rhs_names[0], cand[0], take, failed, NAME,
                       fabs, predict)
        else:
            _solve_system(scope, b, k, matrix, rhs_names, temps, cand, take, failed, name, fabs)
        codes.append(scope.lines)
    _lay_out(body, codes, [f"  /* branch {br.condition} */" for br in block.branches], predict, solved,
             rhs_names[0])
    _fallback(body, m, block, name, solved, failed)


def _solve_one(scope: Scope, a_name: str, a, temps, w: str, u: str, take: str, failed: str, NAME: str,
               fabs: str, predict: str | None) -> None:
    """One input: u = w / a where |a| > FLOOR and |w| < LIMIT |a|, which test the divisor before
    dividing (false for a = 0 and for NaN, quietly) and bound |u| by LIMIT without an overflowing
    quotient.  Each sign of a has its own test, so that an analyser that keeps one interval per
    value sees the divisor away from 0 ([FLOOR, +inf) or (-inf, -FLOOR]) where it divides; the
    likelier sign is tested first."""
    scope.assign([(a_name, a)], available=temps)
    signs = ("-", "") if predict == "negative" else ("", "-")
    for n_sign, sign in enumerate(signs):
        test = "isless" if sign else "isgreater"
        keyword = "if" if n_sign == 0 else "} else if"
        scope.line(f"{keyword} ({test}({a_name}, {sign}{NAME}_SINGULAR_FLOOR) != 0 && "
                   f"isless({fabs}({w}), {sign}{NAME}_SINGULAR_LIMIT * {a_name}) != 0) {{")
        scope.line(f"    const {scope.real} {u} = {w} / {a_name};")
        scope.line(f"    {take}")
    nan = f"{w} != {w} || {a_name} != {a_name}"
    scope.line(f"}} else {{ {failed} |= ({nan}) ? {NAME}_STATUS_DOMAIN : {NAME}_STATUS_SINGULAR; }}")


def _solve_system(scope: Scope, b: int, k: int, matrix, rhs_names, temps, cand, take: str, failed: str,
                  name: str, fabs: str) -> None:
    """k inputs: M u = v with M and v written out, their NaN entries found before anything
    compares them (quietly, with !=); Cramer's rule for two inputs, the model's own solve for more."""
    m_name, v_name = f"synth__M{b}", f"synth__v{b}"
    NAME, real_t = name.upper(), scope.real
    entries = [(f"{m_name}[{r * k + c}]", matrix[r * k + c]) for r in range(k) for c in range(k)]
    for w in rhs_names:
        scope.printer.names[sympy.Symbol(w, real=True)] = w
    scope.line(f"{real_t} {m_name}[{k * k}];")
    scope.line(f"{real_t} {v_name}[{k}];")
    scope.assign(entries + [(f"{v_name}[{r}]", sympy.Symbol(w, real=True))
                            for r, w in enumerate(rhs_names)], [False] * (len(entries) + k),
                 available=temps)
    nan = " || ".join([f"{v_name}[{r}] != {v_name}[{r}]" for r in range(k)] +
                      [f"{m_name}[{r}] != {m_name}[{r}]" for r in range(k * k)])
    scope.line(f"if ({nan}) {{")
    scope.line(f"    {failed} |= {NAME}_STATUS_DOMAIN;")
    if k == 2:
        # Cramer's rule, the divisor tested as for one input: |det| above FLOOR and above TOL
        # times the size of its two products (a cancellation to TOL of them is singular), the
        # quotients taken by |det| (sign moved to the numerator: the same value) and bounded
        # by LIMIT, so that each is visibly finite to an analyser.
        M, v = m_name, v_name
        det, size, mag = f"synth__det{b}", f"synth__size{b}", f"synth__mag{b}"
        scope.line("} else {")
        scope.line(f"    const {real_t} {det} = {M}[0] * {M}[3] - {M}[1] * {M}[2];")
        scope.line(f"    const {real_t} {size} = {fabs}({M}[0] * {M}[3]) + {fabs}({M}[1] * {M}[2]);")
        scope.line(f"    const {real_t} {mag} = {fabs}({det});")
        scope.line(f"    if (isgreater({mag}, {NAME}_SINGULAR_FLOOR) != 0 && "
                   f"isgreater({mag}, {NAME}_SINGULAR_TOL * {size}) != 0) {{")
        numerators = [f"{M}[3] * {v}[0] - {M}[1] * {v}[1]", f"{M}[0] * {v}[1] - {M}[2] * {v}[0]"]
        for r, (c, num) in enumerate(zip(cand, numerators)):
            scope.line(f"        const {real_t} synth__n{b}_{r} = {num};")
            scope.line(f"        const {real_t} {c} = (isless({det}, {scope.printer.lit(0)}) != 0 ? "
                       f"-synth__n{b}_{r} : synth__n{b}_{r}) / {mag};")
        bounded = " && ".join(f"isless({c}, {NAME}_SINGULAR_LIMIT) != 0 && "
                              f"isgreater({c}, -{NAME}_SINGULAR_LIMIT) != 0" for c in cand)
        scope.line(f"        if ({bounded}) {{ {take} }} else {{ {failed} |= {NAME}_STATUS_SINGULAR; }}")
        scope.line(f"    }} else {{ {failed} |= {NAME}_STATUS_SINGULAR; }}")
        scope.line("}")
        return
    # the solve's result tested where it is used, each bound on its own and v == v first (an
    # analyser does not tie the solve's return value to v, reduces v through no fabs, and
    # excludes NaN only by an equality in Eva 25)
    bounded = " && ".join(f"{v_name}[{r}] == {v_name}[{r}] && (isless({v_name}[{r}], {NAME}_SINGULAR_LIMIT) "
                          f"!= 0) && (isgreater({v_name}[{r}], -{NAME}_SINGULAR_LIMIT) != 0)"
                          for r in range(k))
    scope.line(f"}} else if ({name}_solve({k}, {m_name}, {v_name}) == 0 && {bounded}) {{")
    for r, c in enumerate(cand):
        scope.line(f"    const {real_t} {c} = {v_name}[{r}];")
    # a branch without sign conditions takes its solution as it is (no `if (1)`: MISRA 14.4)
    scope.line(f"    {take}")
    scope.line(f"}} else {{ {failed} |= {NAME}_STATUS_SINGULAR; }}")


def _lay_out(body: Scope, codes, heads, predict: str | None, solved: str, w: str) -> None:
    """The branches' code in order, each tried while none solved; where the sign of a is `predict`
    on both, the sign of w says which branch's condition the solution will meet: that branch is
    tried first, the other only if needed.  Both orders are written out (no loop): fewer
    instructions, and no join of the passes' states for an analyser."""
    if predict is None:
        for n, code in enumerate(codes):
            body.line(("{" if n == 0 else f"if (!{solved}) {{") + heads[n])
            body.lines.extend(code)
            body.line("}")
        return
    body.line(f"/* a is {predict} on both branches: the sign of w picks the branch to try first */")
    test = "isless" if predict == "positive" else "isgreater"
    body.line(f"if ({test}({w}, {body.printer.lit(0)}) != 0) {{")
    for order in ((1, 0), (0, 1)):
        for n, which in enumerate(order):
            body.line(("    {" if n == 0 else f"    if (!{solved}) {{") + heads[which])
            body.lines.extend(codes[which])
            body.line("    }")
        body.line("} else {" if order == (1, 0) else "}")


def _fallback(body: Scope, m, block: BlockLaw, name: str, solved: str, failed: str) -> None:
    """Where no branch solved: the declared start-up input while A is singular, and the status that
    says why (DOMAIN: NaN terms, SINGULAR, or NO_BRANCH: no branch's condition met)."""
    NAME = name.upper()
    body.line(f"if (!{solved}) {{")
    if any(m.inputs[j].on_singular is not None for j in block.inputs):
        # the declared start-up input while the decoupling matrix is singular (not on NaN: DOMAIN)
        start = " ".join(f"u[{j}] = {NAME}_ON_SINGULAR_{m.inputs[j].name};"
                         for j in block.inputs if m.inputs[j].on_singular is not None)
        body.line(f"    if ({failed} == {NAME}_STATUS_SINGULAR) {{ {start} }}")
    body.line(f"    status |= {NAME}_STATUS_FALLBACK | ((({failed} & {NAME}_STATUS_DOMAIN) != 0) ? "
              f"{NAME}_STATUS_DOMAIN : ({failed} != 0) ? {NAME}_STATUS_SINGULAR "
              f": {NAME}_STATUS_NO_BRANCH);")
    body.line("}")


def _clips(m, block: BlockLaw, br, name: str) -> str:
    """Saturation of a branch's accepted solution (u is finite there: |u| < SINGULAR_LIMIT).

    A bound the branch's own condition already keeps is not tested: on u >= 0 a lower limit
    at or below 0, on u < 0 an upper limit at or above 0.  The fallback needs no clipping (a
    constant inside the limits), so this is the only saturation."""
    sign = {}
    for atom, value in zip(br.sides.atoms, br.sides.values):
        for j in block.inputs:
            if atom.g == m.inputs[j].sym:
                sign[j] = value
    out = []
    for j in block.inputs:
        u = m.inputs[j]
        tests = []
        if u.max is not None and not (sign.get(j) is False and u.max >= 0):
            tests.append(("isgreater", "MAX"))
        if u.min is not None and not (sign.get(j) is True and u.min <= 0):
            tests.append(("isless", "MIN"))
        for test, bound in tests:
            limit = f"{name.upper()}_{bound}_{u.name}"
            if j not in sign:
                # no sign condition has excluded NaN (true only relationally, by the divisor's test):
                # "not inside" is "outside" for a number and catches NaN too, visibly to an analyser
                test = {"isgreater": "islessequal", "isless": "isgreaterequal"}[test]
                out.append(f" if ({test}(u[{j}], {limit}) == 0) {{ u[{j}] = {limit}; status |= {name.upper()}_STATUS_SATURATED; }}")
            else:
                out.append(f" if ({test}(u[{j}], {limit}) != 0) {{ u[{j}] = {limit}; status |= {name.upper()}_STATUS_SATURATED; }}")
    return "".join(out)


def _c_side(scope: Scope, g: sympy.Expr, side: bool) -> str:
    return f"({'isgreaterequal' if side else 'isless'}({scope.c(g)}, {scope.printer.lit(0)}) != 0)"
