"""FMU backend: FMI 2.0 co-simulation units of the controller, the firmware (`_step` with the
estimator) and the plant (`export`); the C they share is `templates/fmu_common.c.j2`.

Its files are the members of the archives, `<identifier>.fmu/<member>`: the build compiles and zips
each archive (`build.package_fmu`), the one step that is not pure text.
"""
from __future__ import annotations

from synth.emit.fmu import export
from synth.emit.options import EmitOptions
from synth.symbolic.law import ControlLaw


def emit(law: ControlLaw, options: EmitOptions) -> dict[str, str]:
    """`{"<identifier>.fmu/<member>": text}` of every FMU `options` asks for."""
    wanted = []
    if options.fmu:
        wanted.append((export.controller_identifier(law), export.emit_controller_fmu))
        if law.model.measurements:
            wanted.append((export.firmware_identifier(law), export.emit_firmware_fmu))
    if options.fmu_plant:
        wanted.append((export.plant_identifier(law.model), lambda law: export.emit_plant_fmu(law.model)))
    return {f"{ident}.fmu/{member}": text for ident, members in wanted for member, text in members(law).items()}
