"""CasADi emitter: the law (and the plant) as `casadi.Function`s, built from SymPy.

`control_function` builds `<name>_control(x, ref, dist, p) -> u` from the same
symbolic law as the C (not from the C), with the same branch choice, fallback
and saturation through `if_else`/`fmin`/`fmax`; `emit_casadi` serializes it to
`<name>.casadi`; with measurements, `estimator_function` (the estimator of
`<name>_step`) goes to `<name>_estimator.casadi`.  `plant_function` gives the right-hand side
`<name>_plant(x, u, dist, p) -> xdot` for users who simulate or optimize.

Example:
    >>> from synth import api
    >>> law = api.derive_law(api.analyze(api.load_model("examples/hydraulic_cylinder.yaml")))  # doctest: +SKIP
    >>> control_function(law).name()  # doctest: +SKIP
    'hydraulic_cylinder_control'
"""
from __future__ import annotations

import math
import tempfile
from pathlib import Path

import casadi as ca

from synth.symbolic.casadi_bridge import Translator, choose_inputs
from synth.symbolic.contract import SINGULAR_LIMIT, fallback_value
from synth.symbolic.interface import Interface
from synth.model.expressions import symbol
from synth.symbolic.law import ControlLaw
from synth.model.model import Model

def _arguments(*groups):
    """One SX vector per (name, symbols) group, and the map from each symbol to its entry."""
    vectors, env = [], {}
    for name, syms in groups:
        vec = ca.SX.sym(name, len(syms))
        vectors.append(vec)
        env.update({sym: vec[k] for k, sym in enumerate(syms)})
    return vectors, env


def control_function(law: ControlLaw) -> ca.Function:
    """`<name>_control(x, ref, dist, p) -> u`; p is every params field in manifest order.

    Example:
        >>> from synth import analyze, derive_law, load_model
        >>> f = control_function(derive_law(analyze(load_model("tests/models/pendulum.yaml"))))
        >>> f.name(), f.name_in(), float(f([0, 0], [0, 0, 0], [0], [1, .5, 9.81, .1, 2, 100, 20]))
        ('pendulum_control', ['x', 'ref', 'dist', 'p'], 0.0)
    """
    m = law.model
    iface = Interface.of(law)
    (x, ref, dist, p), env = _arguments(
        ("x", [s.sym for s in m.states]), ("ref", [s.sym for s in law.references]),
        ("dist", [s.sym for s in law.disturbances]), ("p", [symbol(f.field) for f in iface.params]))
    shared = Translator(env)
    shared.bind(law.definitions)
    u = [ca.SX(fallback_value(lo, hi)) for _, lo, hi in iface.inputs]
    u = choose_inputs(law.blocks, shared, lambda br: br.rhs, m.input_syms, u, SINGULAR_LIMIT["double"],
                      list(iface.on_singular))
    for j, (_, lo, hi) in enumerate(iface.inputs):
        if lo is not None:
            u[j] = ca.fmax(u[j], lo)
        if hi is not None:
            u[j] = ca.fmin(u[j], hi)
    return ca.Function(f"{m.name}_control", [x, ref, dist, p], [ca.vertcat(*u)],
                       ["x", "ref", "dist", "p"], ["u"])


def plant_function(model: Model) -> ca.Function:
    """`<name>_plant(x, u, dist, p) -> xdot` with the model parameters as p (model order).

    Input-sign branches become `if_else` on u, so the function is the plant as
    modelled on both sides of every switch.  `dist` holds the disturbances
    themselves (no derivatives).

    Example:
        >>> from synth import load_model
        >>> f = plant_function(load_model("tests/models/first_order.yaml"))
        >>> float(f([1.0], [1.0], [0.0], [0.5, 0.02, 0.1]))
        0.16
    """
    (x, u, d, p), env = _arguments(
        ("x", model.state_syms), ("u", model.input_syms), ("dist", model.disturbance_syms),
        ("p", [q.sym for q in model.parameters]))
    tr = Translator(env)
    tr.bind([(dd.sym, dd.expr) for dd in model.definitions])
    xdot = ca.vertcat(*[tr(f) for f in model.dynamics])
    return ca.Function(f"{model.name}_plant", [x, u, d, p], [xdot], ["x", "u", "dist", "p"], ["xdot"])


def emit_casadi(law: ControlLaw) -> dict[str, str]:
    """`{"<name>.casadi": ...}`: the control function in CasADi's file format (text).

    CasADi writes that format only to a file, so it goes through a private
    temporary directory; load the result with `casadi.Function.load(path)`.

    Example:
        >>> from synth import analyze, derive_law, load_model
        >>> list(emit_casadi(derive_law(analyze(load_model("tests/models/pendulum.yaml")))))
        ['pendulum.casadi']
    """
    out = {}
    functions = [(f"{law.model.name}.casadi", control_function(law)),
                 (f"{law.model.name}_estimator.casadi", estimator_function(law))]
    with tempfile.TemporaryDirectory() as tmp:
        for name, function in functions:
            if function is None:
                continue
            path = Path(tmp) / "f.casadi"
            function.save(str(path))
            out[name] = path.read_text(encoding="ascii")
    return out


def estimator_function(law: ControlLaw) -> ca.Function | None:
    """The estimator of `<name>_step` as `<name>_estimator`, from the same design as the C (None
    without measurements).  EKF: `(z, P, meas, u, p) -> (z_post, P_post, z_next, P_next)`, P
    row-major in scaled coordinates, u the input the model assumes (the state's u[]); its
    Jacobians come from CasADi's own differentiation, not from synth's chain rule, so the
    two implementations check each other.  Filters: `(filt, meas, p) -> (filt_next)`.

    Example:
        >>> from synth import analyze, derive_law, load_model
        >>> f = estimator_function(derive_law(analyze(load_model("examples/hydraulic_cylinder.yaml"))))
        >>> f.name(), f.name_in(), f.name_out()
        ('hydraulic_cylinder_estimator', ['z', 'P', 'meas', 'u', 'p'], ['z_post', 'P_post', 'z_next', 'P_next'])
    """
    from synth.symbolic.estimator import estimator_of
    design = estimator_of(law)
    if design is None:
        return None
    iface = Interface.of(law)
    nm = len(design.measurements)
    if design.kind == "filters":
        p = ca.SX.sym("p", len(iface.params))
        field = {f.field: p[k] for k, f in enumerate(iface.params)}
        return _filters_function(design, field, ca.SX.sym("meas", nm), p)
    ekf = EkfGraph(law)
    Z, PF, MEAS, U, PP = (ca.MX.sym(n, k) for n, k in (("z", ekf.nz), ("P", ekf.nz ** 2), ("meas", nm),
                                                        ("u", len(law.model.inputs)), ("p", len(iface.params))))
    z_post, p_post = ekf.update(Z, PF, MEAS, PP)
    z_next, p_next = ekf.predict(z_post, p_post, U, ekf.law_params(PP, z_post, p_post))
    return ca.Function(f"{law.model.name}_estimator", [Z, PF, MEAS, U, PP], [z_post, p_post, z_next, p_next],
                       ["z", "P", "meas", "u", "p"], ["z_post", "P_post", "z_next", "P_next"])


def change_function(law: ControlLaw) -> ca.Function | None:
    """What `<name>_step`'s reaches grow by, as CasADi: `(z, P, meas, u, p) -> change`, the variance of
    each z entry's change over the prediction that P carries after the update, diag((Phi - I) P
    (Phi - I)') in scaled coordinates, Phi from CasADi's own differentiation of the RK4 map (the C
    forms it as (Phi P Phi')_ii - 2 (Phi P)_ii + P_ii); None without an EKF.

    Example:
        >>> from synth import analyze, derive_law, load_model
        >>> f = change_function(derive_law(analyze(load_model("examples/hydraulic_cylinder.yaml"))))
        >>> f.name_in(), f.name_out()
        (['z', 'P', 'meas', 'u', 'p'], ['change'])
    """
    from synth.symbolic.estimator import estimator_of
    design = estimator_of(law)
    if design is None or design.kind != "ekf":
        return None
    ekf = EkfGraph(law)
    Z, PF, MEAS, U, PP = (ca.MX.sym(n, k) for n, k in (("z", ekf.nz), ("P", ekf.nz ** 2), ("meas", ekf.nm),
                                                        ("u", len(law.model.inputs)),
                                                        ("p", len(Interface.of(law).params))))
    z_post, p_post = ekf.update(Z, PF, MEAS, PP)
    _, _, change = ekf.predict(z_post, p_post, U, ekf.law_params(PP, z_post, p_post), change=True)
    return ca.Function(f"{law.model.name}_change", [Z, PF, MEAS, U, PP], [change],
                       ["z", "P", "meas", "u", "p"], ["change"])


class EkfGraph:
    """The EKF of `<name>_step` as CasADi MX pieces over the SX model and measurement functions
    (one copy of each in a graph, not one per RK4 stage): `update` and `predict`, with P
    row-major in scaled coordinates as the C stores it."""

    def __init__(self, law: ControlLaw):
        from synth.symbolic.estimator import TANGENT_LIMIT, estimator_of
        self.design = design = estimator_of(law)
        m = law.model
        iface = Interface.of(law)
        self.nz = nz = len(design.z)
        self.nm = nm = len(design.measurements)
        p = ca.SX.sym("p", len(iface.params))
        field = {f.field: p[k] for k, f in enumerate(iface.params)}
        z, u = ca.SX.sym("z", nz), ca.SX.sym("u", len(m.inputs))
        env = {q.sym: field[q.name] for q in m.parameters}
        env.update({f.sym: field[str(f.sym)] for f in law.jump_fields})
        env.update({s: z[i] for i, s in enumerate(design.z)})      # estimated parameters are in z
        env.update({s.sym: u[j] for j, s in enumerate(m.inputs)})
        tr = Translator(env)
        tr.bind([(s, e) for s, e in design.definitions if not str(s).startswith("synth__D_")])
        self.scale = scale = ca.DM(list(design.z_scale))
        f = ca.vertcat(*[tr(e) for e in design.f])
        a_scaled = ca.jacobian(f, z) * ca.mtimes(1 / scale, scale.T)
        # the model evaluated inside its box (as the C: the Jacobian at the clamped point, not through
        # the clamp)
        f, a_scaled = ca.substitute([f, a_scaled], [z], [in_box(z, design.model_box)])
        if design.jac_steep:
            # an entry holding the derivative of a root bounded as the C bounds it: h |A_ij| <= TANGENT_LIMIT
            limit = TANGENT_LIMIT * design.substeps / field["T_s"]
            for i, j in design.jac_steep:
                a_scaled[i, j] = ca.fmin(ca.fmax(a_scaled[i, j], -limit), limit)
        self.model = ca.Function("model", [z, u, p], [f, a_scaled])
        self.flow = ca.Function("flow", [z, u, p], [f])      # without the Jacobian (z alone)
        h = ca.vertcat(*[tr(e) for e in design.h])
        h_jac = ca.jacobian(h, z) * ca.mtimes(ca.DM.ones(nm, 1), scale.T)
        self.meas = ca.Function("meas", [z, p], [h, h_jac])
        self.fields = [f.field for f in iface.params]

    def _arg(self, PP):
        return {name: PP[k] for k, name in enumerate(self.fields)}

    def law_params(self, PP, z_post, p_post):
        """The params `<name>_step` gives the law and the prediction: the estimated parameters from
        z_post and, where the law takes its jumps in expectation, the posterior std of those states."""
        design, law = self.design, self.design.law
        out = [PP[k] for k in range(len(self.fields))]
        for name, i, _, _ in design.parameters_estimated:
            out[self.fields.index(name)] = z_post[i]
        out = step_gains(law, self.fields, out)
        if law.schedule_gains:
            out = schedule_gains(design, self.fields, out, z_post)
        if law.jump_fields:
            names = [s.name for s in law.model.states]
            for f in law.jump_fields:
                i = names.index(f.state)
                d = p_post[i * (self.nz + 1)]
                out[self.fields.index(str(f.sym))] = ca.if_else(d > 0, design.z_scale[i] * ca.sqrt(d), 0)
        return ca.vertcat(*out)

    def update(self, Z, PF, MEAS, PP):
        """(z_post, P_post): one measurement at a time, the Jacobian taken at the prediction, a reading
        beyond its gate not fused; the estimated parameters projected onto their ranges, as the C
        (whose Joseph form equals this update in exact arithmetic; its fault handling, the counters,
        resets and the covariance repair, is not part of this function)."""
        design, nz, arg = self.design, self.nz, self._arg(PP)
        hv, H = self.meas(Z, PP)
        P = ca.reshape(PF, nz, nz).T          # row-major in, as the C stores it
        dz = ca.MX.zeros(nz, 1)
        for i, ((rf, _), (gf, _)) in enumerate(zip(design.meas_noise, design.gates)):
            row = H[i, :]
            nu = MEAS[i] - hv[i] - ca.mtimes(row, dz)
            ph = ca.mtimes(P, row.T)
            var = ca.mtimes(row, ph) + arg[rf] ** 2
            ok = ca.logic_and(var > 0, nu * nu <= arg[gf] ** 2 * var)    # inside its gate
            g = ph / var
            dz = ca.if_else(ok, dz + g * nu, dz)
            P = ca.if_else(ok, P - ca.mtimes(g, ph.T), P)
        return self._project(Z + self.scale * dz, P), _flat(_covariance(P, nz), nz)

    def _project(self, z_post, P):
        """The estimated parameters projected onto their declared ranges in the metric of P (the
        states correlated with one move with it), as the C."""
        for _, i, lo, hi in self.design.parameters_estimated:
            bound = ca.if_else(z_post[i] < lo, lo, ca.if_else(z_post[i] > hi, hi, z_post[i]))
            pii = P[i, i]
            g = ca.if_else(ca.logic_and(bound != z_post[i], pii > 0), (bound - z_post[i]) / self.design.z_scale[i] / pii, 0)
            z_post = z_post + self.scale * P[:, i] * g
            z_post[i] = bound
        for _, i, lo, hi in self.design.parameters_estimated:
            # a later projection's correlated move may have taken an earlier one out again: clamped
            z_post[i] = ca.fmin(ca.fmax(z_post[i], lo), hi)
        return z_post

    def frozen_gain(self, Z, PF, PP):
        """(K, P_post) of the update linearized at the prediction Z with its covariance P: with the
        measurement Jacobian H there, the sequential scalar updates are the batch update
        K = S P Hs^T (Hs P Hs^T + R)^-1 (S the scale, Hs = H S).  K is nz x nm, flattened row-major."""
        design, nz, arg = self.design, self.nz, self._arg(PP)
        _, H = self.meas(Z, PP)
        P = ca.reshape(PF, nz, nz).T
        R = ca.diag(ca.vertcat(*[arg[rf] ** 2 for rf, _ in design.meas_noise]))
        ph = ca.mtimes(P, H.T)
        gain = ca.mtimes(ph, ca.inv(ca.mtimes(H, ph) + R))
        p_post = P - ca.mtimes(gain, ph.T)
        return _flat(ca.mtimes(ca.diag(self.scale), gain), nz, self.nm), _flat(p_post, nz)

    def update_frozen(self, Z, K, MEAS, PP):
        """z_post of the update with the gain K frozen (from `frozen_gain`); the linearization holds the
        estimated parameters inside their ranges, where the projection does nothing."""
        nz = self.nz
        hv, _ = self.meas(Z, PP)
        return Z + ca.mtimes(ca.reshape(K, self.nm, nz).T, MEAS - hv)

    def predict(self, z_post, PF, U, PP, covariance: bool = True, change: bool = False):
        """(z_next, P_next): RK4 substeps of the model and of its tangent (each stage's own
        Jacobian); without `covariance`, z_next alone (P_next is None); with `change` also the
        variance of each entry's change that P carries, diag((Phi - I) P (Phi - I)')."""
        design, nz, arg, model = self.design, self.nz, self._arg(PP), self.model
        h_step = arg["T_s"] / design.substeps
        zk, phi = z_post, ca.MX.eye(nz)
        if not covariance:
            flow = self.flow
            for _ in range(design.substeps):
                k1 = flow(zk, U, PP)
                k2 = flow(zk + h_step / 2 * k1, U, PP)
                k3 = flow(zk + h_step / 2 * k2, U, PP)
                k4 = flow(zk + h_step * k3, U, PP)
                zk = zk + h_step / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            return zk, None
        for _ in range(design.substeps):
            k1, a1 = model(zk, U, PP)
            k2, a2 = model(zk + h_step / 2 * k1, U, PP)
            k3, a3 = model(zk + h_step / 2 * k2, U, PP)
            k4, a4 = model(zk + h_step * k3, U, PP)
            t1 = ca.mtimes(a1, phi)
            t2 = ca.mtimes(a2, phi + h_step / 2 * t1)
            t3 = ca.mtimes(a3, phi + h_step / 2 * t2)
            t4 = ca.mtimes(a4, phi + h_step * t3)
            phi = phi + h_step / 6 * (t1 + 2 * t2 + 2 * t3 + t4)
            zk = zk + h_step / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        P = ca.reshape(PF, nz, nz).T
        p_next = ca.mtimes(ca.mtimes(phi, P), phi.T)
        noise = ca.vertcat(*[(arg[qf] / design.z_scale[i]) ** 2 * arg["T_s"]
                             for i, (qf, _) in enumerate(design.process_noise)])
        p_next = 0.5 * (p_next + p_next.T) + ca.diag(noise)
        if change:
            moved = phi - ca.MX.eye(nz)
            return zk, _flat(_covariance(p_next, nz), nz), ca.diag(ca.mtimes(ca.mtimes(moved, P), moved.T))
        return zk, _flat(_covariance(p_next, nz), nz)


def step_gains(law: ControlLaw, fields: list[str], values: list) -> list:
    """The params `<name>_step` gives the law: `values` with the gains of step_poles in place of the
    full-state configuration's (unchanged where the model gives none)."""
    out = list(values)
    for gain, step in law.step_overrides:
        out[fields.index(gain)] = values[fields.index(step)]
    return out


def schedule_gains(design, fields: list[str], values: list, z) -> list:
    """`values` with the law's gains replaced by the schedule's mixture at the estimates in `z`, in
    the C's order of operations (`c.estimator.schedule_terms`)."""
    law = design.law
    sc = law.model.controller.schedule
    estimated = {name: (i, lo, hi) for name, i, lo, hi in design.parameters_estimated}
    ts = []
    for i, lo, hi in (estimated[name] for name in sc.over):
        t = (z[i] - lo) / (hi - lo)
        ts.append(ca.if_else(t > 0, ca.if_else(t > 1, 1, t), 0))
    out = list(values)
    for j, g in enumerate(law.gains):
        total = None
        for k, corner in enumerate(law.schedule_gains):
            term = None
            for i in range(len(sc.over)):
                factor = ts[i] if k >> i & 1 else 1 - ts[i]
                term = factor if term is None else term * factor
            term = term * values[fields.index(str(corner[j].sym))]
            total = term if total is None else total + term
        out[fields.index(str(g.sym))] = total
    return out


def _covariance(P, n: int):
    """P as the C keeps it (its health check): symmetric, each variance inside the double bounds of
    the scaled coordinates (the C's repair of a matrix that is not positive definite is not here)."""
    from synth.symbolic.contract import VARIANCE_BOUNDS
    lo, hi = VARIANCE_BOUNDS["double"]
    P = 0.5 * (P + P.T)
    for i in range(n):
        d = P[i, i]
        P[i, i] = ca.if_else(d < lo, lo, ca.if_else(d > hi, hi, d))
    return P


def _flat(M, n: int, cols: int | None = None):
    """An n x cols matrix (square by default) as the row-major vector the C stores."""
    return ca.reshape(M.T, n * (cols or n), 1)


def _filters_function(design, field, meas, p) -> ca.Function:
    """The derivative filters' sample: each cascade's closed-form coefficients from its corner and T_s."""
    n_total = sum(f.order for f in design.filters)
    filt = ca.SX.sym("filt", n_total)
    out, pos = [], 0
    for fl in design.filters:
        a = field[fl.corner] * field["T_s"]
        e = ca.exp(-a)
        phi = [e * a ** k / math.factorial(k) for k in range(fl.order)]
        gamma = [ca.if_else(a >= 1, 1 - e * sum(a ** k / math.factorial(k) for k in range(mm + 1)),
                            e * sum(a ** k / math.factorial(k) for k in range(mm + 1, mm + 40)))
                 for mm in range(fl.order)]
        xi = [filt[pos + i] for i in range(fl.order)]
        y = meas[fl.meas]
        out += [sum(phi[i - j] * xi[j] for j in range(i + 1)) + gamma[i] * y for i in range(fl.order)]
        pos += fl.order
    return ca.Function(f"{design.model.name}_estimator", [filt, meas, p], [ca.vertcat(*out)],
                       ["filt", "meas", "p"], ["filt_next"])


class StepGraph:
    """`<name>_step` without its reference prefilter, as CasADi MX: the estimator's update (EKF) or
    derivative filters, the law on what they give, the overlap compensation and clipping, and the
    EKF's prediction with the input the model assumes.  `ref` is in the law's layout (the prefilter
    acts on the setpoint alone, outside any loop).  Used by the sampled-loop analysis and to check
    the C step."""

    def __init__(self, law: ControlLaw):
        from synth.symbolic.estimator import estimator_of
        self.law = law
        self.design = design = estimator_of(law)
        self.iface = Interface.of(law)
        self.control = control_function(law)
        self.ekf = EkfGraph(law) if design.kind == "ekf" else None
        self.fields = [f.field for f in self.iface.params]
        if design.kind == "filters":
            p = ca.SX.sym("p", len(self.fields))
            field = {f: p[k] for k, f in enumerate(self.fields)}
            self.filters = _filters_function(design, field, ca.SX.sym("meas", len(design.measurements)), p)

    @property
    def state_size(self) -> int:
        """Entries of the estimator's own state: z (EKF) or the filters' cascades."""
        d = self.design
        return len(d.z) if d.kind == "ekf" else sum(f.order for f in d.filters)

    def __call__(self, est, PF, MEAS, REF, PP, frozen=None):
        """dict(u: the command, est_next, model_u: the input the estimator's model assumes, and for the
        EKF z_post, P_post).  With `frozen` = (K, P_post) the EKF's update uses that gain (a
        linearization of the loop along a run, `EkfGraph.frozen_gain`) and PF is not read."""
        design, m = self.design, self.law.model
        nx = len(m.states)
        out = {}
        if self.ekf is not None:
            if frozen is None:
                z_post, p_post = self.ekf.update(est, PF, MEAS, PP)
            else:
                z_post, p_post = self.ekf.update_frozen(est, frozen[0], MEAS, PP), frozen[1]
            law_p = self.ekf.law_params(PP, z_post, p_post)
            x = in_box(z_post, design.model_box)[:nx]     # the law sees the estimate inside the box, as the C
            dist = [z_post[s[1]] if s[0] == "z" else ca.MX(0) for s in design.dist_source]
            out.update(z_post=z_post, P_post=p_post)
        else:
            filt = self.filters(est, MEAS, PP)
            law_p = PP if not self.law.step_overrides else \
                ca.vertcat(*step_gains(self.law, self.fields, [PP[k] for k in range(len(self.fields))]))
            x = ca.vertcat(*[self._source(s, filt, MEAS, PP) for s in design.x_source])
            dist = [self._source(s, filt, MEAS, PP) for s in design.dist_source]
            out["est_next"] = filt
        dist = ca.vertcat(*dist) if dist else ca.MX.zeros(max(len(self.iface.dist), 1), 1)
        u = self.control(x, REF, dist, law_p)
        cmd, model_u = [u[j] for j in range(len(m.inputs))], [u[j] for j in range(len(m.inputs))]
        arg = {f: PP[k] for k, f in enumerate(self.fields)}
        for j, field, _, band_field, _ in design.overlaps:
            cmd[j], model_u[j] = _overlap(u[j], arg[field], arg[band_field], self.iface.inputs[j][1:])
        cmd, model_u = ca.vertcat(*cmd), ca.vertcat(*model_u)
        if self.ekf is not None:
            out["est_next"], _ = self.ekf.predict(out["z_post"], out["P_post"], model_u, law_p, covariance=False)
        out.update(u=cmd, model_u=model_u)
        return out

    def _source(self, src, filt, MEAS, PP):
        """Where the law's input comes from: a measurement, a derivative of a filter cascade, or 0."""
        if src[0] == "meas":
            return MEAS[src[1]]
        if src[0] == "filter":
            fl = self.design.filters[src[1]]
            offset = sum(f.order for f in self.design.filters[:src[1]])
            w = PP[self.fields.index(fl.corner)]
            k, last = src[2], fl.order - 1
            return w ** k * sum(math.comb(k, i) * (-1) ** i * filt[offset + last - k + i] for i in range(k + 1))
        return ca.MX(0)


def in_box(z, boxes):
    """z with each entry that has a box ((lo, hi), either None) held inside it, as the C's `_clamped`
    (a NaN stays a NaN)."""
    out = [z[i] for i in range(z.shape[0])]
    for i, box in enumerate(boxes or ()):
        if box is not None:
            lo, hi = box
            if hi is not None:
                out[i] = ca.if_else(out[i] > hi, hi, out[i])
            if lo is not None:
                out[i] = ca.if_else(out[i] < lo, lo, out[i])
    return ca.vertcat(*out)


def _overlap(v, ov, band, limits):
    """(the command, what the overlapped valve makes of it as the zero-lapped model sees it): U +
    sign(U) overlap, linear inside |U| < band, clipped to the limits, as `<name>_step` does."""
    lo, hi = limits
    cmd = ca.if_else(ca.logic_and(band > 0, ca.fabs(v) < band), v * ((band + ov) / band),
                     ca.if_else(v != 0, v + ov * ca.sign(v), v))
    if hi is not None:
        cmd = ca.fmin(cmd, hi)
    if lo is not None:
        cmd = ca.fmax(cmd, lo)
    seen = ca.if_else(ca.fabs(cmd) >= band + ov, cmd - ov * ca.sign(cmd),
                      ca.if_else(band + ov > 0, cmd * (band / (band + ov)), cmd))
    return cmd, seen


def step_function(law: ControlLaw) -> ca.Function | None:
    """`<name>_step` (without the reference prefilter) as a CasADi function `(est, P, meas, ref, p) ->
    (u, est_next)`: est is z (EKF, P its covariance) or the filters' state (P empty), ref in the law's
    layout; None without measurements.

    Example:
        >>> from synth import analyze, derive_law, load_model
        >>> f = step_function(derive_law(analyze(load_model("examples/hydraulic_cylinder.yaml"))))
        >>> f.name_in(), f.name_out()
        (['est', 'P', 'meas', 'ref', 'p'], ['u', 'est_next'])
    """
    from synth.symbolic.estimator import estimator_of
    if estimator_of(law) is None:
        return None
    graph = StepGraph(law)
    n = graph.state_size
    np_ = n * n if graph.ekf is not None else 0
    est, PF, MEAS, REF, PP = (ca.MX.sym(name, k) for name, k in (
        ("est", n), ("P", np_), ("meas", len(graph.design.measurements)), ("ref", len(law.references)),
        ("p", len(graph.fields))))
    out = graph(est, PF, MEAS, REF, PP)
    return ca.Function(f"{law.model.name}_step", [est, PF, MEAS, REF, PP], [out["u"], out["est_next"]],
                       ["est", "P", "meas", "ref", "p"], ["u", "est_next"])
