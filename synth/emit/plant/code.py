"""Plant emitter: Model -> C source of the right-hand side and an RK4 stepper, for simulation.

Not firmware: this C runs on the host inside `synth simulate`, so the closed
loop is compiled code end to end (the controller is the generated firmware C).
Input-sign branches of the model are plain conditions on the held input.

Example:
    >>> from synth import api
    >>> src = emit_plant(api.load_model("examples/hydraulic_cylinder.yaml"))  # doctest: +SKIP
    >>> "hydraulic_cylinder_plant_advance" in src  # doctest: +SKIP
    True
"""
from __future__ import annotations

import sympy

from synth.emit.c.printer import CPrinter, c_name, used_guards
from synth.emit.c.statements import Scope
from synth.model.model import Model
from synth.emit.templating import render


def emit_plant(model: Model, limits=()) -> str:
    """C source with `<name>_plant_advance(p, x_in, x, command, lag, a, dgrid, n, h, lo, hi)`; p in model
    order, the inputs' lags as `templates/plant.c.j2` says.

    `limits` (model.Limit) act after every RK4 step: the state is held at its bound and, for an
    end stop, the stopped velocity is set to 0 where it points further out.

    Example:
        >>> from synth import load_model
        >>> "int first_order_plant_advance(" in emit_plant(load_model("tests/models/first_order.yaml"))
        True
    """
    names: dict[sympy.Symbol, str] = {}
    body = Scope(CPrinter(names, "double"), "double", indent=1)
    groups = (("x", model.states), ("u", model.inputs), ("d", model.disturbances), ("p", model.parameters))
    used = set().union(*(e.free_symbols for e in model.dynamics))
    for d in reversed(model.definitions):
        if d.sym in used:
            used |= d.expr.free_symbols
    loaded = set()
    for array, items in groups:
        for k, item in enumerate(items):
            names[item.sym] = c_name(item.name)
            if item.sym in used:   # unused locals would warn where this C is built with -Wall
                body.line(f"const double {names[item.sym]} = {array}[{k}];")
                loaded.add(array)
    for d in model.definitions:
        names[d.sym] = c_name(d.name)
    body.define([(d.sym, d.expr) for d in model.definitions if d.sym in used])
    body.assign([(f"xdot[{k}]", f) for k, f in enumerate(model.dynamics)], [False] * len(model.dynamics))
    for array, items in groups:
        if array not in loaded:
            body.line(f"(void){array};")
    source = "\n".join(body.lines)
    index = {st.name: k for k, st in enumerate(model.states)}
    # each limit's clamps, its lower bound's first: the state held at the bound, an end stop's velocity
    # stopped where it points further out
    clamps = [{"i": index[lim.state], "op": op, "bound": repr(float(bound)), "open": opening,
               "stop": None if lim.stop is None else index[lim.stop]}
              for lim in limits
              for op, bound, opening in (("<", lim.min, "{  /* a limit that acts */"), (">", lim.max, "{"))
              if bound is not None]
    return render("plant/plant.c.j2", name=model.name, body=source, nx=len(model.states), nu=len(model.inputs),
                  clamps=clamps,
                  nd_stride=max(len(model.disturbances), 1), guards=used_guards(source),
                  real_t="double", zero="0.0", one="1.0", suffix="")


def emit_run(law_name: str, plant: Model) -> str:
    """C source with `synth_run`: a full-state simulation's sample loop in one call (the law's
    `<law_name>_control`, then `<plant>_plant_advance`, per sample; templates/run.c.j2).

    Example:
        >>> from synth import load_model
        >>> "long synth_run(" in emit_run("first_order", load_model("tests/models/first_order.yaml"))
        True
    """
    return render("plant/run.c.j2", name=law_name, plant=plant.name, nu=len(plant.inputs))
