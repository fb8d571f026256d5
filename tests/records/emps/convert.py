"""How estimation.csv and validation.csv were made from the EMPS benchmark's files (not run by the
suite: the .mat files are not in the repository).

    python tests/records/emps/convert.py DATA_EMPS.mat DATA_EMPS_PULSES.mat

The benchmark samples at 1 kHz (24,841 samples, 24.84 s).  Each file here keeps every fifth
sample (5 ms): the encoder's position at that sample, and as the input the mean of the five
controller voltages of the 5 ms that start there (the impulse the motor's force gave over the
interval, which a held input reproduces); the validation record's force pulses the same way, as a
measured disturbance.  Positions in mm (the encoder's 5e-5 mm steps kept), voltages and forces to
1e-5.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from scipy.io import loadmat

DECIMATE = 5


def _blocks(x: np.ndarray, n: int) -> np.ndarray:
    return x[:n * DECIMATE].reshape(n, DECIMATE).mean(axis=1)


def convert(mat: Path, out: Path, pulses: bool) -> None:
    data = loadmat(str(mat))
    t, q, u = (data[k].ravel() for k in ("t", "qm", "vir"))
    n = len(t) // DECIMATE
    columns = {"t [s]": t[::DECIMATE][:n], "U [V]": _blocks(u, n), "pos [mm]": 1e3 * q[::DECIMATE][:n]}
    formats = ["%.3f", "%.5f", "%.5f"]
    if pulses:
        columns["F_d [N]"] = _blocks(data["pulses_N"].ravel(), n)
        formats.append("%.5f")
    np.savetxt(out, np.column_stack(list(columns.values())), fmt=formats, delimiter=",",
               header=",".join(columns), comments="")


if __name__ == "__main__":
    here = Path(__file__).parent
    convert(Path(sys.argv[1]), here / "estimation.csv", pulses=False)
    convert(Path(sys.argv[2]), here / "validation.csv", pulses=True)
