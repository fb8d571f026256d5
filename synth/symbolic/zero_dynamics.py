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
triangular and its eta-block is the zero dynamics' Jacobian.

Example:
    >>> from synth import analyze, load_model
    >>> z = analyze(load_model("examples/hydraulic_cylinder.yaml")).zero_dynamics
    >>> z.dimension, z.coordinates
    (1, ('x4',))
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import sympy

from synth.model.expressions import symbol
from synth.symbolic.casadi_bridge import Translator, choose_inputs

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
    equilibria, unresolved = [], []
    for name, x0, d0, ref in points:
        label = name or "sampled point"
        if ref is None:   # no scenario: hold the outputs where the sampled point has them
            xi0 = np.asarray(fns(x0, d0)[1]).ravel()
            ref = [float(xi0[k]) for k in np.cumsum([0] + [o.relative_degree for o in outputs[:-1]])]
        found = _equilibrium(fns, x0, d0, ref, outputs, model)
        if isinstance(found, str):
            unresolved.append((label, found))
            continue
        jac, dxi, u = (np.asarray(v) for v in found[1:])
        if not (np.all(np.isfinite(jac)) and np.all(np.isfinite(dxi))):
            unresolved.append((label, "the linearization is not finite at the equilibrium"))
            continue
        at = eta if eta is not None else _coordinates(dxi, dim)
        t = np.vstack([dxi, np.eye(n)[list(at)]])
        if len(at) < dim or abs(np.linalg.cond(t)) > 1e14:
            unresolved.append((label, "the outputs' derivatives do not complete to coordinates there"))
            continue
        mixed = t @ jac @ np.linalg.inv(t)
        q = mixed[r_total:, r_total:]
        eig = np.linalg.eigvals(q)
        tol = 1e-9 * max(1.0, float(np.linalg.norm(mixed)))
        equilibria.append(Equilibrium(name, tuple(ref), tuple(float(v) for v in found[0]),
                                      tuple(float(v) for v in u.ravel()),
                                      tuple(complex(e) for e in sorted(eig, key=lambda z: (z.real, z.imag))),
                                      _classify(eig, tol)))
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


def _equilibrium(fns, x0, d0, ref, outputs, model):
    """The equilibrium on the tracking manifold nearest x0 (Levenberg-Marquardt, scaled), or why none.

    Output derivatives that are plain states (x1 = y_rt, x2 = y_rt' for the
    cylinder) are fixed exactly rather than solved for: iterates that hover
    around x2 = 0 would otherwise jump between the arms of a friction law.
    """
    from scipy.optimize import least_squares
    target = []
    for o, yr in zip(outputs, ref):
        target += [yr] + [0.0] * (o.relative_degree - 1)
    target = np.array(target)
    x_fixed = np.array(x0, dtype=float)
    free = np.ones(len(x0), dtype=bool)
    phis = [phi for o in outputs for phi in o.derivatives]
    for k, phi in enumerate(phis):
        if phi in model.state_syms:
            j = model.state_syms.index(phi)
            x_fixed[j], free[j] = target[k], False
    scale = np.maximum(np.abs(x0), 1e-3 * max(1.0, float(np.max(np.abs(x0)))))
    scale = np.where(scale > 0, scale, 1.0)

    def full(z):
        x = x_fixed.copy()
        x[free] = z * scale[free]
        return x

    def parts(z):
        f, xi, jf, jxi, _ = fns(full(z), d0)
        res = np.concatenate([np.asarray(xi).ravel() - target, np.asarray(f).ravel()])
        return res, (np.vstack([np.asarray(jxi), np.asarray(jf)]) * scale)[:, free]

    z0 = x_fixed[free] / scale[free]
    res0, jac0 = parts(z0)
    if not (np.all(np.isfinite(res0)) and np.all(np.isfinite(jac0))):
        return "the law at zero error is not finite there (singular decoupling matrix or outside the domain)"
    slopes = np.linalg.norm(jac0, axis=1)
    names = [f"{o.name}" + "'" * k for o in outputs for k in range(o.relative_degree)] + \
        [f"{s.name}'" for s in model.states]
    for k in range(len(res0)):
        # an equation that does not move with the free states and does not hold: no search helps
        if slopes[k] == 0 and abs(res0[k]) > RESIDUAL_TOL * max(1.0, abs(target[k]) if k < len(target) else 1.0):
            value = res0[k] + (target[k] if k < len(target) else 0.0)
            return (f"no equilibrium of the zero dynamics: {names[k]} = {value:.6g} there and it does not "
                    "depend on the states the tracking leaves free")
    weights = 1.0 / np.maximum(slopes, 1e-12 * max(float(slopes.max()), 1e-300))
    if free.any():
        try:
            with np.errstate(all="ignore"):
                sol = least_squares(lambda z: parts(z)[0] * weights, z0,
                                    jac=lambda z: parts(z)[1] * weights[:, None], method="lm",
                                    xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=200 * len(x0))
        except (ValueError, np.linalg.LinAlgError):
            # least_squares refuses residuals that overflow once weighted.
            return "no equilibrium of the zero dynamics found near it (the residual is not finite)"
        z, fun = sol.x, sol.fun
    else:
        z, fun = z0, res0 * weights
    residual = float(np.max(np.abs(fun))) if fun.size else 0.0
    if not np.isfinite(residual) or residual > RESIDUAL_TOL:
        return "no equilibrium of the zero dynamics found near it (the search did not converge)"
    xs = full(z)
    return (xs,) + tuple(fns(xs, d0))[2:]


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
