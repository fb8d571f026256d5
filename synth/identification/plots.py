"""The identification's figure (PNG): per record and sensor the measured and the predicted reading
and their residual, and the estimates with their 95 % intervals relative to the values they started
from.  Axes in units with a SI prefix chosen from the data (`sim.plotting.axis_label`)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from synth.sim.plotting import axis_label, plt


def plot_identification(result, path: str | Path) -> None:
    """Write the figure of `result` (an Identification with its series) to `path`."""
    m = result.model
    units = {mm.name: mm.unit for mm in m.measurements}
    units.update({s.name: s.unit for s in m.states})
    series = result.series
    n_rows = sum(2 * len(s["names"]) for s in series) + 1
    fig, axes = plt.subplots(n_rows, 1, figsize=(9, 2.2 * n_rows), squeeze=False)
    row = 0
    for s in series:
        t = s["t"]
        for j, name in enumerate(s["names"]):
            unit = units.get(name, "")
            measured, predicted = s["measured"][:, j], s["predicted"][:, j]
            f, label = axis_label(name, measured[np.isfinite(measured)], unit)
            ax = axes[row][0]
            ax.plot(t, measured * f, ".", ms=1.5, label="measured")
            ax.plot(t, predicted * f, "-", lw=0.8, label="predicted")
            ax.set_ylabel(label)
            ax.set_title(f"{Path(s['path']).name}: {name}", fontsize=9)
            ax.legend(fontsize=7, loc="upper right")
            residual = measured - predicted
            g, rlabel = axis_label(f"residual {name}", residual[np.isfinite(residual)], unit)
            axes[row + 1][0].plot(t, residual * g, ".", ms=1.5)
            axes[row + 1][0].set_ylabel(rlabel)
            row += 2
        axes[row - 1][0].set_xlabel(f"t [{m.units.time_unit if m.units is not None else 's'}]")
    ax = axes[row][0]
    names = [e.name for e in result.estimates]
    rel = [100 * (e.value / e.initial - 1) if e.initial else 0.0 for e in result.estimates]
    # each side of the interval (a parameter the records do not determine: its declared range; none
    # drawn where that is unbounded)
    def side(e, end):
        return 100 * abs(end - e.value) / abs(e.initial) if e.initial and math.isfinite(end) else 0.0
    err = [[side(e, e.interval[0]) for e in result.estimates], [side(e, e.interval[1]) for e in result.estimates]]
    ax.errorbar(range(len(names)), rel, yerr=err, fmt="o", capsize=4)
    ax.axhline(0.0, color="grey", lw=0.6)
    ax.set_xticks(range(len(names)), [f"{e.name} [{e.unit}]" if e.unit else e.name for e in result.estimates])
    ax.set_ylabel("estimate vs model file [%]")
    ax.set_title("estimates with their 95 % intervals", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
