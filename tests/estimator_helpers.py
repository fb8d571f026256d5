"""Calling a generated `<name>_init`/`<name>_step` through ctypes, with the state as a NumPy view."""
from __future__ import annotations

import ctypes
import subprocess
from pathlib import Path

import numpy as np

from synth.emit.c.code import emit_c, params_struct
from synth.emit.c.estimator import state_layout
from synth.symbolic.estimator import estimator_of

from helpers import STRICT


class CStep:
    """The generated C of `law` (with its step) as a shared library."""

    def __init__(self, law, directory: Path, real: str = "double"):
        directory.mkdir(parents=True, exist_ok=True)
        name = law.model.name
        for rel, text in emit_c(law, real).items():
            (directory / rel).write_text(text)
        lib = directory / f"lib{name}_step_{real}.so"
        proc = subprocess.run(["gcc", *STRICT, "-O2", "-shared", "-fPIC", str(directory / f"{name}.c"), "-o",
                               str(lib), "-lm"], capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr[:3000]
        self.dll = ctypes.CDLL(str(lib))
        self.law, self.design = law, estimator_of(law)
        self.dtype = np.float64 if real == "double" else np.float32
        self.layout = state_layout(self.design)
        self.size = sum(size for _, size, _ in self.layout)
        self.state = np.zeros(self.size, dtype=self.dtype)
        self.params = params_struct(self.dll, law, dtype=self.dtype)
        vp = ctypes.c_void_p
        self._init = getattr(self.dll, f"{name}_init")
        self._init.argtypes, self._init.restype = [vp] * 3, ctypes.c_int
        self._step = getattr(self.dll, f"{name}_step")
        self._step.argtypes, self._step.restype = [vp] * 5, ctypes.c_int
        self.nu = len(law.model.inputs)

    def member(self, name: str) -> np.ndarray:
        """A view of one member of the state struct."""
        pos = 0
        for member, size, _ in self.layout:
            if member == name:
                return self.state[pos:pos + size]
            pos += size
        raise KeyError(name)

    def set_params(self, values) -> None:
        self.params = params_struct(self.dll, self.law, values, self.dtype)

    def init(self, meas) -> int:
        meas = np.ascontiguousarray(meas, dtype=self.dtype)
        return self._init(self.state.ctypes.data, self.params.ctypes.data, meas.ctypes.data)

    def step(self, meas, ref) -> tuple[int, np.ndarray]:
        meas = np.ascontiguousarray(meas, dtype=self.dtype)
        ref = np.ascontiguousarray(ref, dtype=self.dtype)
        u = np.zeros(max(self.nu, 1), dtype=self.dtype)
        status = self._step(self.params.ctypes.data, self.state.ctypes.data, meas.ctypes.data, ref.ctypes.data,
                            u.ctypes.data)
        return status, u


def random_walk_readings(seed: int, steps: int = 20):
    """(first reading, [(reading, reference) per step]) of two sensors wandering by 0.05 a step around
    (0.1, 0.2), the reference held at 0.3: what the random-plant twin tests feed both steps."""
    rng = np.random.default_rng(seed)
    first = meas = np.array([0.1, 0.2])
    out = []
    for _ in range(steps):
        meas = meas + rng.normal(0.0, 0.05, 2)
        out.append((meas, np.array([0.3, 0.0, 0.0])))
    return first, out
