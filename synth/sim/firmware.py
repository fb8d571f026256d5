"""The firmware as a simulation drives it, one sample at a time, whatever it runs on.

`ScenarioRunner.run(firmware=...)` calls a firmware's `start(values)` (the params
fields; `<name>_params_update` runs where the firmware runs), then per sample
`control(x, ref, dist)` or, on sensors, `init(meas)` once and `step(meas, ref)`.
`HostFirmware` is the generated C built by the system compiler in double or float32
(software in the loop); `synth.sim.pil.TargetFirmware` is the float32 build for a
Cortex-M4F run under QEMU (processor in the loop). Values cross as the firmware's
own real type, so a float32 run sees exactly the rounding the target sees.

Example:
    >>> from synth import analyze, derive_law, load_model
    >>> law = derive_law(analyze(load_model("tests/models/pendulum.yaml")))
    >>> fw = HostFirmware(law, "float")
    >>> fw.start([f.value for f in Interface.of(law).params])
    0
    >>> status, u = fw.control([0.1, 0.0], [0.0, 0.0, 0.0], [0.0])
    >>> status, u.dtype
    (0, dtype('float64'))
"""
from __future__ import annotations

import ctypes
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from synth.emit.c.code import emit_c, params_buffer, params_update_function
from synth.errors import ScenarioError
from synth.symbolic.interface import Interface
from synth.symbolic.estimator import estimator_of
from synth.symbolic.law import ControlLaw

REAL_TYPES = {"double": (ctypes.c_double, np.float64), "float": (ctypes.c_float, np.float32)}


def shared_library(directory: Path, sources: list[Path], name: str, what: str) -> ctypes.CDLL:
    """`sources` compiled by the system compiler into `directory`/lib`name`.so and loaded; `what`
    names the build in the error a failed compile raises (that is a bug: the C is generated)."""
    return PendingLibrary(directory, sources, name, what).load()


class PendingLibrary:
    """A shared library the system compiler builds in the background: the compiler starts at once
    (`-std=c99 -O2` by default) and runs while Python goes on; `load()` waits for it and loads it.
    Several pending builds run at the same time, one compiler process each."""

    def __init__(self, directory: Path, sources: list[Path], name: str, what: str,
                 flags: tuple[str, ...] = ("-std=c99", "-O2")):
        cc = shutil.which("cc") or shutil.which("gcc")
        if cc is None:
            raise ScenarioError("simulation needs a C compiler (cc or gcc) on PATH")
        self.what = what
        self.path = directory / f"lib{name}.so"
        self._proc = subprocess.Popen([cc, *flags, "-shared", "-fPIC", *map(str, sources), "-o", str(self.path),
                                       "-lm"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        self._dll: ctypes.CDLL | None = None

    def load(self) -> ctypes.CDLL:
        if self._dll is None:
            _, err = self._proc.communicate()
            if self._proc.returncode != 0:
                raise RuntimeError(f"compiling {self.what} failed:\n{err}")
            self._dll = ctypes.CDLL(str(self.path))
        return self._dll


class HostFirmware:
    """The generated C of `law` in `real` (double or float), compiled for this machine."""

    #: what the result's metrics call this firmware
    kind = "sil"

    def __init__(self, law: ControlLaw, real: str = "float"):
        self.law, self.real = law, real
        self.ctype, self.dtype = REAL_TYPES[real]
        self._dir = tempfile.TemporaryDirectory(prefix="synth-sil-")
        d = Path(self._dir.name)
        name = law.model.name
        for rel, text in emit_c(law, real).items():
            (d / rel).write_text(text)
        self.dll = shared_library(d, [d / f"{name}.c"], name, "the firmware")
        vp = ctypes.c_void_p
        self._control = getattr(self.dll, f"{name}_control")
        self._control.argtypes, self._control.restype = [vp] * 5, ctypes.c_int
        design = estimator_of(law)
        self.state_size = 0
        if design is not None:
            from synth.emit.c.estimator import state_layout
            self.state_size = sum(size for _, size, _ in state_layout(design))
            self._init = getattr(self.dll, f"{name}_init")
            self._init.argtypes, self._init.restype = [vp] * 3, ctypes.c_int
            self._step = getattr(self.dll, f"{name}_step")
            self._step.argtypes, self._step.restype = [vp] * 5, ctypes.c_int
        self.nu = len(law.model.inputs)
        self.state = np.zeros(max(self.state_size, 1), dtype=self.dtype)
        self.params = None

    def _array(self, values) -> np.ndarray:
        return np.ascontiguousarray(np.asarray(values, dtype=np.float64).astype(self.dtype).reshape(-1)
                                    if np.size(values) else np.zeros(1, dtype=self.dtype))

    def start(self, values) -> int:
        """Fill the params fields and run `<name>_params_update`; returns its status."""
        self.params = params_buffer(self.law, values, self.dtype)
        return int(params_update_function(self.dll, self.law)(self.params.ctypes.data))

    def control(self, x, ref, dist) -> tuple[int, np.ndarray]:
        u = np.zeros(self.nu, dtype=self.dtype)
        arrays = [self._array(a) for a in (x, ref, dist)]
        status = self._control(self.params.ctypes.data, *(a.ctypes.data for a in arrays), u.ctypes.data)
        return int(status), u.astype(np.float64)

    def init(self, meas) -> int:
        m = self._array(meas)
        return int(self._init(self.state.ctypes.data, self.params.ctypes.data, m.ctypes.data))

    def step(self, meas, ref) -> tuple[int, np.ndarray, np.ndarray]:
        u = np.zeros(self.nu, dtype=self.dtype)
        m, r = self._array(meas), self._array(ref)
        status = self._step(self.params.ctypes.data, self.state.ctypes.data, m.ctypes.data, r.ctypes.data,
                            u.ctypes.data)
        return int(status), u.astype(np.float64), self.state[:self.state_size].astype(np.float64)

    def report(self) -> dict:
        return {"kind": self.kind, "real": self.real, "runs_on": "this machine (the system compiler)"}

    def close(self) -> None:
        self._dir.cleanup()


__all__ = ["HostFirmware", "Interface"]
