"""`synth sweep`: Monte Carlo or grid runs of a scenario on Dask, as a table and a summary.

A varied name is a model parameter (it varies the *plant*: the controller keeps
the model's value, so the sweep measures robustness to that mismatch) or a
gain field `c<j>_<output>` (it varies the controller).  Runs are planned up
front from the seed (uniform samples in each range, or a grid), grouped into
batches of BATCH runs per Dask task, and executed by workers that each load
the model, take the law a build ships (with its recorded poles, `design.shipped_law`) and
compile the loop once (ScenarioRunner, cached per process).  So results do not depend on the number of workers, and a
task's overhead is paid once per batch.  A run that diverges is recorded as
diverged and the sweep goes on.

Example:
    >>> plan([Vary("m_ta", 90.0, 110.0)], samples=3, seed=1)[0]["m_ta"]  # doctest: +ELLIPSIS
    10...
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from synth.errors import ScenarioError
from synth.model.model import delay_name, lag_name

#: runs per Dask task: the scheduler's per-task overhead (about 1 ms) is paid per batch
BATCH = 25
#: an existing cluster must answer within this time
CONNECT_TIMEOUT_S = 10


@dataclass(frozen=True)
class Vary:
    """A varied quantity: a model parameter (plant) or a gain field (controller), over [lo, hi]."""
    name: str
    lo: float
    hi: float


def parse_vary(text: str, where: dict) -> Vary:
    """`NAME=LO:HI` from the command line."""
    name, sep, rng = text.partition("=")
    lo_text, sep2, hi_text = rng.partition(":")
    try:
        if not (sep and sep2):
            raise ValueError
        lo, hi = float(lo_text), float(hi_text)
    except ValueError:
        raise ScenarioError(f"--vary {text!r}: write NAME=LO:HI", **where) from None
    if not (np.isfinite(lo) and np.isfinite(hi)) or not lo < hi:
        raise ScenarioError(f"--vary {text!r}: the range must be finite with LO < HI", **where)
    return Vary(name.strip(), lo, hi)


def plan(varies: list[Vary], samples: int, seed: int, grid: bool = False) -> list[dict]:
    """The runs' varied values: `samples` uniform draws (seeded) or a grid of `samples` per axis."""
    if grid:
        axes = [np.linspace(v.lo, v.hi, samples) for v in varies]
        mesh = np.meshgrid(*axes, indexing="ij")
        return [{v.name: float(m.flat[k]) for v, m in zip(varies, mesh)} for k in range(mesh[0].size)]
    rng = np.random.default_rng(seed)
    draws = {v.name: rng.uniform(v.lo, v.hi, samples) for v in varies}
    return [{name: float(values[k]) for name, values in draws.items()} for k in range(samples)]


_RUNNERS: dict = {}


def _runner(model_text: str, source: str, scenario: str, design_text: str | None = None):
    """The ScenarioRunner of this model and scenario in this process (built on first use), with the
    law a build ships (the design file's text comes with the model's: a worker may not see the files)."""
    key = (model_text, design_text, scenario)
    if key not in _RUNNERS:
        from synth.design.record import design_path, read_record_text
        from synth.design.shipped import shipped_law
        from synth.model.loader import load_model_text
        from synth.sim.simulate import ScenarioRunner
        _RUNNERS.clear()
        model = load_model_text(model_text, source)
        record = None if design_text is None else read_record_text(design_text, str(design_path(source)))
        _RUNNERS[key] = ScenarioRunner(model, scenario, shipped_law(model, record=record).law)
    return _RUNNERS[key]


def _scalar_metrics(metrics: dict, outputs) -> dict:
    row = {f"max_abs_error_{o}": metrics["max_abs_error"][o] for o in outputs}
    row.update({f"rms_error_{o}": metrics["rms_error"][o] for o in outputs})
    row.update({"saturated_fraction": metrics["saturated_fraction"],
                "fallback_fraction": metrics["fallback_fraction"],
                "state_violations": len(metrics["state_violations"]),
                "diverged": bool(metrics["diverged"]), "steps": metrics["steps"],
                "wall_time_s": metrics["wall_time_s"]})
    for name, rep in (metrics.get("parameter_estimation") or {}).items():
        # a parameter estimated online: its final relative error, and the worst after 3 s
        row[f"{name}_est_error_final"] = rep["relative_error_final"]
        row[f"{name}_est_error_after_3s"] = rep["max_relative_error_after_3s"]
    return row


def run_batch(model_text: str, source: str, scenario: str, runs: list[tuple[int, dict]],
              design_text: str | None = None) -> list[dict]:
    """Run a batch of planned runs in this worker; one row each."""
    runner = _runner(model_text, source, scenario, design_text)
    gains = set(runner.fields) - {p.name for p in runner.model.parameters}
    outputs = [o.name for o in runner.model.outputs]
    rows = []
    for index, values in runs:
        controller = {k: v for k, v in values.items() if k in gains}
        plant = {k: v for k, v in values.items() if k not in gains}
        with np.errstate(all="ignore"):
            metrics = runner.run(controller=controller, plant=plant).metrics
        rows.append({"run": index, **values, **_scalar_metrics(metrics, outputs)})
    return rows


def check_varies(model, varies: list[Vary], where: dict) -> None:
    from synth.symbolic.analysis import analyze
    from synth.symbolic.law import derive_law
    from synth.symbolic.interface import Interface
    lags = {lag_name(u.name) for u in model.inputs if u.lag is not None}
    delays = {delay_name(u.name) for u in model.inputs}
    fields = {f.field for f in Interface.of(derive_law(analyze(model))).params} | lags
    for v in varies:
        if v.name in lags and v.lo < 0:
            raise ScenarioError(f"--vary {v.name}: a lag is never negative", **where)
        if v.name in delays:
            raise ScenarioError(f"--vary {v.name}: a delay is whole samples, which a sweep's uniform draws are not "
                                "(the declared plants and synth design check every declared delay)", **where)
        if v.name not in fields:
            raise ScenarioError(f"--vary {v.name}: not a parameter or gain of the model "
                                f"(known: {', '.join(sorted(fields))})", **where)


def sweep(model_path: str | Path, scenario: str, varies: list[Vary], samples: int = 100, seed: int = 1,
          grid: bool = False, workers: int = 2, scheduler: str | None = None, output: str | Path | None = None,
          progress=None):
    """Run the sweep on Dask and return (pandas DataFrame of the runs, summary dict); with `output`,
    write runs.csv, summary.json and plots there (max_abs_error.png, against_varied.png,
    heatmap.png for a two-dimensional grid)."""
    import pandas as pd
    from dask.distributed import Client, LocalCluster, as_completed
    from synth.model.loader import load_model
    model_path = Path(model_path)
    model = load_model(model_path)
    where = {"file": str(model_path), "line": 1, "key": "sweep"}
    if samples < 1:
        raise ScenarioError("--samples must be at least 1", **where)
    if not varies:
        raise ScenarioError("nothing to vary: give --vary NAME=LO:HI", **where)
    if scenario not in {s.name for s in model.scenarios}:
        known = ", ".join(s.name for s in model.scenarios) or "none"
        raise ScenarioError(f"no scenario '{scenario}' (the model has: {known})", **where)
    check_varies(model, varies, where)
    from synth.design.shipped import shipped_law
    shipped = shipped_law(model)      # the controller a build ships (a stale design file is refused here)
    design_text = shipped.path.read_text(encoding="utf-8") if shipped.record is not None else None
    runs = list(enumerate(plan(varies, samples, seed, grid)))
    text = model_path.read_text(encoding="utf-8")
    started = time.perf_counter()
    journal = _Journal(Path(output), text, scenario, varies, samples, seed, grid) if output is not None else None
    done_rows = journal.finished() if journal else []
    finished = {row["run"] for row in done_rows}
    runs = [run for run in runs if run[0] not in finished]
    cluster = None
    try:
        if scheduler:
            try:
                client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
            except (OSError, TimeoutError) as exc:
                raise ScenarioError(f"cannot reach the Dask scheduler {scheduler}: {exc}", **where) from None
        else:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
            client = Client(cluster)
        batches = [runs[k:k + BATCH] for k in range(0, len(runs), BATCH)]
        futures = [client.submit(run_batch, text, str(model_path), scenario, batch, design_text, pure=False, retries=2)
                   for batch in batches]
        rows = list(done_rows)
        if progress:
            progress.expect(len(futures))
        for future in as_completed(futures):
            batch_rows = future.result()
            rows += batch_rows
            if journal:
                journal.append(batch_rows)     # an interrupted sweep resumes from here
            if progress:
                progress.advance()
        client.close()
    finally:
        if cluster is not None:
            cluster.close()
    table = pd.DataFrame(rows).sort_values("run").reset_index(drop=True)
    table["run"] = table["run"].astype(int)
    summary = summarize(table, model, scenario, varies, time.perf_counter() - started, grid)
    if output is not None:
        write_sweep(table, summary, Path(output))
    return table, summary


class _Journal:
    """runs.csv written as batches arrive, with plan.json saying which sweep it belongs to.

    A sweep started again with the same model text, scenario, ranges, samples, seed and
    grid skips the runs already in runs.csv; any other sweep starts the directory afresh.
    """

    def __init__(self, directory: Path, text: str, scenario: str, varies, samples, seed, grid):
        import hashlib
        self.directory = directory
        self.plan = {"model_sha256": hashlib.sha256(text.encode()).hexdigest(), "scenario": scenario,
                     "vary": [[v.name, v.lo, v.hi] for v in varies], "samples": samples, "seed": seed,
                     "grid": grid}
        self.csv = directory / "runs.csv"
        self.columns: list[str] | None = None

    def finished(self) -> list[dict]:
        import pandas as pd
        plan_file = self.directory / "plan.json"
        try:
            same = json.loads(plan_file.read_text(encoding="utf-8")) == self.plan
        except (OSError, ValueError):
            same = False
        self.directory.mkdir(parents=True, exist_ok=True)
        if same and self.csv.exists():
            try:
                table = pd.read_csv(self.csv)
            except (ValueError, pd.errors.ParserError):   # a row cut by the interruption
                table = None
            if table is not None and len(table):
                self.columns = list(table.columns)
                return table.dropna().to_dict("records")
        plan_file.write_text(json.dumps(self.plan, indent=2) + "\n", encoding="utf-8")
        self.csv.unlink(missing_ok=True)
        return []

    def append(self, rows: list[dict]) -> None:
        import csv
        if not rows:
            return
        new = self.columns is None
        if new:
            self.columns = list(rows[0])
        with self.csv.open("a", newline="", encoding="utf-8") as fh:
            writer = csv.DictWriter(fh, fieldnames=self.columns)
            if new:
                writer.writeheader()
            writer.writerows(rows)


def summarize(table, model, scenario: str, varies: list[Vary], wall: float, grid: bool = False) -> dict:
    out: dict = {"scenario": scenario, "runs": int(len(table)), "wall_time_s": round(wall, 3), "grid": grid,
                 "varied": {v.name: [v.lo, v.hi] for v in varies},
                 "units": {k: u for k, u in units_of(model).items() if u},
                 "diverged_fraction": float(table["diverged"].mean()),
                 "saturated_runs_fraction": float((table["saturated_fraction"] > 0).mean()),
                 "violating_runs_fraction": float((table["state_violations"] > 0).mean())}
    for o in model.outputs:
        col = table[f"max_abs_error_{o.name}"]
        out[f"max_abs_error_{o.name}"] = {q: float(col.quantile(x)) for q, x in
                                          (("min", 0), ("p50", 0.5), ("p90", 0.9), ("p99", 0.99), ("max", 1))}
        worst = table.nlargest(min(5, len(table)), f"max_abs_error_{o.name}")
        out[f"worst_{o.name}"] = worst[["run"] + [v.name for v in varies] +
                                       [f"max_abs_error_{o.name}"]].to_dict("records")
        out[f"worst_share_{o.name}"] = _what_the_worst_share(table, f"max_abs_error_{o.name}", varies)
    for column in [c for c in table.columns if str(c).endswith("_est_error_after_3s")]:
        values = table[column].dropna()
        if len(values):
            out[f"{column[:-len('_est_error_after_3s')]}_estimate"] = {
                "within_5_percent_after_3s": float((values <= 0.05).mean()),
                "p99_error_after_3s": float(values.quantile(0.99)), "max_error_after_3s": float(values.max())}
    return out


def _what_the_worst_share(table, column: str, varies: list[Vary]) -> dict:
    """Where the worst tenth of the runs lie in each varied range, as a position in [0, 1]
    (0 = LO, 1 = HI) next to that of all runs (about 0.5): a varied value far from 0.5 in
    the worst runs is what they share."""
    if len(table) < 10:
        return {}
    worst = table.nlargest(max(1, len(table) // 10), column)
    out = {}
    for v in varies:
        position = lambda values: float(((values - v.lo) / (v.hi - v.lo)).mean())  # noqa: E731
        out[v.name] = {"worst_tenth": round(position(worst[v.name]), 3), "all": round(position(table[v.name]), 3)}
    return out


def units_of(model) -> dict[str, str]:
    """The unit of every column a sweep plots or summarizes: the parameters and the outputs' errors
    in the unit the model declares or its dimensional check inferred; an estimate's error after 3 s
    is relative (1)."""
    from synth.model.quantities import QuantityUnits
    q = QuantityUnits(model)
    units = {p.name: q.of(p.name) or p.unit for p in model.parameters}
    units.update({lag_name(u.name): "s" for u in model.inputs if u.lag is not None})
    for o in model.outputs:
        units[f"max_abs_error_{o.name}"] = q.of(o.name)
    return units


def _error_name(col: str) -> str:
    return "max abs error " + col[len("max_abs_error_"):]


def write_sweep(table, summary: dict, directory: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from synth.sim.plotting import axis_label
    directory.mkdir(parents=True, exist_ok=True)
    table.to_csv(directory / "runs.csv", index=False)
    (directory / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    units = summary.get("units", {})
    cols = [c for c in table.columns if c.startswith("max_abs_error_")]
    axis = {c: axis_label(_error_name(c) if c in cols else c, table[c], units.get(c, ""))
            for c in cols + list(summary["varied"])}
    fig, axes = plt.subplots(1, len(cols), figsize=(5 * len(cols), 3.5), squeeze=False)
    for ax, col in zip(axes[0], cols):
        ax.hist(table[col] * axis[col][0], bins=40)
        ax.set_xlabel(axis[col][1])
        ax.set_ylabel("runs")
    fig.tight_layout()
    fig.savefig(directory / "max_abs_error.png", dpi=100)
    plt.close(fig)
    varied = list(summary["varied"])
    fig, axes = plt.subplots(len(cols), len(varied), figsize=(4 * len(varied), 3 * len(cols)), squeeze=False)
    for i, col in enumerate(cols):
        for j, name in enumerate(varied):
            axes[i][j].plot(table[name] * axis[name][0], table[col] * axis[col][0], ".", markersize=3)
            axes[i][j].set_xlabel(axis[name][1])
            axes[i][j].set_ylabel(axis[col][1])
    fig.tight_layout()
    fig.savefig(directory / "against_varied.png", dpi=100)
    plt.close(fig)
    if summary.get("grid") and len(varied) == 2:
        a, b = varied
        pivot = table.pivot_table(index=b, columns=a, values=cols[0])
        fig, ax = plt.subplots(figsize=(6, 4.5))
        mesh = ax.pcolormesh(pivot.columns * axis[a][0], pivot.index * axis[b][0], pivot.values * axis[cols[0]][0],
                             shading="nearest")
        fig.colorbar(mesh, ax=ax, label=axis[cols[0]][1])
        ax.set_xlabel(axis[a][1])
        ax.set_ylabel(axis[b][1])
        fig.tight_layout()
        fig.savefig(directory / "heatmap.png", dpi=100)
        plt.close(fig)
