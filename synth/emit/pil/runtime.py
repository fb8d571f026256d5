"""Target runtime of the processor-in-the-loop image: ControlLaw -> {path: text} (pure).

Beside the float32 firmware (`<name>.c`, `<name>.h`) a PIL image for QEMU's
`mps2-an386` board (Cortex-M4F) needs a start-up file (vector table, .data and
.bss, the FPU enabled), a linker script for the board's memory map and a main
that the host drives one sample at a time over semihosting (`templates/pil_*.j2`;
the protocol is described in `pil_main.c`).

Example:
    >>> from synth import analyze, derive_law, load_model
    >>> sorted(pil_runtime(derive_law(analyze(load_model("tests/models/pendulum.yaml")))))
    ['pil_link.ld', 'pil_main.c', 'pil_startup.c', 'pil_target.h']
"""
from __future__ import annotations

from synth.emit.templating import render
from synth.symbolic.interface import Interface
from synth.symbolic.estimator import estimator_of
from synth.symbolic.law import ControlLaw


def pil_runtime(law: ControlLaw) -> dict[str, str]:
    """The runtime files of `law`'s PIL image (the firmware itself comes from emit_c)."""
    name = law.model.name
    context = {"name": name, "NAME": name.upper(), "n_fields": len(Interface.of(law).params),
               "step": estimator_of(law) is not None}
    return {"pil_startup.c": render("pil/pil_startup.c.j2", **context),
            "pil_target.h": render("pil/pil_target.h.j2", **context),
            "pil_link.ld": render("pil/pil_link.ld.j2", **context),
            "pil_main.c": render("pil/pil_main.c.j2", **context)}
