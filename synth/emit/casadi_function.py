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
from synth.emit.c_code import SINGULAR_LIMIT, Interface, fallback_value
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
        ("dist", [s.sym for s in law.disturbances]), ("p", [symbol(f[0]) for f in iface.params]))
    shared = Translator(env)
    shared.bind(law.definitions)
    u = [ca.SX(fallback_value(lo, hi)) for _, lo, hi in iface.inputs]
    u = choose_inputs(law.blocks, shared, lambda br: br.rhs, m.input_syms, u, SINGULAR_LIMIT["double"])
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
    m = law.model
    iface = Interface.of(law)
    nm = len(design.measurements)
    p = ca.SX.sym("p", len(iface.params))
    field = {f[0]: p[k] for k, f in enumerate(iface.params)}
    meas = ca.SX.sym("meas", nm)
    if design.kind == "filters":
        return _filters_function(design, field, meas, p)
    nz = len(design.z)
    z, pflat, u = ca.SX.sym("z", nz), ca.SX.sym("P", nz * nz), ca.SX.sym("u", len(m.inputs))
    env = {s: z[i] for i, s in enumerate(design.z)}
    env.update({s.sym: u[j] for j, s in enumerate(m.inputs)})
    env.update({q.sym: field[q.name] for q in m.parameters})
    tr = Translator(env)
    tr.bind([(s, e) for s, e in design.definitions if not str(s).startswith("synth__D_")])
    scale = ca.DM(list(design.z_scale))
    f = ca.vertcat(*[tr(e) for e in design.f])
    a_scaled = ca.jacobian(f, z) * ca.mtimes(1 / scale, scale.T)
    model = ca.Function("model", [z, u, p], [f, a_scaled])
    h = ca.vertcat(*[tr(e) for e in design.h])
    h_jac = ca.jacobian(h, z) * ca.mtimes(ca.DM.ones(nm, 1), scale.T)
    meas_fn = ca.Function("meas", [z, p], [h, h_jac])
    # the sample itself is an MX graph calling these two SX functions: one copy of the model
    # in the file, not one per RK4 stage
    Z, PF, MEAS, U, PP = (ca.MX.sym(n, k) for n, k in (("z", nz), ("P", nz * nz), ("meas", nm),
                                                        ("u", len(m.inputs)), ("p", len(iface.params))))
    arg = {f[0]: PP[k] for k, f in enumerate(iface.params)}
    hv, H = meas_fn(Z, PP)
    P = ca.reshape(PF, nz, nz).T          # row-major in, as the C stores it
    # update: one measurement at a time, the Jacobian taken at the prediction
    dz = ca.MX.zeros(nz, 1)
    for i, (rf, _) in enumerate(design.meas_noise):
        row = H[i, :]
        nu = MEAS[i] - hv[i] - ca.mtimes(row, dz)
        ph = ca.mtimes(P, row.T)
        var = ca.mtimes(row, ph) + arg[rf] ** 2
        ok = var > 0
        g = ph / var
        dz = ca.if_else(ok, dz + g * nu, dz)
        P = ca.if_else(ok, P - ca.mtimes(g, ph.T), P)
    z_post = Z + scale * dz
    # prediction: RK4 substeps of the model and of its tangent (each stage's own Jacobian)
    h_step = arg["T_s"] / design.substeps
    zk, phi = z_post, ca.MX.eye(nz)
    for _ in range(design.substeps):
        k1, a1 = model(zk, U, PP)
        t1 = ca.mtimes(a1, phi)
        k2, a2 = model(zk + h_step / 2 * k1, U, PP)
        t2 = ca.mtimes(a2, phi + h_step / 2 * t1)
        k3, a3 = model(zk + h_step / 2 * k2, U, PP)
        t3 = ca.mtimes(a3, phi + h_step / 2 * t2)
        k4, a4 = model(zk + h_step * k3, U, PP)
        t4 = ca.mtimes(a4, phi + h_step * t3)
        zk = zk + h_step / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        phi = phi + h_step / 6 * (t1 + 2 * t2 + 2 * t3 + t4)
    p_next = ca.mtimes(ca.mtimes(phi, P), phi.T)
    noise = ca.vertcat(*[(arg[qf] / design.z_scale[i]) ** 2 * arg["T_s"]
                         for i, (qf, _) in enumerate(design.process_noise)])
    p_next = 0.5 * (p_next + p_next.T) + ca.diag(noise)
    flat = lambda M: ca.reshape(M.T, nz * nz, 1)  # noqa: E731
    return ca.Function(f"{m.name}_estimator", [Z, PF, MEAS, U, PP], [z_post, flat(P), zk, flat(p_next)],
                       ["z", "P", "meas", "u", "p"], ["z_post", "P_post", "z_next", "P_next"])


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
