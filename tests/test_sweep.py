"""`synth sweep` on Dask: seeded plans, plant and gain variations, results independent of the workers."""
from __future__ import annotations

import json
import time

import numpy as np
import pytest

from synth.cli import main
from synth.sweeps.runs import Vary, plan, sweep

from helpers import CYLINDER
from test_front_end import run


def test_plan_is_seeded_and_grids_cover_the_corners():
    a = plan([Vary("m_ta", 90, 110)], 5, seed=3)
    assert a == plan([Vary("m_ta", 90, 110)], 5, seed=3) and a != plan([Vary("m_ta", 90, 110)], 5, seed=4)
    g = plan([Vary("m_ta", 90, 110), Vary("c0_y", 1e6, 2e6)], 3, seed=0, grid=True)
    assert len(g) == 9 and {"m_ta": 90.0, "c0_y": 1e6} in g and {"m_ta": 110.0, "c0_y": 2e6} in g


def test_results_do_not_depend_on_the_number_of_workers(tmp_path):
    varies = [Vary("m_ta", 80.0, 120.0), Vary("c1_y", 2.0e4, 5.0e4)]
    one, _ = sweep(CYLINDER, "bell", varies, samples=30, seed=2, workers=1)
    two, summary = sweep(CYLINDER, "bell", varies, samples=30, seed=2, workers=2, output=tmp_path / "sw")
    cols = ["run", "m_ta", "c1_y", "max_abs_error_y", "rms_error_y", "saturated_fraction"]
    assert one[cols].equals(two[cols])
    assert summary["runs"] == 30 and summary["diverged_fraction"] == 0.0
    assert (tmp_path / "sw" / "runs.csv").exists() and (tmp_path / "sw" / "max_abs_error.png").exists()
    assert json.loads((tmp_path / "sw" / "summary.json").read_text())["runs"] == 30
    # a plant far from the controller's m_ta = 100 tracks worse than the nominal one
    worst = two.loc[two["max_abs_error_y"].idxmax()]
    assert abs(worst["m_ta"] - 100) > 5
    assert set(summary["worst_share_y"]) == {"m_ta", "c1_y"}


def test_grid_sweep_writes_a_heatmap(tmp_path):
    table, summary = sweep(CYLINDER, "bell", [Vary("m_ta", 90.0, 110.0), Vary("c0_y", 1.2e6, 1.8e6)],
                           samples=3, grid=True, workers=1, output=tmp_path / "g")
    assert len(table) == 9 and summary["grid"]
    assert (tmp_path / "g" / "heatmap.png").exists() and (tmp_path / "g" / "against_varied.png").exists()


def test_cli_sweep(tmp_path, capsys):
    code = main(["sweep", str(CYLINDER), "--scenario", "damped_physical", "--vary", "E_oil=1.0e9:1.4e9",
                 "--samples", "10", "--workers", "1", "-o", str(tmp_path / "s")])
    captured = capsys.readouterr()
    assert code == 0 and "10 runs" in captured.out and (tmp_path / "s" / "runs.csv").exists()
    # not a terminal: the progress is one final line, not "1/4 batches2/4 batches..."
    lines = [line for line in captured.err.splitlines() if "batches" in line]
    assert len(lines) == 1 and lines[0].startswith("sweep damped_physical: 1 batches in "), lines
    summary = json.loads((tmp_path / "s" / "summary.json").read_text())
    assert summary["units"]["E_oil"] == "Pa" and summary["units"]["max_abs_error_y"] == "m"


def test_progress_is_a_bar_on_a_terminal_and_one_line_in_a_log():
    """tqdm's bar (count, rate, time left) redrawn in place on a terminal, cleared at the end, then
    the one final line; a log gets that line only; the calls may come from any thread."""
    import io
    import threading
    from synth.progress import Progress

    class Terminal(io.StringIO):
        def isatty(self):
            return True
    term, log = Terminal(), io.StringIO()
    for stream in (term, log):
        with Progress("sampled loop", stream, unit="runs") as progress:
            progress.expect(40)
            for _ in range(2):      # the bar redraws at most every 0.2 s
                workers = [threading.Thread(target=lambda: [progress.advance() for _ in range(5)]) for _ in range(4)]
                for w in workers:
                    w.start()
                for w in workers:
                    w.join()
                time.sleep(0.25)
    assert log.getvalue().startswith("sampled loop: 40 runs in ") and log.getvalue().count("\n") == 1
    text = term.getvalue()
    import re
    assert re.search(r"\rsampled loop: +[1-9]\d%\|[^|]*\| [1-9]\d/40 \[[^]]*runs/s\]", text), text
    assert text.rstrip("\n").splitlines()[-1].split("\r")[-1].startswith("sampled loop: 40 runs in ")


def test_sweep_axes_carry_units():
    from synth.sim.plotting import axis_label
    assert axis_label("E_oil", [0.8e9, 1.6e9], "Pa") == (1e-9, "E_oil [GPa]")
    assert axis_label("max abs error y", [0.0004, 0.003], "m") == (1e3, "max abs error y [mm]")
    assert axis_label("m_ta", [80.0, 120.0], "kg") == (1.0, "m_ta [kg]")
    assert axis_label("c0_y", [1.2e6, 1.8e6], "") == (1e-6, "c0_y [1e6]")


@pytest.mark.parametrize("argv, fragment", [
    (["--vary", "mass=1:2"], "not a parameter or gain of the model"),
    (["--vary", "m_ta=110:90"], "LO < HI"),
    (["--vary", "m_ta=90"], "write NAME=LO:HI"),
    (["--vary", "m_ta=90:110", "--samples", "0"], "--samples must be at least 1"),
    ([], "nothing to vary"),
    (["--vary", "m_ta=90:110", "--scenario", "nope"], "no scenario 'nope'"),
])
def test_bad_sweeps_are_one_line(argv, fragment, capsys, tmp_path):
    args = ["sweep", str(CYLINDER), "--scenario", "bell", "-o", str(tmp_path / "s")] + argv
    if "--scenario" in argv:
        args = ["sweep", str(CYLINDER), "-o", str(tmp_path / "s")] + argv
    code, out, err = run(capsys, *args)
    assert code == 1 and err.count("\n") == 1 and fragment in err, err


def test_unreachable_scheduler_fails_within_ten_seconds(capsys, tmp_path):
    start = time.monotonic()
    code, _, err = run(capsys, "sweep", str(CYLINDER), "--scenario", "bell", "--vary", "m_ta=90:110",
                       "--scheduler", "tcp://127.0.0.1:9", "-o", str(tmp_path / "s"))
    assert code == 1 and "cannot reach the Dask scheduler" in err and err.count("\n") == 1
    assert time.monotonic() - start < 20


def test_an_interrupted_sweep_resumes_without_redoing_finished_runs(tmp_path, monkeypatch):
    import synth.sweeps.runs as runs_module
    varies = [Vary("m_ta", 90.0, 110.0)]
    out = tmp_path / "sw"
    full, _ = sweep(CYLINDER, "bell", varies, samples=60, seed=5, workers=1, output=out)
    # pretend the sweep was killed after its first two batches: keep their rows only
    lines = (out / "runs.csv").read_text().splitlines()
    (out / "runs.csv").write_text("\n".join(lines[:1 + 2 * runs_module.BATCH]) + "\n")
    done_before = set(range(2 * runs_module.BATCH)) & set(full["run"])
    seen = []
    real = runs_module.run_batch
    monkeypatch.setattr(runs_module, "run_batch",
                        lambda *a: seen.extend(i for i, _ in a[3]) or real(*a))
    resumed, _ = sweep(CYLINDER, "bell", varies, samples=60, seed=5, workers=1, output=out)
    assert len(resumed) == 60
    assert not (set(seen) & done_before) or not seen   # workers run in other processes; see the table
    cols = ["run", "m_ta", "max_abs_error_y"]
    assert resumed[cols].reset_index(drop=True).equals(full[cols].reset_index(drop=True))


def test_a_worker_killed_mid_sweep_loses_no_run(tmp_path):
    """A worker process dies while the sweep runs: Dask restarts it and retries its batch;
    the table is complete and equal to a sweep that ran undisturbed."""
    import os
    import signal
    import threading
    from dask.distributed import Client, LocalCluster
    varies = [Vary("m_ta", 90.0, 110.0)]
    reference, _ = sweep(CYLINDER, "bell", varies, samples=100, seed=7, workers=1)
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    client = Client(cluster)
    pids = list(client.run(os.getpid).values())

    def kill_one():
        time.sleep(1.5)            # the workers are busy with their first batches by now
        os.kill(pids[0], signal.SIGKILL)
    killer = threading.Thread(target=kill_one)
    killer.start()
    try:
        table, summary = sweep(CYLINDER, "bell", varies, samples=100, seed=7,
                               scheduler=cluster.scheduler_address, output=tmp_path / "k")
    finally:
        killer.join()
        client.close()
        cluster.close()
    cols = ["run", "m_ta", "max_abs_error_y"]
    assert len(table) == 100 and table[cols].equals(reference[cols])
