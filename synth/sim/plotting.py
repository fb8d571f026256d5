"""Plots of a simulation result (matplotlib, file output only), in the style of the paper's figures.

Panels: outputs against references; tracking errors; disturbances; inputs with
their limits and saturated intervals shaded; the other states with their
declared bounds (for the cylinder: the pressures, with 0 marked); in a scenario with sensors,
one panel per estimated quantity, the estimate against the true value.

Example:
    >>> from synth import api
    >>> from synth.sim import simulate
    >>> r = simulate.run_scenario(api.load_model("examples/hydraulic_cylinder.yaml"), "bell")  # doctest: +SKIP
    >>> plot_result(r, "bell.png")  # doctest: +SKIP
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


#: units a SI prefix may go in front of (in a compound unit such as m/s, its numerator)
PREFIXABLE = {"m", "Pa", "N", "s", "A", "V", "W", "Hz", "rad", "J", "bar", "Nm", "Ohm"}
_PREFIXES = {-9: "n", -6: "\u00b5", -3: "m", 0: "", 3: "k", 6: "M", 9: "G"}
#: spellings of a dimensionless unit, shown as none
DIMENSIONLESS = {"1", "-"}
#: pressures between these (Pa) are shown in bar, as hydraulics and pneumatics read them
BAR_RANGE = (1.0e4, 1.0e9)


def axis_scale(values, unit: str) -> tuple[float, str]:
    """(factor, unit text) to plot `values` in: pressures from 0.1 to 10,000 bar in bar, else a SI
    prefix that puts the largest magnitude in [1, 1000) when the unit takes one (E_oil in Pa -> GPa,
    an error in m -> mm, a velocity in m/s -> mm/s: the prefix goes on the numerator), else the unit
    as it is; no unit: a power of ten in the label (1e-3) when the values are small or large.

    Example:
        >>> axis_scale([0.8e9, 1.6e9], "Pa"), axis_scale([0.002], "m"), axis_scale([3.0], "m/s")
        ((1e-09, 'GPa'), (1000.0, 'mm'), (1.0, 'm/s'))
        >>> axis_scale([80e5], "Pa"), axis_scale([0.075], "m/s"), axis_scale([0.3], "rad/s^2")
        ((1e-05, 'bar'), (1000.0, 'mm/s'), (1000.0, 'mrad/s^2'))
    """
    import math
    top = max((abs(float(v)) for v in values if math.isfinite(float(v))), default=0.0)
    exponent = 3 * math.floor(math.log10(top) / 3) if top > 0 else 0
    unit = "" if unit in DIMENSIONLESS else unit
    if unit == "Pa" and BAR_RANGE[0] <= top < BAR_RANGE[1]:
        return 1.0e-5, "bar"
    head, slash, rest = unit.partition("/")
    if head in PREFIXABLE:
        exponent = min(max(exponent, -9), 9)
        return 10.0 ** -exponent, _PREFIXES[exponent] + head + slash + rest
    if unit:
        return 1.0, unit
    if exponent == 0:
        return 1.0, ""
    return 10.0 ** -exponent, f"1e{exponent}"


def axis_label(name: str, values, unit: str) -> tuple[float, str]:
    """(factor, "name [unit]") for an axis of `values`; see axis_scale."""
    factor, text = axis_scale(values, unit)
    return factor, f"{name} [{text}]" if text else name


def by_unit(names, unit_of) -> list[tuple[str, list]]:
    """`names` grouped by their unit text, in order of first appearance: one panel each, so that no
    axis carries two physical dimensions (a velocity beside pressures would be a flat line).

    Example:
        >>> by_unit(["x2", "x3", "x4"], {"x2": "m/s", "x3": "Pa", "x4": "Pa"}.get)
        [('m/s', ['x2']), ('Pa', ['x3', 'x4'])]
    """
    groups: dict[str, list] = {}
    for name in names:
        groups.setdefault(unit_of(name) or "", []).append(name)
    return list(groups.items())


def plot_result(result, path: str | Path) -> None:
    """Write the figure of `result` to `path` (PNG).

    Example:
        >>> import tempfile, pathlib
        >>> from synth import load_model, run_scenario
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "bell.png"
        >>> plot_result(run_scenario(load_model("examples/hydraulic_cylinder.yaml"), "bell"), path)
        >>> path.read_bytes()[:4]
        b'\x89PNG'
    """
    fig = result_figure(result)
    fig.savefig(path, dpi=90, metadata={"Software": None})
    plt.close(fig)


def result_figure(result):
    """The figure of `result`: one panel per physical dimension of each kind (outputs with their
    references, tracking errors, disturbances, inputs with their limits and the saturated and
    fallback intervals shaded, the other states with their declared bounds and violations), each
    axis in a display unit chosen from its data (`axis_scale`: mm, mm/s, bar); in a scenario with
    sensors, one panel per estimated quantity, the estimate against the true value."""
    from synth.model.quantities import QuantityUnits
    m = result.law.model
    q = QuantityUnits(m)
    output_states = {str(o.expr) for o in m.outputs}
    others = [j for j, s in enumerate(m.states) if s.name not in output_states and
              (s.min is not None or s.max is not None)] or \
        [j for j, s in enumerate(m.states) if s.name not in output_states]
    distance = [k for k, sig in enumerate(result.law.disturbances) if sig.order == 0]
    estimates = getattr(result, "estimates", None) or {}
    outputs = by_unit(range(len(m.outputs)), lambda i: q.of(m.outputs[i].name))
    panels = [("outputs", unit, group) for unit, group in outputs] + \
        [("errors", unit, group) for unit, group in outputs] + \
        [("disturbances", unit, group) for unit, group in
         by_unit(distance, lambda k: q.of(result.law.disturbances[k].signal))] + \
        [("inputs", unit, group) for unit, group in by_unit(range(len(m.inputs)), lambda j: q.of(m.inputs[j].name))] + \
        [("states", unit, group) for unit, group in by_unit(others, lambda j: q.of(m.states[j].name))] + \
        [("estimate", q.derivative(*q.z(None, name)), [name]) for name in estimates]
    fig, axes = plt.subplots(len(panels), 1, figsize=(10, 2.3 * len(panels)), sharex=True, squeeze=False)
    axes = axes[:, 0]
    draw = {"outputs": _outputs, "errors": _errors, "disturbances": _disturbances, "inputs": _inputs,
            "states": _states, "estimate": _estimate}
    for ax, (kind, unit, group) in zip(axes, panels):
        draw[kind](ax, result, unit, group)
    has_dist = bool(m.disturbances)
    mode = f" (derivatives of d: {result.metrics['disturbance_derivatives']})" if has_dist else ""
    fw = result.metrics.get("firmware", {})
    where = (" [PIL: float32 on an emulated Cortex-M4F]" if fw.get("kind") == "pil" else
             " [float32 host build]" if fw.get("real") == "float" else "")
    axes[0].set_title(f"{m.name}: scenario '{result.scenario.name}'{mode}{where}")
    axes[-1].set_xlabel(f"t [{q.time}]")
    fig.tight_layout()
    return fig


def _label(kind: str, names: list[str], values, unit: str) -> tuple[float, str]:
    """The panel's scale and y label: the quantity's name where it is one, else the panel's kind."""
    return axis_label(names[0] if len(names) == 1 else kind, values, unit)


def _finite(*arrays):
    import numpy as np
    values = np.concatenate([np.ravel(a) for a in arrays]) if arrays else np.zeros(0)
    return values[np.isfinite(values)] if values.size else [0.0]


def near_limits(values, bounds) -> tuple[float, float]:
    """The y limits of a panel: its data, and each declared bound within one data span of them (a
    velocity of +-75 mm/s keeps its axis, not the +-1 m/s it is declared in; a pressure's 0 is shown).

    Example:
        >>> near_limits([10.0, 80.0], [0.0, 250.0])
        (-4.0, 84.0)
    """
    import numpy as np
    values = np.asarray(values, dtype=float)
    lo, hi = (float(values.min()), float(values.max())) if values.size else (0.0, 1.0)
    span = hi - lo or abs(hi) or 1.0
    inside = [b for b in bounds if lo - span <= b <= hi + span]
    lo, hi = min([lo, *inside]), max([hi, *inside])
    return lo - 0.05 * (hi - lo or span), hi + 0.05 * (hi - lo or span)


def _outputs(ax, result, unit, group) -> None:
    m = result.law.model
    factor, label = _label("outputs", [m.outputs[i].name for i in group],
                           _finite(result.y[:, group], result.y_ref[:, group]), unit)
    for i in group:
        ax.plot(result.t, result.y[:, i] * factor, label=m.outputs[i].name)
        ax.plot(result.t, result.y_ref[:, i] * factor, "--", label=f"{m.outputs[i].name} reference")
    ax.set_ylabel(label)
    ax.legend(loc="upper right", fontsize=8)


def _errors(ax, result, unit, group) -> None:
    m = result.law.model
    errors = result.y_ref[:, group] - result.y[:, group]
    factor, label = axis_label("tracking error", _finite(errors), unit)
    for k, i in enumerate(group):
        ax.plot(result.t, errors[:, k] * factor, label=f"e_{m.outputs[i].name}")
    ax.set_ylabel(label)
    ax.legend(loc="upper right", fontsize=8)


def _disturbances(ax, result, unit, group) -> None:
    names = [result.law.disturbances[k].signal for k in group]
    factor, label = _label("disturbances", names, _finite(result.dist[:, group]), unit)
    for k, name in zip(group, names):
        ax.plot(result.t, result.dist[:, k] * factor, label=name)
    ax.set_ylabel(label)
    ax.legend(loc="upper right", fontsize=8)


def _inputs(ax, result, unit, group) -> None:
    m = result.law.model
    t = result.t
    bounds = [b for j in group for b in (m.inputs[j].min, m.inputs[j].max) if b is not None]
    factor, label = _label("inputs", [m.inputs[j].name for j in group], _finite(result.u[:, group], bounds), unit)
    for j in group:
        u = m.inputs[j]
        ax.plot(t, result.u[:, j] * factor, label=u.name)
        for bound in (u.min, u.max):
            if bound is not None:
                ax.axhline(bound * factor, color="k", lw=0.8, ls=":")
    for a, b in result.metrics["saturation_intervals"]:
        ax.axvspan(a, b, color="tab:red", alpha=0.2, lw=0)
    for k, (a, b, why) in enumerate(result.metrics["fallback_intervals"]):
        ax.axvspan(a, b, color="tab:purple", alpha=0.35, lw=0, label="fallback" if k == 0 else None)
        if b - a > 0.05 * (t[-1] - t[0] if len(t) > 1 else 1.0):
            ax.text((a + b) / 2, 0.95, "/".join(why), transform=ax.get_xaxis_transform(),
                    ha="center", va="top", fontsize=7, color="tab:purple")
    ax.set_ylabel(f"{label}\n(saturated: red,\nfallback: purple)")
    ax.legend(loc="upper right", fontsize=8)


def _states(ax, result, unit, group) -> None:
    m = result.law.model
    factor, label = _label("states", [m.states[j].name for j in group], _finite(result.x[:, group]), unit)
    names = set()
    for j in group:
        s = m.states[j]
        names.add(s.name)
        line, = ax.plot(result.t, result.x[:, j] * factor, label=s.description or s.name)
        for bound in (s.min, s.max):
            if bound is not None:
                ax.axhline(bound * factor, color=line.get_color(), lw=0.8, ls=":")
    for v in result.metrics["state_violations"]:
        if v["state"] in names:
            ax.axvspan(v["t_start"], v["t_end"], color="tab:orange", alpha=0.25, lw=0)
    values = _finite(result.x[:, group]) * factor
    ax.set_ylim(*near_limits(values, [b * factor for j in group for b in (m.states[j].min, m.states[j].max)
                                      if b is not None]))
    ax.set_ylabel(f"{label}\n(bounds dotted)")
    ax.legend(loc="upper right", fontsize=8)


def _estimate(ax, result, unit, group) -> None:
    name = group[0]
    import numpy as np
    estimate, true = (np.asarray(v, dtype=float) for v in result.estimates[name])
    factor, label = axis_label(name, _finite(estimate, true), unit)
    ax.plot(result.t, true * factor, color="k", lw=1.0, label=f"{name} (true)")
    ax.plot(result.t, estimate * factor, color="tab:green", lw=0.8, label=f"{name} (estimated)")
    ax.set_ylabel(label)
    ax.legend(loc="upper right", fontsize=8)
