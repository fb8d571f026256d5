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


#: units a SI prefix may go in front of (compound units such as m/s keep their scale)
PREFIXABLE = {"m", "Pa", "N", "s", "A", "V", "W", "Hz", "rad", "J", "bar"}
_PREFIXES = {-9: "n", -6: "u", -3: "m", 0: "", 3: "k", 6: "M", 9: "G"}


def axis_scale(values, unit: str) -> tuple[float, str]:
    """(factor, unit text) to plot `values` in: a SI prefix that puts the largest magnitude in
    [1, 1000) when the unit takes one (E_oil in Pa -> GPa, an error in m -> mm), else the unit
    as it is; no unit: a power of ten in the label (1e-3) when the values are small or large.

    Example:
        >>> axis_scale([0.8e9, 1.6e9], "Pa"), axis_scale([0.002], "m"), axis_scale([3.0], "m/s")
        ((1e-09, 'GPa'), (1000.0, 'mm'), (1.0, 'm/s'))
    """
    import math
    top = max((abs(float(v)) for v in values if math.isfinite(float(v))), default=0.0)
    exponent = 3 * math.floor(math.log10(top) / 3) if top > 0 else 0
    if unit in PREFIXABLE:
        exponent = min(max(exponent, -9), 9)
        return 10.0 ** -exponent, _PREFIXES[exponent] + unit
    if unit:
        return 1.0, unit
    if exponent == 0:
        return 1.0, ""
    return 10.0 ** -exponent, f"1e{exponent}"


def axis_label(name: str, values, unit: str) -> tuple[float, str]:
    """(factor, "name [unit]") for an axis of `values`; see axis_scale."""
    factor, text = axis_scale(values, unit)
    return factor, f"{name} [{text}]" if text else name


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
    from synth.model.quantities import QuantityUnits
    m = result.law.model
    q = QuantityUnits(m)

    def named(name: str, unit: str) -> str:
        return f"{name} [{unit}]" if unit else name
    output_states = {str(o.expr) for o in m.outputs}
    others = [j for j, s in enumerate(m.states) if s.name not in output_states and
              (s.min is not None or s.max is not None)] or \
        [j for j, s in enumerate(m.states) if s.name not in output_states]
    t = result.t
    has_dist = bool(m.disturbances)
    estimates = getattr(result, "estimates", None) or {}
    panels = ["outputs", "errors"] + (["disturbances"] if has_dist else []) + ["inputs"] + \
        (["states"] if others else []) + [f"estimate:{name}" for name in estimates]
    fig, axes = plt.subplots(len(panels), 1, figsize=(10, 2.3 * len(panels)), sharex=True)
    ax = dict(zip(panels, axes))
    for i, o in enumerate(m.outputs):
        ax["outputs"].plot(t, result.y[:, i], label=named(o.name, q.of(o.name)))
        ax["outputs"].plot(t, result.y_ref[:, i], "--", label=f"{o.name} reference")
    ax["outputs"].set_ylabel("outputs")
    ax["outputs"].legend(loc="upper right", fontsize=8)
    mode = f" (derivatives of d: {result.metrics['disturbance_derivatives']})" if has_dist else ""
    fw = result.metrics.get("firmware", {})
    where = (" [PIL: float32 on an emulated Cortex-M4F]" if fw.get("kind") == "pil" else
             " [float32 host build]" if fw.get("real") == "float" else "")
    ax["outputs"].set_title(f"{m.name}: scenario '{result.scenario.name}'{mode}{where}")
    common = {q.of(o.name) for o in m.outputs}
    unit = common.pop() if len(common) == 1 else ""
    errors = result.y_ref - result.y
    factor, label = axis_label("tracking error", errors.ravel() if errors.size else [0.0], unit)
    if not unit:
        factor, label = 1e3, "tracking error [1e-3]"
    for i, o in enumerate(m.outputs):
        ax["errors"].plot(t, errors[:, i] * factor, label=f"e_{o.name}")
    ax["errors"].set_ylabel(label)
    ax["errors"].legend(loc="upper right", fontsize=8)
    if has_dist:
        for k, sig in enumerate(result.law.disturbances):
            if sig.order == 0:
                ax["disturbances"].plot(t, result.dist[:, k], label=named(sig.signal, q.of(sig.signal)))
        ax["disturbances"].set_ylabel("disturbances")
        ax["disturbances"].legend(loc="upper right", fontsize=8)
    for j, u in enumerate(m.inputs):
        ax["inputs"].plot(t, result.u[:, j], label=named(u.name, q.of(u.name)))
        for bound in (u.min, u.max):
            if bound is not None:
                ax["inputs"].axhline(bound, color="k", lw=0.8, ls=":")
    for a, b in result.metrics["saturation_intervals"]:
        ax["inputs"].axvspan(a, b, color="tab:red", alpha=0.2, lw=0)
    for k, (a, b, why) in enumerate(result.metrics["fallback_intervals"]):
        ax["inputs"].axvspan(a, b, color="tab:purple", alpha=0.35, lw=0,
                             label="fallback" if k == 0 else None)
        if b - a > 0.05 * (t[-1] - t[0] if len(t) > 1 else 1.0):
            ax["inputs"].text((a + b) / 2, 0.95, "/".join(why), transform=ax["inputs"].get_xaxis_transform(),
                              ha="center", va="top", fontsize=7, color="tab:purple")
    ax["inputs"].set_ylabel("inputs (saturated: red,\nfallback: purple)")
    ax["inputs"].legend(loc="upper right", fontsize=8)
    if others:
        for j in others:
            s = m.states[j]
            line, = ax["states"].plot(t, result.x[:, j], label=named(s.description or s.name, q.of(s.name)))
            for bound in (s.min, s.max):
                if bound is not None:
                    ax["states"].axhline(bound, color=line.get_color(), lw=0.8, ls=":")
        for v in result.metrics["state_violations"]:
            ax["states"].axvspan(v["t_start"], v["t_end"], color="tab:orange", alpha=0.25, lw=0)
        ax["states"].set_ylabel("states (bounds dotted)")
        ax["states"].legend(loc="upper right", fontsize=8)
    for name, (estimate, true) in estimates.items():
        a = ax[f"estimate:{name}"]
        a.plot(t, true, color="k", lw=1.0, label=f"{name} (true)")
        a.plot(t, estimate, color="tab:green", lw=0.8, label=f"{name} (estimated)")
        base, k = q.z(None, name)
        a.set_ylabel(named(name, q.derivative(base, k)))
        a.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel(f"t [{q.time}]")
    fig.tight_layout()
    fig.savefig(path, dpi=90, metadata={"Software": None})
    plt.close(fig)
