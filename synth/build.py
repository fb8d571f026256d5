"""Build: ControlLaw -> every artifact as {relative path: text}, and writing them to disk.

`build_files` calls the pure emitters (C, CasADi, manifest, report) and merges
their outputs; `write_files` is the only place that touches the file system.
The same model always gives byte-identical files.

Example:
    >>> from synth import api
    >>> files = build_files(api.derive_law(api.analyze(api.load_model("examples/hydraulic_cylinder.yaml"))))  # doctest: +SKIP
    >>> sorted(files)  # doctest: +SKIP
    ['hydraulic_cylinder.c', 'hydraulic_cylinder.casadi', 'hydraulic_cylinder.h', 'manifest.json', 'report.md']
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Mapping

from synth.emit.c_code import emit_c
from synth.emit.casadi_function import emit_casadi
from synth.emit.report import emit_manifest, emit_report
from synth.symbolic.law import ControlLaw


def build_files(law: ControlLaw, real: str = "double") -> dict[str, str]:
    """All generated files for `law`; `real` is "double" or "float" (the C type).

    Example:
        >>> from synth import analyze, derive_law, load_model
        >>> law = derive_law(analyze(load_model("tests/models/pendulum.yaml")))
        >>> sorted(build_files(law, "float"))
        ['manifest.json', 'pendulum.c', 'pendulum.casadi', 'pendulum.h', 'report.md']
    """
    files: dict[str, str] = {}
    for part in (emit_c(law, real), emit_casadi(law), emit_manifest(law, real), emit_report(law, real)):
        overlap = files.keys() & part.keys()
        if overlap:
            raise RuntimeError(f"two emitters produced {sorted(overlap)}")
        files.update(part)
    return dict(sorted(files.items()))


def write_files(files: Mapping[str, str], directory: str | Path) -> list[Path]:
    """Write `files` under `directory` (created if needed); returns the paths written.

    Each file is written to a temporary name and renamed, so a reader never
    sees half a file.

    Example:
        >>> import tempfile, pathlib
        >>> out = pathlib.Path(tempfile.mkdtemp())
        >>> [p.name for p in write_files({"a/b.txt": "hello"}, out)]
        ['b.txt']
    """
    directory = Path(directory)
    written = []
    for rel, text in files.items():
        path = directory / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(text, encoding="utf-8", newline="\n")
        os.replace(tmp, path)
        written.append(path)
    return written
