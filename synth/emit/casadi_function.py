"""CasADi emitter: the law (and the plant) as `casadi.Function`s, built from SymPy.

`control_function` builds `<name>_control(x, ref, dist, p) -> u` from the same
symbolic law as the C (not from the C), with the same branch choice, fallback
and saturation through `if_else`/`fmin`/`fmax`; `emit_casadi` serializes it to
`<name>.casadi`.  `plant_function` gives the right-hand side
`<name>_plant(x, u, dist, p) -> xdot` for users who simulate or optimize.

Example:
    >>> from synth import api
    >>> law = api.derive_law(api.analyze(api.load_model("examples/hydraulic_cylinder.yaml")))  # doctest: +SKIP
    >>> control_function(law).name()  # doctest: +SKIP
    'hydraulic_cylinder_control'
"""
from __future__ import annotations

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
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "f.casadi"
        control_function(law).save(str(path))
        text = path.read_text(encoding="ascii")
    return {f"{law.model.name}.casadi": text}
