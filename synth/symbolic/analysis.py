"""Analysis: Model -> Analysis (relative degrees, branches, decoupling matrix, gains).

Per output, time derivatives of y_i are taken along the full dynamics until an
input appears (relative degree r_i, Definition 1); the first derivative that
depends on a disturbance gives r_d,i (Definition 2).  Disturbances enter as
signals, so y_i^(k) may contain d and its derivatives: that is how d-dot
reaches the law.  Outputs whose top derivatives share inputs or switching
surfaces form a block; branches are enumerated per block, never over the
product of all of them, so N independent valves cost N small blocks.

Example:
    >>> from synth.model.model import Model
    >>> from synth.model.expressions import symbol
    >>> x, v, u = symbol("x"), symbol("v"), symbol("u")
    >>> a = analyze(Model.build("cart", states={"x": v, "v": u}, inputs=["u"], outputs={"y": x}))
    >>> a.relative_degrees, a.internal_dynamics_dim
    ((2,), 0)
"""
from __future__ import annotations

import itertools
import math
from collections import ChainMap
from dataclasses import dataclass

import casadi as ca
import numpy as np
import sympy

from synth.symbolic import gains as gains_mod
from synth.symbolic.branches import (MAX_BRANCHES, Sides, TooManyBranches, enumerate_branches,
                                     explicit_switches, find_atoms, resolve)
from synth.model.expressions import symbol
from synth.symbolic.calculus import MAX_DERIVATIVE_NODES, Calculus, tree_size
from synth.symbolic.casadi_bridge import Translator
from synth.symbolic.contract import fallback_value
from synth.errors import AnalysisError, SynthError
from synth.model.model import Model
from synth.symbolic.domain import sample
from synth.symbolic.numeric import Points
from synth.symbolic.precise import PreciseFunction
from synth.symbolic.singular_set import singular_factors
from synth.symbolic.zero_dynamics import ZeroDynamics, zero_dynamics
from synth.symbolic.zero_test import ZeroTest

Defs = tuple[tuple[sympy.Symbol, sympy.Expr], ...]


@dataclass(frozen=True)
class OutputAnalysis:
    """What the analysis found for one output."""
    name: str
    relative_degree: int
    #: r_d per disturbance (None: does not reach this output)
    disturbance_relative_degrees: tuple[int | None, ...]
    #: y, y', ..., y^(r-1) as expressions (input-free; may hold disturbance signals)
    derivatives: tuple[sympy.Expr, ...]

    @property
    def disturbance_relative_degree(self) -> int | None:
        known = [r for r in self.disturbance_relative_degrees if r is not None]
        return min(known) if known else None

    @property
    def difference_relative_degree(self) -> int | None:
        rd = self.disturbance_relative_degree
        return None if rd is None else self.relative_degree - rd


@dataclass(frozen=True)
class Branch:
    """One side of every switching surface of a block, and the law's pieces there."""
    sides: Sides
    #: input-dependent definitions resolved on this branch, kept by name
    definitions: Defs
    #: decoupling matrix A (block rows x block inputs) and drift b: y^(r) = b + A u
    matrix: sympy.ImmutableMatrix
    drift: tuple[sympy.Expr, ...]
    determinant: sympy.Expr
    #: "f1 = 0 or f2 = 0": the factors of det A that can vanish (None: none can)
    singular_where: str | None
    #: the variables (states, disturbances) the singular set depends on
    singular_variables: tuple[str, ...] = ()
    #: False when interval bounds show the set lies outside the declared ranges
    singular_inside_ranges: bool = True

    @property
    def condition(self) -> str:
        return self.sides.condition


@dataclass(frozen=True)
class Block:
    """Outputs and inputs that are coupled through A(x) or through switching surfaces."""
    outputs: tuple[int, ...]
    inputs: tuple[int, ...]
    branches: tuple[Branch, ...]


#: points per parameter of the grid on which the gains between a schedule's corners are checked
SCHEDULE_GRID = 5

@dataclass(frozen=True)
class Gains:
    """Error-ODE coefficients per output, c_0 first, and the sampled-loop check."""
    coefficients: tuple[tuple[float, ...], ...]
    poles: tuple[tuple[complex, ...], ...] | None
    sample_time: float | None
    #: |eigenvalues| per output of the sampled error loop (when sample_time is set)
    sampled_magnitudes: tuple[tuple[float, ...], ...] | None
    #: per output: is the sampled error loop stable (every eigenvalue inside the unit circle, decided exactly)
    sampled_stable: tuple[bool, ...] | None = None
    #: the coefficients and poles `<name>_step` runs (controller.step_poles); None: the same as above
    step_coefficients: tuple[tuple[float, ...], ...] | None = None
    step_poles: tuple[tuple[complex, ...], ...] | None = None
    #: per corner of controller.schedule (in its order), the coefficients and poles `<name>_step`
    #: runs there; None: no schedule
    schedule_coefficients: tuple[tuple[tuple[float, ...], ...], ...] | None = None
    schedule_poles: tuple[tuple[tuple[complex, ...], ...], ...] | None = None


@dataclass(frozen=True)
class Analysis:
    """Everything derived from a model before the law: immutable, shared by all emitters."""
    model: Model
    outputs: tuple[OutputAnalysis, ...]
    blocks: tuple[Block, ...]
    #: input-free definitions in dependency order, the model's and the derived ones
    definitions: Defs
    gains: Gains | None
    warnings: tuple[str, ...]
    zero_dynamics: ZeroDynamics | None = None
    #: the findings of the error ODE's sampled integrator chain (exact for a plant that is such a chain),
    #: each the start of one of `warnings` (before its advice); a build that verifies the loop as it runs
    #: on every declared plant notes them instead
    chain_warnings: tuple[str, ...] = ()
    #: those of `warnings` that the zero dynamics are unstable at a scenario's equilibrium: where the
    #: model accepts them, the build says so in one line of its own (`design.internal`) instead
    zero_dynamics_warnings: tuple[str, ...] = ()

    @property
    def relative_degrees(self) -> tuple[int, ...]:
        return tuple(o.relative_degree for o in self.outputs)

    @property
    def max_difference_relative_degree(self) -> int:
        rho = [o.difference_relative_degree for o in self.outputs]
        return max([r for r in rho if r is not None] + [0])

    @property
    def disturbance_decouplable(self) -> bool:
        return all(o.disturbance_relative_degree is None or
                   o.disturbance_relative_degree >= o.relative_degree for o in self.outputs)

    @property
    def internal_dynamics_dim(self) -> int:
        return len(self.model.states) - sum(self.relative_degrees)


def analyze(model: Model) -> Analysis:
    """Analyze a square model; raises `AnalysisError`/`LawError` located in the model file.

    Example:
        >>> from synth import load_model
        >>> a = analyze(load_model("examples/hydraulic_cylinder.yaml"))
        >>> a.relative_degrees, a.max_difference_relative_degree, a.disturbance_decouplable
        ((3,), 1, False)
    """
    try:
        return _Analyzer(model).run()
    except SynthError as exc:
        raise exc.located(file=model.source)


def law_terms(model: Model) -> tuple[tuple[OutputAnalysis, ...], tuple[Block, ...], Defs]:
    """The output derivatives, the blocks with their branches, and the input-free definitions of
    `model`, without the checks and reports the law does not need: for the model whose jumps are
    taken in expectation (`jumps.expected_model`), which shares the structure already analyzed."""
    try:
        an = _Analyzer(model)
        rows, tops = zip(*(an.output(i) for i in range(len(model.outputs))))
        an.degrees = [r.relative_degree for r in rows]
        blocks = an.blocks(tops)
    except SynthError as exc:
        raise exc.located(file=model.source)
    return tuple(rows), blocks, tuple(an.calc.definitions.items())


class _Analyzer:
    def __init__(self, model: Model):
        self.model = model
        self.inputs = model.input_syms
        self.input_set = set(self.inputs)
        self.warnings: list[str] = []
        self.chain_warnings: list[str] = []
        late: dict[sympy.Symbol, sympy.Expr] = {}
        early: dict[sympy.Symbol, sympy.Expr] = {}
        for d in model.definitions:
            uses_late = d.expr.free_symbols & late.keys()
            if uses_late or d.expr.free_symbols & self.input_set:
                late[d.sym] = explicit_switches(d.expr, self.input_set)
            else:
                early[d.sym] = d.expr
        self.late = late
        # each late definition with the late ones it uses written out (definitions come ordered)
        self._late_full: dict[sympy.Symbol, sympy.Expr] = {}
        for sym, expr in late.items():
            used = expr.free_symbols & self._late_full.keys()
            self._late_full[sym] = expr.xreplace({u: self._late_full[u] for u in used}) if used else expr
        self._drift_cache = None
        dynamics = [explicit_switches(f, self.input_set) for f in model.dynamics]
        self.calc = Calculus(model.state_syms, dynamics, early, model.disturbance_syms)
        n = len(model.states)
        signals = {d.name: [self.calc.signal_symbol(d.name, k) for k in range(1, n + 2)]
                   for d in model.disturbances}
        self.base = sample(model, signals=signals)
        # live view: derived definitions created later are evaluated on demand
        self.all_definitions = ChainMap(self.calc.definitions, self.late)
        self.zero = ZeroTest(Points(self.all_definitions, self.base), self.inline_all, model.parameter_values)
        self._inlined: dict[sympy.Symbol, sympy.Expr] = {}

    def inline_all(self, expr: sympy.Basic) -> sympy.Basic:
        """`expr` over base symbols only: every definition (model's, derived, input-dependent) inlined."""
        defs = self.all_definitions
        # depth-first without recursion: a chain of 1000 definitions must not hit Python's limit
        stack = [s for s in expr.free_symbols & defs.keys() if s not in self._inlined]
        while stack:
            sym = stack[-1]
            missing = [s for s in defs[sym].free_symbols & defs.keys() if s not in self._inlined]
            if missing:
                stack.extend(missing)
                continue
            stack.pop()
            if sym not in self._inlined:
                inner = defs[sym].free_symbols & defs.keys()
                self._inlined[sym] = defs[sym].xreplace({s: self._inlined[s] for s in inner}) if inner \
                    else defs[sym]
        return expr.xreplace({s: self._inlined[s] for s in expr.free_symbols & defs.keys()})

    def user_text(self, expr: sympy.Basic) -> str:
        """`expr` as text in the names the user wrote: derived definitions (dF_f__dx2) written out."""
        derived = {s for s in self.calc.definitions if "__" in str(s)}
        while expr.free_symbols & derived:
            expr = expr.xreplace({s: self.calc.definitions[s] for s in expr.free_symbols & derived})
        return sympy.sstr(expr)

    def inline_late(self, expr: sympy.Expr) -> sympy.Expr:
        """`expr` with the input-dependent definitions written out (one substitution)."""
        used = expr.free_symbols & self._late_full.keys()
        return expr.xreplace({sym: self._late_full[sym] for sym in used}) if used else expr

    def depends_on_input(self, expr: sympy.Expr) -> bool:
        return bool(expr.free_symbols & (self.input_set | self.late.keys()))

    def run(self) -> Analysis:
        m = self.model
        if len(m.outputs) != len(m.inputs):
            raise AnalysisError(f"the model is not square: {len(m.outputs)} output(s) but "
                                f"{len(m.inputs)} input(s); the law needs as many outputs as inputs",
                                **m.where("outputs"))
        self.check_affine()
        rows, tops = zip(*(self.output(i) for i in range(len(m.outputs))))
        self.degrees = [r.relative_degree for r in rows]
        blocks = self.blocks(tops)
        self.check_operating_points(blocks)
        gains = self.gains(rows)
        zd = zero_dynamics(m, rows, blocks, tuple(self.calc.definitions.items()), self.calc.signal_symbol,
                           self.base, self.user_text)
        unstable = []
        for eq in zd.equilibria:
            if eq.stable is False:
                at = f"scenario '{eq.scenario}'" if eq.scenario else "the sampled operating point"
                worst = max(eq.eigenvalues, key=lambda z: z.real)
                unstable.append(
                    f"the zero dynamics ({', '.join(zd.coordinates)}) are unstable at the equilibrium of {at} "
                    f"(eigenvalue {worst.real:.4g}{worst.imag:+.4g}j): the plant is non-minimum phase there, "
                    "and perfect tracking drives the internal states away")
        return Analysis(m, tuple(rows), blocks, tuple(self.calc.definitions.items()), gains,
                        tuple(self.warnings + unstable), zd, tuple(self.chain_warnings), tuple(unstable))

    def check_affine(self) -> None:
        for state, rhs in zip(self.model.states, self.calc.dynamics.values()):
            full = self.inline_late(rhs)
            key = self.model.where(f"dynamics.{state.name}")
            for sides in self.branches([full], key):
                branch = resolve(full, sides.as_dict())
                for u in self.inputs:
                    coeff = sympy.diff(branch, u)
                    for v in sorted(coeff.free_symbols & self.input_set, key=str):
                        if self.zero(sympy.diff(coeff, v), f"d2({state.name}')/d{u}d{v}", key):
                            continue
                        where = "" if sides.condition == "always" else f" on the branch {sides.condition}"
                        raise AnalysisError(f"not input-affine{where}: the coefficient of {u} "
                                            f"depends on the inputs ({self.user_text(coeff)})", **key)

    def output(self, i: int) -> tuple[OutputAnalysis, sympy.Expr]:
        m = self.model
        out = m.outputs[i]
        n = len(m.states)
        phi = out.expr
        derivatives = []
        first_seen: dict[str, int] = {}
        for k in range(n + 1):
            self.note_disturbances(phi, k, first_seen)
            reached, phi = self.reached(phi, out.name, k)
            if reached:
                break
            if k == n:
                raise AnalysisError(f"relative degree undefined: no input reaches output '{out.name}' "
                                    f"within {n} derivatives", **m.where(f"outputs.{out.name}"))
            derivatives.append(phi)
            if tree_size(phi, MAX_DERIVATIVE_NODES) > MAX_DERIVATIVE_NODES:
                raise AnalysisError(
                    f"{out.name}^({k}) has grown to more than {MAX_DERIVATIVE_NODES} expression nodes and no "
                    f"input has reached it yet: the analysis stops rather than differentiate it again; write "
                    "the output or the dynamics in simpler terms (a definition for a repeated subexpression "
                    "keeps the derivatives small)", **m.where(f"outputs.{out.name}"))
            phi = self.calc.time_derivative(phi)
        r = len(derivatives)
        if r == 0:
            raise AnalysisError("an output may depend on the states only", **m.where(f"outputs.{out.name}"))
        if len(first_seen) < len(m.disturbances):
            self.disturbances_beyond(phi, r, n, first_seen)
        rd = tuple(first_seen.get(d.name) for d in m.disturbances)
        return OutputAnalysis(out.name, r, rd, tuple(derivatives)), phi

    def reached(self, phi: sympy.Expr, name: str, k: int) -> tuple[bool, sympy.Expr]:
        """Does an input reach y^(k) with a coefficient that is not identically zero?

        Returns (True, phi) if so; otherwise (False, y^(k)) with the cancelled
        input terms removed (and input-dependent definitions written out).
        """
        if not self.depends_on_input(phi):
            return False, phi
        where = self.model.where(f"outputs.{name}")
        full = self.inline_late(phi)
        zero = {u: sympy.S.Zero for u in self.inputs}
        drifts = []
        for sides in self.branches([full], where):
            branch = resolve(full, sides.as_dict())
            for u in sorted(branch.free_symbols & self.input_set, key=str):
                if not self.zero(sympy.diff(branch, u), f"the coefficient of {u} in {name}^({k})", where):
                    return True, phi
            drifts.append(branch.xreplace(zero))
        for other in drifts[1:]:
            if not self.zero(other - drifts[0], f"the change of {name}^({k}) across input signs", where):
                raise AnalysisError(f"the inputs cancel in {name}^({k}), but its value still switches with "
                                    "the sign of an input: the model is not input-affine there", **where)
        return False, drifts[0]

    def note_disturbances(self, phi: sympy.Expr, k: int, first_seen: dict[str, int]) -> None:
        full = self.inline_late(phi)
        for sym in sorted(self.calc.dependencies(full), key=str):
            signal = self.calc.signal_order(sym)
            if signal is None or signal[0] in first_seen:
                continue
            coefficient = self.calc.partial(full, sym, named=False)
            if not self.zero(coefficient, f"the coefficient of {sym} in the output's derivative {k}",
                             self.model.where(f"disturbances.{signal[0]}")):
                first_seen[signal[0]] = k

    def disturbances_beyond(self, top: sympy.Expr, r: int, n: int, first_seen: dict[str, int]) -> None:
        """r_d > r: the first order beyond r at which y depends on each remaining disturbance.

        Structural search first, along the drift (inputs at 0): the states
        y^(r) depends on form layer L_0, the states their equations add that
        are not yet reached form L_1, and so on; a disturbance in the
        equation of a state of L_j can first appear in y^(r+j+1).  That is
        a lower bound, and exact when the derivative is not identically zero.
        Because every state of L_j is new in y^(r+j),
            d y^(r+j+1)/dd = d y^(r)/dL_0 * df_{L_0}/dL_1 * ... * df_{L_j}/dd,
        a product of first-order Jacobian blocks: evaluated at sampled points
        (CasADi), one nonzero value proves the order.  Only when it vanishes
        at every point (a cancellation the structure cannot see) are the Lie
        derivatives taken in full from there on.  Nothing grows with the
        order, so long chains stay cheap.
        """
        m = self.model
        remaining = [d for d in m.disturbances if d.name not in first_seen]
        if not remaining:
            return
        zero = {u: sympy.S.Zero for u in self.inputs}
        psi = self.inline_late(top).xreplace(zero)
        flows, flow_deps, _ = self._drift()
        layers = [sorted(self._split(psi)[0])]
        reached = set(layers[0])
        structural: dict[str, int] = {}
        for j in range(n - r):
            for d in remaining:
                if d.name not in structural and any(d.name in flow_deps[s][1] for s in layers[j]):
                    structural[d.name] = j
            new = sorted(set().union(*(flow_deps[s][0] for s in layers[j])) - reached) if layers[j] else []
            if len(structural) == len(remaining) or not new:
                break
            reached |= set(new)
            layers.append(new)
        if not structural:
            return
        confirmed = self._confirm_layers(psi, layers, structural)
        for name, j in structural.items():
            if confirmed[name]:
                first_seen[name] = r + j + 1
        if any(not ok for ok in confirmed.values()):
            self._disturbances_by_lie_derivatives(top, r, n, first_seen)

    def _split(self, expr) -> tuple[set, set]:
        """(indices of the states, names of the disturbances) `expr` depends on, through definitions."""
        index = self._state_index
        deps = self.calc.dependencies(expr)
        signals = {self.calc.signal_order(sym)[0] for sym in deps if self.calc.signal_order(sym)}
        return {index[v] for v in deps if v in index}, signals

    def _drift(self):
        """The drift (inputs at 0) per state, its dependency sets and CasADi Jacobians: built once."""
        if self._drift_cache is None:
            m = self.model
            self._state_index = {sym: k for k, sym in enumerate(m.state_syms)}
            zero = {u: sympy.S.Zero for u in self.inputs}
            flows = [self.inline_late(f).xreplace(zero) for f in self.calc.dynamics.values()]
            x, signals, tr = self._casadi_env(len(m.states) + 2)
            f = ca.vertcat(*[tr(e) for e in flows])
            d0 = ca.vertcat(*[signals[d.name][0] for d in m.disturbances])
            everything = ca.vertcat(x, *signals.values())
            jac = ca.Function("drift_jacobians", [everything], [ca.jacobian(f, x), ca.jacobian(f, d0)])
            self._drift_cache = (flows, [self._split(e) for e in flows], (x, everything, tr, jac))
        return self._drift_cache

    def _sampled_points(self, size: int, count: int = 3) -> list[np.ndarray]:
        """States at the analysis' sampled points, other entries uniform in [-1, 1]."""
        rng = np.random.default_rng(7)
        points = []
        for j in range(count):
            pt = rng.uniform(-1, 1, size)
            pt[:len(self.model.states)] = [self.base[s][j % len(self.base[s])] for s in self.model.state_syms]
            points.append(pt)
        return points

    def _casadi_env(self, n_signals: int):
        m = self.model
        x = ca.SX.sym("x", len(m.states))
        signals = {d.name: ca.SX.sym(d.name, n_signals) for d in m.disturbances}
        env = {s: x[k] for k, s in enumerate(m.state_syms)}
        env.update({p.sym: ca.SX(p.value) for p in m.parameters})
        for d in m.disturbances:
            env.update({self.calc.signal_symbol(d.name, k): signals[d.name][k] for k in range(n_signals)})
        tr = Translator(env)
        tr.bind(list(self.calc.definitions.items()))
        return x, signals, tr

    def _confirm_layers(self, psi, layers, structural) -> dict[str, bool]:
        """Is the layered Jacobian product nonzero at some sampled point, per disturbance?"""
        m = self.model
        x, everything, tr, jac = self._drift()[2]
        # definitions derived since the translator was made (partials of later outputs)
        tr.bind([(sym, e) for sym, e in self.calc.definitions.items() if sym not in tr.env])
        # evaluated the same on every machine (symbolic.precise; the products in a fixed order): an
        # exact cancellation is 0 everywhere, and a decision never follows a machine's last bits
        grad_fn = PreciseFunction(ca.Function("grad_psi", [everything], [ca.gradient(tr(psi), x)]))
        jac_fn = PreciseFunction(jac)
        n = len(m.states)
        names = [d.name for d in m.disturbances]
        out = {name: False for name in structural}
        for pt in self._sampled_points(everything.shape[0]):
            grad = grad_fn([pt])[0]
            jx, jd = jac_fn([pt])                 # column-major n x n and n x len(names)
            row = [grad[i] for i in layers[0]]
            for j, layer in enumerate(layers):
                for name, at in structural.items():
                    if at == j:
                        col = names.index(name)
                        value = sum(r * jd[col * n + i] for r, i in zip(row, layer))
                        if math.isfinite(value) and value != 0:
                            out[name] = True
                if j + 1 < len(layers):
                    row = [sum(r * jx[c * n + i] for r, i in zip(row, layer)) for c in layers[j + 1]]
        return out

    def _disturbances_by_lie_derivatives(self, top: sympy.Expr, r: int, n: int, first_seen: dict[str, int]) -> None:
        """The full search: Lie derivatives along the drift in CasADi up to order n (costly for long chains)."""
        zero = {u: sympy.S.Zero for u in self.inputs}
        m = self.model
        x, signals, tr = self._casadi_env(n + 1)
        flow = ca.vertcat(*[tr(self.inline_late(f).xreplace(zero)) for f in self.calc.dynamics.values()])
        psi = tr(self.inline_late(top).xreplace(zero))
        everything = ca.vertcat(x, *signals.values())
        points = self._sampled_points(everything.shape[0])
        for k in range(r, n + 1):
            for d in m.disturbances:
                if d.name in first_seen or not ca.depends_on(psi, signals[d.name]):
                    continue
                # the same on every machine (symbolic.precise): see _confirm_layers
                grad = PreciseFunction(ca.Function("g", [everything], [ca.gradient(psi, signals[d.name])]))
                if any(any(v != 0 and not math.isnan(v) for v in grad([pt])[0]) for pt in points):
                    first_seen[d.name] = k
            if len(first_seen) == len(m.disturbances) or k == n:
                return
            psi = ca.jtimes(psi, x, flow) + sum(
                (ca.jtimes(psi, sig[:n], sig[1:]) for sig in signals.values()), ca.SX(0))

    def blocks(self, tops) -> tuple[Block, ...]:
        m = self.model
        parent = list(range(len(tops) + len(self.inputs)))

        def find(a: int) -> int:
            while parent[a] != a:
                parent[a] = parent[parent[a]]
                a = parent[a]
            return a

        index = {u: len(tops) + j for j, u in enumerate(self.inputs)}
        for i, top in enumerate(tops):
            full = self.inline_late(top)
            atoms = find_atoms(full, self.inputs)
            used = full.free_symbols.union(*(a.g.free_symbols for a in atoms)) & self.input_set
            for u in used:
                parent[find(i)] = find(index[u])
        groups: dict[int, list[int]] = {}
        for node in range(len(parent)):
            groups.setdefault(find(node), []).append(node)
        blocks = []
        for members in sorted(groups.values()):
            rows = tuple(x for x in members if x < len(tops))
            cols = tuple(x - len(tops) for x in members if x >= len(tops))
            if len(rows) != len(cols):
                names = ", ".join(m.outputs[i].name for i in rows) or "none"
                raise AnalysisError(
                    "the decoupling matrix is singular identically: outputs "
                    f"[{names}] are reached by inputs [{', '.join(m.inputs[j].name for j in cols)}]",
                    **m.where("outputs"))
            full = [self.inline_late(tops[i]) for i in rows]
            branches = tuple(self.branch(rows, cols, tops, sides)
                             for sides in self.branches(full, m.where("outputs")))
            blocks.append(Block(rows, cols, branches))
        return tuple(blocks)

    def branches(self, exprs, where) -> list[Sides]:
        """The input-switched branches of `exprs` (see branches.enumerate_branches), or a located refusal."""
        try:
            return enumerate_branches(exprs, self.inputs)
        except TooManyBranches:
            raise AnalysisError(f"more than {MAX_BRANCHES} input-switched branches (Piecewise, Min, Max, Abs or "
                                "sign of expressions with inputs); each branch becomes a law of its own: "
                                "simplify the switching", **where) from None

    def branch(self, rows, cols, tops, sides: Sides) -> Branch:
        side_map = sides.as_dict()
        needed = set().union(*(tops[i].free_symbols for i in rows))
        for sym in reversed(list(self.late)):
            if sym in needed:
                needed |= self.late[sym].free_symbols
        kept, inline = [], {}
        for sym, expr in self.late.items():
            if sym not in needed:
                continue
            value = resolve(expr, side_map).xreplace(inline)
            if value.free_symbols & self.input_set:
                inline[sym] = value
            else:
                kept.append((sym, value))
        us = [self.inputs[j] for j in cols]
        tops_b = [resolve(tops[i], side_map).xreplace(inline) for i in rows]
        matrix = sympy.ImmutableMatrix([[sympy.diff(t, u) for u in us] for t in tops_b])
        if any(e.free_symbols & self.input_set for e in matrix):
            raise AnalysisError(f"not input-affine on the branch {sides.condition}",
                                **self.model.where("dynamics"))
        kept_map = dict(kept)
        for k, i in enumerate(rows):
            name = self.model.outputs[i].name
            where = self.model.where(f"outputs.{name}")
            if all(self.zero(e.xreplace(kept_map), f"the coefficient of an input in {name}^({self.degrees[i]})",
                             where) for e in matrix.row(k)):
                raise AnalysisError(f"the relative degree of '{name}' differs across branches: no input "
                                    f"appears in {name}^({self.degrees[i]}) on the branch {sides.condition}",
                                    **where)
        zero = {u: sympy.S.Zero for u in us}
        drift = tuple(t.xreplace(zero) for t in tops_b)
        det = matrix[0, 0] if len(rows) == 1 else matrix.det(method="berkowitz")
        on = "" if sides.condition == "always" else " on the branch " + sides.condition
        if self.zero(det.xreplace(kept_map), f"det A{on}", self.model.where("outputs")):
            raise AnalysisError(f"the decoupling matrix is singular identically{on} "
                                f"(det A = {self.user_text(det)})", **self.model.where("outputs"))
        return Branch(sides, tuple(kept), matrix, drift, det, *self.singular_where(det, kept_map))

    def singular_where(self, det: sympy.Expr, branch_definitions: dict | None = None
                       ) -> tuple[str | None, tuple[str, ...], bool]:
        """The factors of det A's numerator that can vanish, simplified, in the user's names; the
        variables they depend on; whether they can vanish inside the declared ranges.
        `branch_definitions` are the branch's input-dependent definitions, kept by name in det."""
        kept = dict(branch_definitions or {})
        derived = {sym for sym in self.calc.definitions if "__" in str(sym)}
        while det.free_symbols & derived:
            det = det.xreplace({sym: self.calc.definitions[sym] for sym in det.free_symbols & derived})
        m = self.model
        values = {p.sym: p.value for p in m.parameters}
        ranges = {v.sym: (v.min, v.max) for v in m.states + m.disturbances}
        factors = singular_factors(det, values, ranges, lambda e: self.inline_all(e.xreplace(kept)))
        if not factors:
            return None, (), False
        variables = set().union(*(self.inline_all(f.xreplace(kept)).free_symbols for f, _ in factors))
        variables -= set(values)
        order = [v.sym for v in m.states + m.disturbances + m.inputs]
        names = tuple(str(v) for v in sorted(variables, key=lambda v: (order.index(v) if v in order else
                                                                         len(order), str(v))))
        return (" or ".join(f"{sympy.sstr(f)} = 0" for f, _ in factors), names,
                any(inside for _, inside in factors))

    def check_operating_points(self, blocks) -> None:
        """Warn when a scenario starts on (or next to) the singular set of the decoupling matrix."""
        m = self.model
        t = symbol("t")
        for sc in m.scenarios:
            base = {p.sym: np.array([p.value]) for p in m.parameters}
            base.update({s.sym: np.array([sc.initial_state[s.name]]) for s in m.states})
            base.update({u.sym: np.array([0.0]) for u in m.inputs})
            for d in m.disturbances:
                expr = sc.disturbance.get(d.name, sympy.S.Zero)
                for k in range(len(m.states) + 2):
                    base[self.calc.signal_symbol(d.name, k)] = np.array(
                        [float(sympy.diff(expr, t, k).subs(t, 0))])
            start = Points(self.all_definitions, base)
            for block in blocks:
                near = []
                for br in block.branches:
                    det = br.determinant.xreplace(dict(br.definitions))
                    typical = np.nanmedian(np.abs(self.zero.points.value(det)))
                    near.append(not abs(float(start.value(det)[0])) > 1e-6 * typical)
                where = block.branches[0].singular_where or "det A = 0"
                names = ", ".join(m.outputs[i].name for i in block.outputs)
                if all(near):
                    self.warnings.append(self.singular_start(sc, block, base, names, where))
                    continue
                crossing = self.reference_crossing(block, sc)
                if crossing is not None:
                    self.warnings.append(
                        f"scenario '{sc.name}': the reference of {names} passes through (or next to) the "
                        f"singular set of the decoupling matrix ({where}) at t = {crossing:.4g} s; the law has "
                        "no value there")

    def singular_start(self, sc, block, base: dict, names: str, where: str) -> str:
        """The warning for a scenario that starts on the singular set: with the input the law
        gives there (each input's on_singular, else the fallback), does the state leave?"""
        m = self.model
        held = {u.sym: np.array([u.on_singular if u.on_singular is not None else fallback_value(u.min, u.max)])
                for u in m.inputs}
        point = Points(self.all_definitions, {**base, **held})
        rates = np.array([float(point.value(f)[0]) for f in m.dynamics])
        scale = [max(abs(v.min or 0.0), abs(v.max or 0.0), abs(sc.initial_state[v.name]), 1e-300)
                 for v in m.states]
        given = ", ".join(f"{u.name} = {float(held[u.sym][0]):g}" for u in m.inputs)
        head = (f"scenario '{sc.name}': the initial state lies on (or next to) the singular set of the decoupling "
                f"matrix of {names} ({where}); the law has no value there")
        declared = [m.inputs[j].name for j in block.inputs if m.inputs[j].on_singular is not None]
        if np.all(np.isfinite(rates)) and np.all(np.abs(rates) <= 1e-9 * np.array(scale)):
            keys = " or ".join(f"inputs.{m.inputs[j].name}.on_singular" for j in block.inputs)
            hint = "" if declared else f" (declare {keys}: a start-up input that leaves the set)"
            return (f"{head}, and with the input it gives there ({given}) the initial state is an equilibrium: "
                    f"the state never leaves the singular set and the law never takes over{hint}")
        what = "the declared on_singular input" if declared else "the fallback input"
        return f"{head}; it gives {what} ({given}) until the state leaves the set"

    def reference_crossing(self, block, sc) -> float | None:
        """First time at which det A, where it depends only on tracked outputs' states, nears 0 on the reference."""
        m = self.model
        tracked = {m.outputs[i].expr: m.outputs[i].name for i in block.outputs if m.outputs[i].expr in m.state_syms}
        params = {p.sym for p in m.parameters}
        times = np.linspace(0.0, sc.duration, 401)
        t = symbol("t")
        for br in block.branches:
            det = br.determinant.xreplace(dict(br.definitions))
            deps = self.calc.dependencies(det)
            if not deps - params or not deps - params <= tracked.keys():
                return None
            base = {p.sym: np.full(len(times), p.value) for p in m.parameters}
            for state, output in tracked.items():
                fn = sympy.lambdify(t, sc.reference[output], modules="numpy")
                base[state] = np.broadcast_to(np.asarray(fn(times), dtype=float), times.shape).copy()
            for s in m.state_syms:
                base.setdefault(s, np.zeros(len(times)))
            values = Points(self.all_definitions, base).value(det)
            typical = np.nanmedian(np.abs(self.zero.points.value(det)))
            # near zero, or a change of sign between two grid points (det A is continuous there)
            near = ~(np.abs(values) > 1e-3 * typical)
            near[1:] |= np.sign(values[1:]) * np.sign(values[:-1]) < 0
            if not near.any():
                return None
        return float(times[np.flatnonzero(near)[0]])

    def gains(self, rows) -> Gains | None:
        ctl = self.model.controller
        if ctl is None:
            return None
        section = "poles" if ctl.poles is not None else "coefficients"
        coefficients, poles, sampled, stable = self._gains_of(rows, section)
        step = (None,) * 4
        if ctl.step_poles is not None:
            step = self._gains_of(rows, "step_poles")
        schedule = None
        if ctl.schedule is not None:
            schedule = self._schedule_gains(rows, ctl)
        return Gains(coefficients, poles, ctl.sample_time, sampled, stable,
                     step_coefficients=step[0], step_poles=step[1],
                     schedule_coefficients=None if schedule is None else schedule[0],
                     schedule_poles=None if schedule is None else schedule[1])

    def _schedule_gains(self, rows, ctl):
        """(coefficients, poles) per corner of the schedule, each corner checked like step_poles, and
        the gains between the corners (the multilinear mixture `<name>_step` runs) sampled on a grid:
        a mixture of stable corners may itself be unstable, which is warned of like an unstable set."""
        sc = ctl.schedule
        corners = sc.step_poles or (ctl.poles,) * sc.corners
        found = [self._gains_of(rows, "step_poles", given, f"controller.schedule.step_poles.{k}",
                                f" of <name>_step at the schedule's corner {sc.corner_label(k)}")
                 for k, given in enumerate(corners)]
        coefficients = tuple(f[0] for f in found)
        if ctl.sample_time is not None:
            grid = np.linspace(0.0, 1.0, SCHEDULE_GRID)
            for j, row in enumerate(rows):
                for t in itertools.product(grid, repeat=len(sc.over)):
                    if all(x in (0.0, 1.0) for x in t):
                        continue        # a corner: checked above
                    mixed = gains_mod.schedule_mixture([c[j] for c in coefficients], t)
                    if not gains_mod.sampled_loop_stable(mixed, ctl.sample_time):
                        at = ", ".join(f"{name} {lo + (hi - lo) * x:.4g}" for name, x, (lo, hi) in
                                       zip(sc.over, t, (self._range_of(n) for n in sc.over)))
                        self._chain_warning(
                            f"output '{row.name}': the sampled error loop of <name>_step between the schedule's "
                            f"corners, at {at}, is not stable at T = {ctl.sample_time:g} s (as an integrator "
                            "chain under zero-order hold: exact where the plant is one)",
                            "give corner poles closer to each other")
                        break
        return coefficients, tuple(f[1] for f in found)

    def _chain_warning(self, finding: str, advice: str) -> None:
        self.warnings.append(f"{finding}; {advice}")
        self.chain_warnings.append(finding)

    def _range_of(self, name: str) -> tuple[float, float]:
        p = next(p for p in self.model.parameters if p.name == name)
        return float(p.min), float(p.max)

    def _gains_of(self, rows, section: str, given=None, where=None, which=None):
        """(coefficients, poles or None, |sampled eigenvalues|, sampled stable) of one section of the
        controller (poles, coefficients or step_poles; `given` and `where`: one corner of a schedule),
        checked output by output."""
        ctl = self.model.controller
        given = getattr(ctl, section) if given is None else given
        where = where or f"controller.{section}"
        for name in given:
            if name not in [o.name for o in rows]:
                raise AnalysisError(f"'{name}' is not an output", **self.model.where(f"{where}.{name}"))
        coefficients, poles = [], []
        for row in rows:
            key = f"{where}.{row.name}"
            if row.name not in given:
                raise AnalysisError(f"no {section} for output '{row.name}'", **self.model.where(where))
            values = given[row.name]
            if len(values) != row.relative_degree:
                raise AnalysisError(f"output '{row.name}' has relative degree {row.relative_degree}: "
                                    f"give {row.relative_degree} {section.replace('_', ' ')}, not {len(values)}",
                                    **self.model.where(key))
            try:
                if section != "coefficients":
                    coefficients.append(gains_mod.coefficients_from_poles(values))
                    poles.append(tuple(complex(p) for p in values))
                else:
                    gains_mod.check_coefficients(values)
                    coefficients.append(tuple(float(c) for c in values))
            except SynthError as exc:
                raise exc.located(**self.model.where(key))
        try:
            sampled, stable = gains_mod.sampled_error_loops(coefficients, ctl.sample_time)
        except SynthError as exc:
            raise exc.located(**self.model.where("controller.sample_time"))
        if ctl.sample_time is not None:
            which = which or ("" if section != "step_poles" else " of <name>_step (step_poles)")
            for row, mags, ok in zip(rows, sampled, stable):
                if not ok:
                    self._chain_warning(
                        f"output '{row.name}': the sampled error loop{which} at T = {ctl.sample_time:g} s is not "
                        f"stable (|eigenvalues| {', '.join(f'{x:.3g}' for x in mags)}, as an integrator chain "
                        "under zero-order hold: exact where the plant is one)",
                        "choose slower poles or a shorter sample time")
        return tuple(coefficients), (tuple(poles) if poles else None), sampled, stable
