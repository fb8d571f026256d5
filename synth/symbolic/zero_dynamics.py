"""Zero dynamics: what the states the outputs do not fix do under perfect tracking.

With n - sum(r) > 0 the law leaves internal dynamics.  Under perfect tracking
of a constant reference the outputs and their first r_i - 1 derivatives are
fixed (xi(x) = xi_ref) and the inputs are the law at zero error, u*(x), the
solution of A(x) u = -b(x) on the branch that agrees with its own sign.  The
zero dynamics are the closed loop x' = f(x, u*(x), d) on that manifold.  They
are described here in the model's own states: the equations of the states
chosen as coordinates eta (those that complete xi to a coordinate system at
the operating point), the constraints that fix the others, and, per operating
point (each scenario's initial state, reference and disturbance at t = 0), the
equilibrium nearest to it and the eigenvalues of the zero dynamics' linearization
there: in the coordinates (xi, eta) the closed-loop Jacobian is block
triangular and its eta-block is the zero dynamics' Jacobian.  The equilibria are
searched from the operating point in arithmetic that is the same on every
machine (`symbolic.precise`, and linear algebra in Python floats in a fixed
order), the eigenvalues computed by mpmath, so the numbers the manifest and the
report carry do not depend on the CPU, libm or BLAS.

Example:
    >>> from synth import analyze, load_model
    >>> z = analyze(load_model("examples/hydraulic_cylinder.yaml")).zero_dynamics
    >>> z.dimension, z.coordinates
    (1, ('x4',))
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import mpmath
import numpy as np
import sympy

from synth.model.expressions import symbol
from synth.symbolic.casadi_bridge import Translator, choose_inputs
from synth.symbolic.precise import DIGITS, PreciseFunction

#: scaled residual below which an equilibrium counts as found
RESIDUAL_TOL = 1e-9


@dataclass(frozen=True)
class Equilibrium:
    """An equilibrium of the zero dynamics near an operating point, and its local stability."""
    scenario: str | None
    reference: tuple[float, ...]
    state: tuple[float, ...]
    inputs: tuple[float, ...]
    eigenvalues: tuple[complex, ...]
    #: True: all eigenvalues in the open left half plane; False: one in the right; None: critical
    stable: bool | None


@dataclass(frozen=True)
class ZeroDynamics:
    """The internal dynamics under perfect tracking (see the module doc)."""
    dimension: int
    coordinates: tuple[str, ...]
    #: (state, its equation with u = u*) for each coordinate
    equations: tuple[tuple[str, str], ...]
    #: the tracking manifold: y_i^(k) = y_rt,i^(k), k < r_i
    constraints: tuple[str, ...]
    equilibria: tuple[Equilibrium, ...]
    #: (operating point, why no equilibrium was found there)
    unresolved: tuple[tuple[str, str], ...] = ()
    #: inputs that appear in the equations: there they stand for the law at zero error
    inputs_in_equations: tuple[str, ...] = ()

    @property
    def unstable_equilibria(self) -> tuple[Equilibrium, ...]:
        """The equilibria (a scenario's, or the sampled operating point) where they are unstable."""
        return tuple(e for e in self.equilibria if e.stable is False)

    @property
    def stable(self) -> bool | None:
        """False if unstable anywhere it was checked, True if stable everywhere, else None (unknown)."""
        if self.dimension == 0:
            return True
        flags = [e.stable for e in self.equilibria]
        if False in flags:
            return False
        return True if flags and all(flags) else None


def _classify(eigenvalues: np.ndarray, tol: float) -> bool | None:
    if len(eigenvalues) == 0:
        return True
    worst = float(np.max(eigenvalues.real))
    return True if worst < -tol else False if worst > tol else None


def zero_dynamics(model, outputs, blocks, definitions, signal_symbol, base, text) -> ZeroDynamics:
    """Compute the zero dynamics of an analysis in progress.

    `outputs` are the OutputAnalysis rows, `blocks` the analysis blocks,
    `definitions` the input-free definitions, `signal_symbol(name, k)` the
    symbol of d^(k), `base` the sampled domain points (used when the model has
    no scenario), `text(expr)` the user-facing text of an expression.
    """
    n = len(model.states)
    r_total = sum(o.relative_degree for o in outputs)
    dim = n - r_total
    constraints = tuple(
        f"{text(phi)} = {o.name}_rt" + ("'" * k if k < 4 else f"^({k})")
        for o in outputs for k, phi in enumerate(o.derivatives))
    if dim <= 0:
        return ZeroDynamics(0, (), (), constraints, ())
    x = ca.SX.sym("x", n)
    d = ca.SX.sym("d", max(len(model.disturbances), 1))
    env = {s: x[k] for k, s in enumerate(model.state_syms)}
    env.update({p.sym: ca.SX(p.value) for p in model.parameters})
    for k, dv in enumerate(model.disturbances):
        env[dv.sym] = d[k]
        env.update({signal_symbol(dv.name, j): ca.SX(0) for j in range(1, n + 2)})
    shared = Translator(env)
    shared.bind(definitions)
    # NaN where no branch has a value: a singular decoupling matrix is no equilibrium
    u_star = choose_inputs(blocks, shared, lambda br: [-b for b in br.drift], model.input_syms,
                           [ca.SX(np.nan)] * len(model.inputs), 1e12)
    plant = Translator({**env, **dict(zip(model.input_syms, u_star))})
    plant.bind([(dd.sym, dd.expr) for dd in model.definitions])
    f_cl = ca.vertcat(*[plant(f) for f in model.dynamics])
    xi = ca.vertcat(*[shared(phi) for o in outputs for phi in o.derivatives])
    fns = ca.Function("zd", [x, d], [f_cl, xi, ca.jacobian(f_cl, x), ca.jacobian(xi, x), ca.vertcat(*u_star)])
    points = _operating_points(model, outputs, base)
    eta = _manifold_coordinates(fns, points, base, model, dim)
    precise = PreciseFunction(fns)
    equilibria, unresolved = [], []
    searched: dict = {}
    for name, x0, d0, ref in points:
        label = name or "sampled point"
        if ref is None:   # no scenario: hold the outputs where the sampled point has them
            xi0 = precise([x0, d0])[1]
            ref = [float(xi0[k]) for k in np.cumsum([0] + [o.relative_degree for o in outputs[:-1]])]
        key = (tuple(float(v) for v in x0), tuple(float(v) for v in d0), tuple(ref))
        if key not in searched:        # scenarios that start alike share one search
            searched[key] = _equilibrium(precise, x0, d0, ref, outputs, model)
        found = searched[key]
        if isinstance(found, str):
            unresolved.append((label, found))
            continue
        xs, jac, dxi, u = found
        if not all(math.isfinite(v) for row in jac + dxi for v in row):
            unresolved.append((label, "the linearization is not finite at the equilibrium"))
            continue
        at = eta if eta is not None else _coordinates(np.array(dxi, dtype=float), dim)
        with mpmath.workdps(DIGITS):      # the coordinate change and the eigenvalues, the same everywhere
            t = mpmath.matrix(len(dxi) + len(at), n)
            for i, row in enumerate(dxi):
                for k, v in enumerate(row):
                    t[i, k] = v
            for i, k in enumerate(at):
                t[len(dxi) + i, k] = 1
            try:
                inverse = mpmath.inverse(t) if len(at) == dim else None
            except ZeroDivisionError:
                inverse = None
            if inverse is None or mpmath.mnorm(t, 1) * mpmath.mnorm(inverse, 1) > 1e14:
                unresolved.append((label, "the outputs' derivatives do not complete to coordinates there"))
                continue
            mixed = t * mpmath.matrix(jac) * inverse
            q = mixed[r_total:, r_total:]
            eig = _eigenvalues(q) if dim else []
            size = float(max(mpmath.mnorm(mixed, "f"), 1))
        tol = 1e-9 * size
        # below the precision of a double against the loop's own size: zero (the same on every machine)
        eig = [complex(_snap(e.real, size), _snap(e.imag, size)) for e in eig]
        equilibria.append(Equilibrium(name, tuple(ref), tuple(float(v) for v in xs),
                                      tuple(_snap(float(v), _input_scale(model, j)) for j, v in enumerate(u)),
                                      tuple(sorted(eig, key=lambda z: (z.real, z.imag))),
                                      _classify(np.array(eig, dtype=complex), tol)))
    if eta is None:
        eta = tuple(range(n - dim, n))
    coords = tuple(model.states[j].name for j in eta)
    rhs = [model.dynamics[[s.name for s in model.states].index(c)] for c in coords]
    equations = tuple((c, text(e)) for c, e in zip(coords, rhs))
    late = {}
    for dd in model.definitions:   # in dependency order: the symbols each definition reaches
        late[dd.sym] = set().union(*(late.get(s, {s}) for s in dd.expr.free_symbols))
    reached = set().union(*(late.get(s, {s}) for e in rhs for s in e.free_symbols)) if rhs else set()
    inputs = tuple(u.name for u in model.inputs if u.sym in reached)
    return ZeroDynamics(dim, coords, equations, constraints, tuple(equilibria), tuple(unresolved), inputs)


def _manifold_coordinates(fns, points, base, model, dim) -> tuple[int, ...] | None:
    """The states that complete d xi / dx to a basis at the first operating point (then sampled
    point) where the outputs' derivatives have a finite Jacobian of full rank: the coordinates
    come from the tracking manifold, whether or not an equilibrium is found on it."""
    candidates = [(x0, d0) for _, x0, d0, _ in points]
    count = len(next(iter(base.values()))) if base else 0
    for k in range(count):
        x0 = np.array([base[s][k] for s in model.state_syms], dtype=float)
        d0 = np.array([base[dv.sym][k] if dv.sym in base else 0.0 for dv in model.disturbances] or [0.0])
        candidates.append((x0, d0))
    for x0, d0 in candidates:
        with np.errstate(all="ignore"):
            dxi = np.asarray(fns(x0, d0)[3])
        if np.all(np.isfinite(dxi)) and np.linalg.matrix_rank(dxi, tol=1e-9) == dxi.shape[0]:
            eta = _coordinates(dxi, dim)
            if len(eta) == dim:
                return eta
    return None


def _operating_points(model, outputs, base):
    """(scenario name, x0, d0, constant reference) per scenario, or one sampled point."""
    t = symbol("t")
    points = []
    for sc in model.scenarios:
        x0 = np.array([sc.initial_state[s.name] for s in model.states], dtype=float)
        d0 = np.array([float(sc.disturbance.get(dv.name, sympy.S.Zero).subs(t, 0))
                       for dv in model.disturbances] or [0.0])
        ref = [float(sc.reference[o.name].subs(t, 0)) for o in outputs]
        points.append((sc.name, x0, d0, ref))
    if not points:
        x0 = np.array([base[s][0] for s in model.state_syms], dtype=float)
        d0 = np.array([base[dv.sym][0] if dv.nominal is None else dv.nominal
                       for dv in model.disturbances] or [0.0])
        points.append((None, x0, d0, None))
    return points


def _eigenvalues(q) -> list[complex]:
    """The eigenvalues of an mpmath matrix, rounded to complex doubles (mpmath's eig returns its
    vectors too for a 1 x 1 matrix, whatever it is asked)."""
    if q.rows == 1:
        return [complex(q[0, 0])]
    return [complex(e) for e in mpmath.eig(q, left=False, right=False)]


def _snap(value: float, scale: float) -> float:
    """0 where |value| is below 1e-12 of the quantity's scale: what the double arithmetic of the
    search leaves of an exact zero (the cylinder's valve command at rest, about 1e-17)."""
    return 0.0 if abs(value) <= 1e-12 * scale else value


def _input_scale(model, j: int) -> float:
    u = model.inputs[j]
    return max([abs(v) for v in (u.min, u.max) if v is not None] + [1.0])


def _equilibrium(precise, x0, d0, ref, outputs, model):
    """The equilibrium on the tracking manifold nearest x0 (Levenberg-Marquardt in the scaled free
    states, from the operating point itself, in arithmetic that is the same on every machine:
    `symbolic.precise` evaluates the functions, the linear algebra is plain Python floats in a
    fixed order), with the closed-loop Jacobians there (lists, row-major), or why there is none.

    Output derivatives that are plain states (x1 = y_rt, x2 = y_rt' for the
    cylinder) are fixed exactly rather than solved for: iterates that hover
    around x2 = 0 would otherwise jump between the arms of a friction law.
    """
    target = []
    for o, yr in zip(outputs, ref):
        target += [float(yr)] + [0.0] * (o.relative_degree - 1)
    x_fixed = [float(v) for v in x0]
    free = [True] * len(x0)
    phis = [phi for o in outputs for phi in o.derivatives]
    for k, phi in enumerate(phis):
        if phi in model.state_syms:
            j = model.state_syms.index(phi)
            x_fixed[j], free[j] = target[k], False
    top = max(1.0, max(abs(v) for v in x_fixed))
    scale = [max(abs(v), 1e-3 * top) or 1.0 for v in x_fixed]
    index = [j for j in range(len(x0)) if free[j]]
    n, n_xi = len(x0), len(target)
    d0 = [float(v) for v in d0]

    def full(z):
        x = list(x_fixed)
        for k, j in enumerate(index):
            x[j] = z[k] * scale[j]
        return x

    def evaluate(z):
        f, xi, jf, jxi, u = precise([full(z), d0])
        res = [a - b for a, b in zip(xi, target)] + list(f)
        jac = [[jxi[j * n_xi + i] * scale[j] for j in index] for i in range(n_xi)] + \
              [[jf[j * len(f) + i] * scale[j] for j in index] for i in range(len(f))]
        return res, jac, (f, jf, jxi, u)

    z0 = [x_fixed[j] / scale[j] for j in index]
    res0, jac0, _ = evaluate(z0)
    if not all(math.isfinite(v) for row in [res0] + jac0 for v in row):
        return "the law at zero error is not finite there (singular decoupling matrix or outside the domain)"
    slopes = [math.sqrt(sum(v * v for v in row)) for row in jac0]
    names = [f"{o.name}" + "'" * k for o in outputs for k in range(o.relative_degree)] + \
        [f"{s.name}'" for s in model.states]
    for k in range(len(res0)):
        # an equation that does not move with the free states and does not hold: no search helps
        if slopes[k] == 0 and abs(res0[k]) > RESIDUAL_TOL * max(1.0, abs(target[k]) if k < n_xi else 1.0):
            value = res0[k] + (target[k] if k < n_xi else 0.0)
            return (f"no equilibrium of the zero dynamics: {names[k]} = {value:.6g} there and it does not "
                    "depend on the states the tracking leaves free")
    biggest = max(slopes, default=0.0)
    weights = [1.0 / max(s, 1e-12 * max(biggest, 1e-300)) for s in slopes]
    if index:
        z, fun = _levenberg_marquardt(evaluate, z0, weights)
    else:
        z, fun = z0, [r * w for r, w in zip(res0, weights)]
    if fun is None:
        return "no equilibrium of the zero dynamics found near it (the residual is not finite)"
    residual = max((abs(v) for v in fun), default=0.0)
    if not math.isfinite(residual) or residual > RESIDUAL_TOL:
        return "no equilibrium of the zero dynamics found near it (the search did not converge)"
    _, _, (f, jf, jxi, u) = evaluate(z)
    jac = [[jf[j * len(f) + i] for j in range(n)] for i in range(len(f))]
    dxi = [[jxi[j * n_xi + i] for j in range(n)] for i in range(n_xi)]
    return full(z), jac, dxi, u


#: iterations of the equilibrium search, at most (each tries at most STEP_TRIALS dampings)
MAX_ITERATIONS = 100
STEP_TRIALS = 12


def _levenberg_marquardt(evaluate, z0, weights):
    """(z, weighted residual) minimizing the weighted residual from z0 in Python floats (the same
    operations in the same order on every machine); (z, None) where it is not finite.  Steps solve
    (J'J + lambda diag(J'J)) dz = -J'r; lambda shrinks after a step that lowers the residual and
    grows after one that does not."""
    def weighted(res, jac):
        return [v * w for v, w in zip(res, weights)], [[v * w for v in row] for row, w in zip(jac, weights)]

    def finite(r, j):
        return all(math.isfinite(v) for v in r) and all(math.isfinite(v) for row in j for v in row)

    z = list(z0)
    res, jac, _ = evaluate(z)
    r, j = weighted(res, jac)
    if not finite(r, j):
        return z, None
    cost = sum(v * v for v in r)
    lam = 1e-3
    m = len(z)
    for _ in range(MAX_ITERATIONS):
        if cost == 0.0:
            break
        jtj = [[sum(j[i][a] * j[i][b] for i in range(len(j))) for b in range(m)] for a in range(m)]
        g = [sum(j[i][a] * r[i] for i in range(len(j))) for a in range(m)]
        improved = False
        for _ in range(STEP_TRIALS):
            a = [[jtj[p][q] + (lam * (jtj[p][p] if jtj[p][p] > 0 else 1.0) if p == q else 0.0) for q in range(m)]
                 for p in range(m)]
            dz = _solve(a, [-v for v in g])
            if dz is None:
                lam *= 10
                continue
            trial = [zk + dk for zk, dk in zip(z, dz)]
            res_t, jac_t, _ = evaluate(trial)
            r_t, j_t = weighted(res_t, jac_t)
            cost_t = sum(v * v for v in r_t) if finite(r_t, j_t) else math.inf
            if cost_t < cost:
                step = max(abs(d) for d in dz)
                z, r, j, cost = trial, r_t, j_t, cost_t
                lam = max(lam / 10, 1e-15)
                improved = step > 1e-15 * max(max(abs(v) for v in z), 1.0)
                break
            lam *= 10
        if not improved:
            break
    return z, r


def _solve(a: list[list[float]], b: list[float]) -> list[float] | None:
    """a x = b by Gaussian elimination with partial pivoting (the first largest pivot), in a fixed
    order; None where a is singular."""
    n = len(b)
    m = [list(row) + [v] for row, v in zip(a, b)]
    for c in range(n):
        p = max(range(c, n), key=lambda i: abs(m[i][c]))
        if m[p][c] == 0.0 or not math.isfinite(m[p][c]):
            return None
        m[c], m[p] = m[p], m[c]
        for i in range(c + 1, n):
            f = m[i][c] / m[c][c]
            if f:
                m[i] = [x - f * y for x, y in zip(m[i], m[c])]
    x = [0.0] * n
    for i in reversed(range(n)):
        x[i] = (m[i][n] - sum(m[i][k] * x[k] for k in range(i + 1, n))) / m[i][i]
    return x


def _coordinates(dxi: np.ndarray, dim: int) -> tuple[int, ...]:
    """States that complete the rows of d xi / dx to a basis (the last ones first)."""
    n = dxi.shape[1]
    rows = [r / max(np.linalg.norm(r), 1e-300) for r in dxi]
    chosen: list[int] = []
    for j in reversed(range(n)):
        trial = np.array(rows + [np.eye(n)[k] for k in chosen + [j]])
        if np.linalg.matrix_rank(trial, tol=1e-9) == len(trial):
            chosen.append(j)
            if len(chosen) == dim:
                break
    return tuple(sorted(chosen))
