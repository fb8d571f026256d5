"""Processor in the loop: the float32 firmware on an emulated Cortex-M4F, driven by the host's plant.

`TargetFirmware(law)` builds the firmware C (`emit_c(law, "float")`) and the target
runtime (`synth.emit.pil.runtime`) with `arm-none-eabi-gcc` for the Cortex-M4F
(-O2, FPv4-SP, hard-float ABI, newlib's libm), links them for QEMU's `mps2-an386`
board and runs the image under `qemu-system-arm`. The host sends each sample's
inputs over semihosting and reads u, the status and (on sensors) the step's state
back: `ScenarioRunner.run(firmware=...)` drives it exactly as it drives the host
build (`synth.sim.firmware.HostFirmware`). On sensors, every step is followed by a
`_control` call on the x, ref and dist the step gave the law (its result unused), so
both entry points are measured along the run.

Measured on the target image: text/data/bss of the firmware object, the stack each
entry point needed (painted below the caller's SP before every call, read back
after it; beside GCC's -fstack-usage of each function) and the instructions each
call executed: QEMU runs with -icount (every instruction advances the virtual clock
by 2^ICOUNT_SHIFT ns), SysTick counts that clock, and the image calibrates ticks per
instruction with a loop of known length at start.

Example:
    >>> from synth import analyze, derive_law, load_model  # doctest: +SKIP
    >>> fw = TargetFirmware(derive_law(analyze(load_model("tests/models/pendulum.yaml"))))  # doctest: +SKIP
"""
from __future__ import annotations

import select
import shutil
import struct
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from synth.emit.c.code import emit_c
from synth.emit.pil.runtime import pil_runtime
from synth.errors import ScenarioError
from synth.symbolic.interface import Interface
from synth.symbolic.estimator import estimator_of
from synth.symbolic.law import ControlLaw

COMPILER = "arm-none-eabi-gcc"
EMULATOR = "qemu-system-arm"
BOARD = "mps2-an386"
CPU_FLAGS = ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard", "-ffp-contract=off"]
#: each instruction advances QEMU's virtual clock by 2^ICOUNT_SHIFT ns: SysTick (25 MHz) ticks 25.6
#: times per instruction, so counts are exact to a small fraction, up to 655,000 per call (24 bits)
ICOUNT_SHIFT = 10
#: instructions of the image's calibration loop (10,000 x subs, bne)
CALIBRATION_INSTRUCTIONS = 20000
#: seconds the host waits for one reply before it calls the target hung
REPLY_TIMEOUT_S = 30.0
MAGIC = 0x53594E54
COMMANDS = {"exit": 0, "params": 1, "control": 2, "init": 3, "step": 4, "stack": 5}
ENTRIES = ("params_update", "control", "init", "step")


def missing_tools() -> list[str]:
    """The PIL tools this machine lacks (the ARM compiler, its size tool, newlib, QEMU)."""
    lacking = [t for t in (COMPILER, "arm-none-eabi-size", EMULATOR) if shutil.which(t) is None]
    if COMPILER not in lacking:
        found = subprocess.run([COMPILER, *CPU_FLAGS, "-print-file-name=libm.a"], capture_output=True,
                               text=True).stdout.strip()
        if found == "libm.a":      # gcc names the file back when it has none
            lacking.append("newlib (libm.a for the Cortex-M4F)")
    return lacking


def _stack_usage(path: Path) -> dict[str, int]:
    """Function -> bytes from GCC's .su file ("file:line:col:function<TAB>bytes<TAB>kind")."""
    out = {}
    if path.exists():
        for line in path.read_text().splitlines():
            parts = line.split("\t")
            if len(parts) >= 2 and parts[1].strip().isdigit():
                out[parts[0].rsplit(":", 1)[-1]] = int(parts[1])
    return out


class TargetFirmware:
    """The float32 firmware of `law` on QEMU's Cortex-M4F (see the module doc)."""

    kind = "pil"
    real = "float"

    def __init__(self, law: ControlLaw, where: dict | None = None):
        where = where or {"file": law.model.source or "<model>", "line": 1, "key": "pil"}
        lacking = missing_tools()
        if lacking:
            raise ScenarioError(f"processor in the loop needs {', '.join(lacking)} (Debian: gcc-arm-none-eabi, "
                                "libnewlib-arm-none-eabi, qemu-system-arm)", **where)
        self.law = law
        self.name = name = law.model.name
        self.nu = len(law.model.inputs)
        self._dir = tempfile.TemporaryDirectory(prefix="synth-pil-")
        d = Path(self._dir.name)
        files = dict(emit_c(law, "float"))
        files.update(pil_runtime(law))
        for rel, text in files.items():
            (d / rel).write_text(text)
        objects = []
        for source in (f"{name}.c", "pil_main.c", "pil_startup.c"):
            obj = d / source.replace(".c", ".o")
            proc = subprocess.run([COMPILER, "-std=c99", "-O2", *CPU_FLAGS, "-ffunction-sections", "-fstack-usage",
                                   "-c", str(d / source), "-o", str(obj)], capture_output=True, text=True, cwd=d)
            if proc.returncode != 0:
                raise RuntimeError(f"compiling {source} for the Cortex-M4F failed:\n{proc.stderr}")
            objects.append(obj)
        image = d / f"{name}_pil.elf"
        proc = subprocess.run([COMPILER, *CPU_FLAGS, "-nostartfiles", "-Wl,--gc-sections", "-T", str(d / "pil_link.ld"),
                               *map(str, objects), "-o", str(image), "-lm", "-lc", "-lgcc"],
                              capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"linking the PIL image failed:\n{proc.stderr}")
        sizes = subprocess.run(["arm-none-eabi-size", str(objects[0])], capture_output=True, text=True,
                               check=True).stdout.split("\n")[1].split()
        self.size = {"text": int(sizes[0]), "data": int(sizes[1]), "bss": int(sizes[2])}
        usage = _stack_usage(d / f"{name}.su")
        self.stack_usage = {e: usage[f"{name}_{e}"] for e in ENTRIES if f"{name}_{e}" in usage}
        design = estimator_of(law)
        self.has_step = design is not None
        #: where _step keeps the law's x, dist and ref in its state: _control is measured there too
        self._law_inputs = None
        if design is not None:
            from synth.emit.c.estimator import state_layout
            offsets, at = {}, 0
            for member, size, _ in state_layout(design):
                offsets[member] = (at, size)
                at += size
            # a model without disturbances has no dist member: the law's dist is then empty
            self._law_inputs = [offsets.get(m, (0, 0)) for m in ("x", "ref", "dist")]
        self.instructions: dict[str, list[float]] = {e: [] for e in ENTRIES}
        # unbuffered pipes: select() then sees every byte the target wrote
        self._proc = subprocess.Popen(
            [EMULATOR, "-M", BOARD, "-nographic", "-monitor", "none", "-serial", "none",
             "-semihosting-config", "enable=on,target=native", "-icount", f"shift={ICOUNT_SHIFT},align=off,sleep=off",
             "-kernel", str(image)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=d, bufsize=0)
        try:
            hello = self._read_ints(11)
            if hello[0] != MAGIC:
                raise RuntimeError(f"the PIL image answered {hello[0]:#x}, not its greeting")
            self.nx, nu, self.nref, self.ndist, self.nfields, self.nm, self.nref_step, self.state_size = hello[1:9]
            if nu != self.nu or self.nfields != len(Interface.of(law).params):
                raise RuntimeError("the PIL image's array sizes differ from the law's")
        except BaseException:
            self.close()
            raise
        empty = hello[10]
        self._overhead = empty
        self._ticks_per_instruction = (hello[9] - empty) / CALIBRATION_INSTRUCTIONS

    # -- the channel -----------------------------------------------------------------------------
    def _read(self, size: int) -> bytes:
        data = b""
        while len(data) < size:
            ready, _, _ = select.select([self._proc.stdout], [], [], REPLY_TIMEOUT_S)
            if not ready:
                self._proc.kill()
                raise RuntimeError(f"the PIL target did not answer within {REPLY_TIMEOUT_S:g} s")
            chunk = self._proc.stdout.read(size - len(data))
            if not chunk:
                self._proc.wait()
                err = self._proc.stderr.read().decode(errors="replace")
                raise RuntimeError(f"the PIL target stopped (exit {self._proc.returncode}): {err.strip()}")
            data += chunk
        return data

    def _read_ints(self, n: int) -> tuple[int, ...]:
        return struct.unpack(f"<{n}i", self._read(4 * n))

    def _read_floats(self, n: int) -> np.ndarray:
        return np.frombuffer(self._read(4 * n), dtype="<f4").astype(np.float64) if n else np.zeros(0)

    def _send(self, command: str, *arrays) -> None:
        payload = b"".join(np.asarray(a, dtype=np.float64).astype("<f4").tobytes() for a in arrays)
        message = memoryview(struct.pack("<i", COMMANDS[command]) + payload)
        while message:                       # a raw pipe may take part of a write
            message = message[self._proc.stdin.write(message):]

    def _count(self, entry: str) -> None:
        ticks = struct.unpack("<I", self._read(4))[0]
        self.instructions[entry].append(round((ticks - self._overhead) / self._ticks_per_instruction))

    # -- the firmware interface (synth.sim.firmware) -----------------------------------------------
    def start(self, values) -> int:
        self._send("params", np.asarray(values, dtype=np.float64))
        status = self._read_ints(1)[0]
        self._count("params_update")
        return status

    def control(self, x, ref, dist) -> tuple[int, np.ndarray]:
        self._send("control", np.asarray(x)[:self.nx], np.asarray(ref)[:self.nref], np.asarray(dist)[:self.ndist])
        status = self._read_ints(1)[0]
        u = self._read_floats(self.nu)
        self._count("control")
        return status, u

    def init(self, meas) -> int:
        self._send("init", np.asarray(meas)[:self.nm])
        status = self._read_ints(1)[0]
        self._read_floats(self.state_size)
        self._count("init")
        return status

    def step(self, meas, ref) -> tuple[int, np.ndarray, np.ndarray]:
        self._send("step", np.asarray(meas)[:self.nm], np.asarray(ref)[:self.nref_step])
        status = self._read_ints(1)[0]
        u = self._read_floats(self.nu)
        state = self._read_floats(self.state_size)
        self._count("step")
        # the law alone, on the x, ref and dist this step gave it (for its instruction count)
        self._send("control", *[state[a:a + n] for a, n in self._law_inputs])
        self._read_ints(1)
        self._read_floats(self.nu)
        self._count("control")
        return status, u, state

    def stack(self) -> dict[str, int]:
        """The deepest stack each entry point has used so far [bytes] (painted stack)."""
        self._send("stack")
        used = self._read_ints(4)
        return {e: b for e, b in zip(ENTRIES, used) if self.instructions[e]}

    def report(self) -> dict:
        """What was measured on the target image, for the result's JSON."""
        counts = {e: {"calls": len(v), "mean": round(float(np.mean(v)), 1), "min": int(np.min(v)),
                      "max": int(np.max(v))}
                  for e, v in self.instructions.items() if v}
        return {"kind": self.kind, "real": self.real,
                "runs_on": f"{EMULATOR} -M {BOARD} (Cortex-M4F, FPv4-SP), -icount shift={ICOUNT_SHIFT}",
                "compiler": f"{COMPILER} -O2 {' '.join(CPU_FLAGS)}",
                "firmware_object_bytes": self.size, "stack_bytes_painted": self.stack(),
                "stack_bytes_gcc_static": self.stack_usage, "instructions": counts}

    def close(self) -> None:
        """Stop QEMU (asking the image to exit first) and remove the build directory; idempotent."""
        if self._dir is None:
            return
        if self._proc.poll() is None:
            try:
                self._send("exit")
                self._proc.wait(timeout=10)
            except (OSError, subprocess.TimeoutExpired):
                self._proc.kill()
                self._proc.wait()
        for stream in (self._proc.stdin, self._proc.stdout, self._proc.stderr):
            stream.close()
        self._dir.cleanup()
        self._dir = None
