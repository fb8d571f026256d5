"""PIL backend: the runtime of the processor-in-the-loop image for QEMU's Cortex-M4F board (`runtime`);
the firmware in it is the C backend's float32 output.
"""
from __future__ import annotations

from synth.emit.options import EmitOptions
from synth.emit.pil.runtime import pil_runtime
from synth.symbolic.law import ControlLaw


def emit(law: ControlLaw, options: EmitOptions) -> dict[str, str]:
    """Start-up, linker script, target header and main of the PIL image."""
    return pil_runtime(law)
