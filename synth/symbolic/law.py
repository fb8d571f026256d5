"""Law: Analysis -> ControlLaw, the tracking law with disturbance feedforward per branch.

For output i with relative degree r_i the error e_i = y_rt,i - y_i must obey
e_i^(r_i) + sum_j c_{j,i} e_i^(j) = 0 (paper eq. 2).  With y_i^(r_i) = b_i + A_i u
on a branch that is linear in u, so each block solves A u = w with
w_i = y_rt,i^(r_i) + sum_j c_{j,i} (y_rt,i^(j) - y_i^(j)) - b_i,
as a linear system, never with a general equation solver.  Disturbances and
their derivatives up to rho~ are signals of the law.

Example:
    >>> from synth.model.model import Model
    >>> from synth.symbolic.analysis import analyze
    >>> from synth.model.expressions import symbol
    >>> x, v, u = symbol("x"), symbol("v"), symbol("u")
    >>> m = Model.build("cart", states={"x": v, "v": u}, inputs=["u"], outputs={"y": x},
    ...                 controller={"poles": {"y": [-1, -2]}})
    >>> derive_law(analyze(m)).blocks[0].branches[0].solution
    (c0_y*(-x + y__ref0) + c1_y*(-v + y__ref1) + y__ref2,)
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import sympy

from synth.symbolic.analysis import Analysis
from synth.symbolic.branches import Sides
from synth.symbolic.calculus import derivative_symbol
from synth.errors import LawError
from synth.symbolic.sign_facts import proven_forms
from synth.model.expressions import symbol


@dataclass(frozen=True)
class Signal:
    """One entry of the `ref` or `dist` array: a signal and its derivative order."""
    signal: str
    order: int
    sym: sympy.Symbol


@dataclass(frozen=True)
class Gain:
    """A gain field: coefficient c_order of the error ODE of `output`."""
    output: str
    order: int
    value: float
    sym: sympy.Symbol


@dataclass(frozen=True)
class BranchLaw:
    """The law on one branch of a block: A u = rhs, solved as `solution`."""
    sides: Sides
    definitions: tuple[tuple[sympy.Symbol, sympy.Expr], ...]
    matrix: sympy.ImmutableMatrix
    rhs: tuple[sympy.Expr, ...]
    solution: tuple[sympy.Expr, ...]

    @property
    def condition(self) -> str:
        return self.sides.condition


@dataclass(frozen=True)
class BlockLaw:
    """The law for a block of outputs and inputs; `rhs_shared` when no branch changes w."""
    outputs: tuple[int, ...]
    inputs: tuple[int, ...]
    branches: tuple[BranchLaw, ...]
    rhs_shared: bool


@dataclass(frozen=True)
class ControlLaw:
    """The derived law with its signals and gains; input of every emitter.

    `law_definitions` are the analysis' input-free definitions as the law evaluates them: where
    the model has measurements, a definition that jumps in a state is taken in expectation over
    the estimate's uncertainty (`jumps`), with one params field per such state (`jump_fields`,
    default 0: the plain Piecewise)."""
    analysis: Analysis
    references: tuple[Signal, ...]
    disturbances: tuple[Signal, ...]
    gains: tuple[Gain, ...]
    blocks: tuple[BlockLaw, ...]
    law_definitions: tuple[tuple[sympy.Symbol, sympy.Expr], ...] | None = None
    jump_fields: tuple = ()
    #: the model with its jumps in expectation (the fields as parameters of value 0), which the
    #: estimator's prediction uses too; None without jump fields
    expected_model: object = None
    #: the gains `<name>_step` runs where the model gives step_poles (fields c<j>_<output>_step,
    #: in the order of `gains`); empty: `_step` runs `gains`
    step_gains: tuple[Gain, ...] = ()
    #: per corner of controller.schedule, the gains `<name>_step` mixes (fields c<j>_<output>_step<k>,
    #: in the order of `gains`); empty: no schedule
    schedule_gains: tuple[tuple[Gain, ...], ...] = ()
    #: the roots of the law's definitions whose argument may be negative in its plain form, and what
    #: `sign_facts.root_forms` showed of each (those shown are `SqrtNear` in `law_definitions`)
    root_facts: tuple = ()

    @property
    def step_overrides(self) -> tuple[tuple[str, str], ...]:
        """(gain field, the field `<name>_step` gives the law in its place) per gain."""
        return tuple((str(g.sym), str(s.sym)) for g, s in zip(self.gains, self.step_gains))

    @property
    def model(self):
        return self.analysis.model

    @property
    def schedule_corner(self) -> dict[str, str]:
        """Field of each scheduled gain -> its corner in words ("E_oil max")."""
        sc = self.model.controller.schedule
        return {str(g.sym): sc.corner_label(k) for k, corner in enumerate(self.schedule_gains) for g in corner}

    @property
    def definitions(self):
        return self.analysis.definitions if self.law_definitions is None else self.law_definitions


def per_law(size: int = 4):
    """Decorator: the function of a law computed once per law object (by identity, the `size` most
    recent), for derived data that every emitter of one build needs (lifted terms, the estimator)."""
    def wrap(fn):
        recent: list = []

        @functools.wraps(fn)
        def cached(law):
            for known, value in recent:
                if known is law:
                    return value
            value = fn(law)
            recent.insert(0, (law, value))
            del recent[size:]
            return value
        return cached
    return wrap


def reference_symbol(output: str, order: int) -> sympy.Symbol:
    """Symbol of y_rt^(order) for `output` in the law.

    Example:
        >>> reference_symbol("y", 2)
        y__ref2
    """
    return symbol(f"{output}__ref{order}")


def gain_symbol(output: str, order: int) -> sympy.Symbol:
    """Symbol of the gain c_order of `output`'s error ODE (a params field).

    Example:
        >>> gain_symbol("y", 2)
        c2_y
    """
    return symbol(f"c{order}_{output}")


def step_gain_symbol(output: str, order: int) -> sympy.Symbol:
    """Symbol of the gain c_order of `output` that `<name>_step` runs (controller.step_poles).

    Example:
        >>> step_gain_symbol("y", 2)
        c2_y_step
    """
    return symbol(f"c{order}_{output}_step")


def schedule_gain_symbol(output: str, order: int, corner: int) -> sympy.Symbol:
    """Symbol of the gain c_order of `output` that `<name>_step` runs at corner `corner` of its
    schedule (controller.schedule).

    Example:
        >>> schedule_gain_symbol("y", 2, 1)
        c2_y_step1
    """
    return symbol(f"c{order}_{output}_step{corner}")


def schedule_namer(corner: int):
    """`schedule_gain_symbol` of one corner, as a (output, order) namer (`design.poles.gain_fields`)."""
    def namer(output: str, order: int) -> sympy.Symbol:
        return schedule_gain_symbol(output, order, corner)
    return namer


def derive_law(analysis: Analysis) -> ControlLaw:
    """The tracking law with disturbance feedforward for every block and branch.

    Example:
        >>> from synth import analyze, load_model
        >>> law = derive_law(analyze(load_model("examples/hydraulic_cylinder.yaml")))
        >>> [(g.output, g.order, g.value) for g in law.gains]
        [('y', 0, 1500000.0), ('y', 1, 35000.0), ('y', 2, 400.0)]
    """
    model = analysis.model
    if analysis.gains is None:
        raise LawError("the model has no 'controller' section: poles or coefficients are needed "
                       "to derive a law", file=model.source, line=1, key="controller")
    taken = {v.name for v in model.states + model.inputs + model.disturbances + model.parameters}
    taken |= {d.name for d in model.definitions} | {o.name for o in model.outputs}
    gains, references = [], []
    for out, coeffs in zip(analysis.outputs, analysis.gains.coefficients):
        for j, c in enumerate(coeffs):
            sym = gain_symbol(out.name, j)
            if str(sym) in taken:
                raise LawError(f"the gain name '{sym}' is taken by a declared name; rename it",
                               **model.where(str(sym)))
            gains.append(Gain(out.name, j, c, sym))
        references += [Signal(out.name, j, reference_symbol(out.name, j))
                       for j in range(out.relative_degree + 1)]
    step_gains = []
    for out, coeffs in zip(analysis.outputs, analysis.gains.step_coefficients or ()):
        for j, c in enumerate(coeffs):
            sym = step_gain_symbol(out.name, j)
            if str(sym) in taken:
                raise LawError(f"the gain name '{sym}' (of step_poles) is taken by a declared name; rename it",
                               **model.where(str(sym)))
            step_gains.append(Gain(out.name, j, c, sym))
    schedule_gains = []
    for k, corner in enumerate(analysis.gains.schedule_coefficients or ()):
        found = []
        for out, coeffs in zip(analysis.outputs, corner):
            for j, c in enumerate(coeffs):
                sym = schedule_gain_symbol(out.name, j, k)
                if str(sym) in taken:
                    raise LawError(f"the gain name '{sym}' (of the schedule) is taken by a declared name; rename it",
                                   **model.where(str(sym)))
                found.append(Gain(out.name, j, c, sym))
        schedule_gains.append(tuple(found))
    rho = analysis.max_difference_relative_degree
    disturbances = [Signal(d.name, k, derivative_symbol(d.name, k))
                    for d in model.disturbances for k in range(rho + 1)]
    # where the model has measurements, a definition that jumps in a state is taken in expectation
    # over the estimate's uncertainty (jumps.py): the law's terms come from that model's analysis
    law_definitions, jump_fields, outputs, law_blocks = None, (), analysis.outputs, analysis.blocks
    expected = None
    if _estimates_states(model):
        from synth.symbolic.analysis import law_terms
        from synth.symbolic.jumps import expected_model
        expected, jump_fields = expected_model(model)
        for f in jump_fields:
            if str(f.sym) in taken | {str(g.sym) for g in gains}:
                raise LawError(f"the field name '{f.sym}' (the std of the estimate of {f.state}) is taken by a "
                               "declared name; rename it", **model.where(str(f.sym)))
        both = sorted({f.state for f in jump_fields} & {state for state, _ in model.controller.jump_side})
        if both:
            raise LawError(f"controller.jump_side and estimator.jumps: expected both decide the side of the law's "
                           f"jumps in {', '.join(both)} (the reference's side, or the expectation over the "
                           "estimate): declare one of them", **model.where("controller.jump_side"))
        if jump_fields:
            outputs, law_blocks, law_definitions = law_terms(expected)
        else:
            expected = None
    targets = [_target(out) for out in outputs]
    blocks = []
    for block in law_blocks:
        branches = []
        for br in block.branches:
            rhs = tuple(targets[i] - b for i, b in zip(block.outputs, br.drift))
            if len(rhs) == 1:
                solution = (rhs[0] / br.matrix[0, 0],)
            else:
                solution = tuple(br.matrix.LUsolve(sympy.Matrix(rhs)))
            branches.append(BranchLaw(br.sides, br.definitions, br.matrix, rhs, solution))
        shared = _rhs_shared(branches)
        blocks.append(BlockLaw(block.outputs, block.inputs, tuple(branches), shared))
    if model.controller.jump_side:
        law_definitions, blocks = _jump_sides(model, outputs, list(analysis.definitions if law_definitions is None
                                                                   else law_definitions), blocks, taken)
    given = analysis.definitions if law_definitions is None else law_definitions
    rooted, facts = proven_forms(model, given)
    if rooted is not given:
        law_definitions = rooted
    return ControlLaw(analysis, tuple(references), tuple(disturbances), tuple(gains), tuple(blocks),
                      law_definitions, jump_fields, expected, tuple(step_gains), tuple(schedule_gains), facts)


def _jump_sides(model, outputs, definitions, blocks, taken):
    """`controller: jump_side: {x2: band}`: every condition of the law on x2 alone reads instead
    x2__side = x2 where |x2| >= band, else the reference's derivative that x2 is (x2 = y' for the
    cylinder: y_ref'), so that near a reversal the law's friction is the one to overcome in the
    direction the reference moves, not the side of an estimate's noise (or of a piston that
    sticks at x2 = 0); each piece of such a condition takes x2 clamped to its side (`clamped`).
    Returns the law's definitions (x2__side first) and blocks rewritten."""
    from dataclasses import replace as _replace
    sides = []
    names = {st.name: st.sym for st in model.states}
    for state, band in model.controller.jump_side:
        where = model.where(f"controller.jump_side.{state}")
        if state not in names:
            raise LawError(f"'{state}' is not a state of the model", **where)
        x = names[state]
        found = [(out.name, k) for out in outputs for k in range(1, out.relative_degree)
                 if sympy.simplify(out.derivatives[k] - x) == 0]
        if not found:
            raise LawError(f"{state} is no derivative of an output below its relative degree, so no reference "
                           "says which way it should go", **where)
        side = symbol(f"{state}__side")
        if str(side) in taken:
            raise LawError(f"the name '{side}' is taken by a declared name; rename it", **where)
        ref = reference_symbol(*found[0])
        sides.append((x, side, sympy.Piecewise((x, sympy.Abs(x) >= band), (ref, True))))

    rel_types = sympy.core.relational.Relational

    def clamped(piece, cond):
        """A piece whose condition is `x2__side >= a` (or >, <, <=) takes x2 on its own side's
        closure: inside the band the reference may pick the side x2 is not on, and the piece then
        means its value at the jump (the breakaway friction), not an extrapolation (exp(-x2/c_s)
        past 0), which also keeps every argument inside what an analyser sees of the branch.
        Outside the band x2 is on that side already: the same value."""
        for x, side, _ in sides:
            if isinstance(cond, rel_types) and cond.lhs == side and cond.rhs.is_number:
                a = cond.rhs
                upper = isinstance(cond, (sympy.GreaterThan, sympy.StrictGreaterThan))
                near = sympy.Piecewise((x, x >= a), (a, True)) if upper else sympy.Piecewise((x, x <= a), (a, True))
                return piece.xreplace({x: near})
        return piece

    def rewrite(expr):
        if not isinstance(expr, sympy.Basic):
            return expr
        swaps = {}
        for rel in expr.atoms(rel_types):
            for x, side, _ in sides:
                if rel.free_symbols == {x}:
                    swaps[rel] = rel.xreplace({x: side})
        if not swaps:
            return expr
        expr = expr.xreplace(swaps)

        def pieces(e):
            args = list(e.args)
            if len(args) == 2 and args[1][1] == sympy.true and isinstance(args[0][1], rel_types):
                # (p1, side >= a), (p2, True): p2's side is the complement
                return sympy.Piecewise((clamped(args[0][0], args[0][1]), args[0][1]),
                                       (clamped(args[1][0], args[0][1].negated), sympy.true))
            return sympy.Piecewise(*[(clamped(p, c), c) for p, c in args])
        return expr.replace(lambda e: isinstance(e, sympy.Piecewise), pieces)

    defs = [(side, expr) for _, side, expr in sides] + [(sym, rewrite(e)) for sym, e in definitions]
    out = []
    for block in blocks:
        branches = tuple(_replace(br, definitions=tuple((sym, rewrite(e)) for sym, e in br.definitions),
                                  matrix=br.matrix.applyfunc(rewrite), rhs=tuple(rewrite(e) for e in br.rhs),
                                  solution=tuple(rewrite(e) for e in br.solution)) for br in block.branches)
        out.append(_replace(block, branches=branches))
    return tuple(defs), out


def _estimates_states(model) -> bool:
    """Does `<name>_step` feed the law estimated states whose jumps it takes in expectation: a model
    with measurements whose estimator is an EKF (declared, or `auto` with a state not measured as
    it is) and `jumps: expected`."""
    spec = model.estimator
    if not model.measurements or spec is None or spec.jumps != "expected" or spec.kind == "filters":
        return False
    measured = {mm.expr for mm in model.measurements}
    return spec.kind == "ekf" or not all(s.sym in measured for s in model.states)


def _rhs_shared(branches: list[BranchLaw]) -> bool:
    """Is w the same on every branch: the same expression over the same branch-local definitions?

    A definition that switches with an input (g = Piecewise((2*x1, U >= 0), (x1, True)))
    is branch-local: the same text `g` in w means another value on each branch.
    """
    first = branches[0]
    if any(b.rhs != first.rhs for b in branches):
        return False
    local = dict(first.definitions)
    needed = set().union(*(e.free_symbols for e in first.rhs))
    for sym, expr in reversed(first.definitions):
        if sym in needed:
            needed |= expr.free_symbols
    needed &= set(local)
    return all(all(dict(b.definitions).get(sym) == local[sym] for sym in needed) for b in branches)


def _target(out) -> sympy.Expr:
    """y^(r) demanded by the error ODE: y_rt^(r) + sum_j c_j (y_rt^(j) - y^(j))."""
    r = out.relative_degree
    total = reference_symbol(out.name, r)
    for j, phi in enumerate(out.derivatives):
        total += gain_symbol(out.name, j) * (reference_symbol(out.name, j) - phi)
    return total
