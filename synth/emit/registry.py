"""The backends a build runs: each is a folder of `synth/emit/` with `emit(law, options) -> {path: text}`.

`build.build_files` iterates `BACKENDS` in order and merges what each gives; a backend that reads the
proof is emitted again once the proof is known; a packaged backend's files are archive members
(`<archive>/<member>`) that the build packages. Adding a backend is a folder and a line here.

Example:
    >>> [b.name for b in BACKENDS]
    ['c', 'casadi', 'manifest', 'report', 'proof', 'fmu', 'plant', 'pil']
    >>> [b.name for b in BACKENDS if b.runs(EmitOptions(fmu=True))]
    ['c', 'casadi', 'manifest', 'report', 'fmu']
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from synth.emit import c, casadi, fmu, manifest, pil, plant, proof, report
from synth.emit.options import EmitOptions
from synth.symbolic.law import ControlLaw


@dataclass(frozen=True)
class Backend:
    """`emit` gives the backend's files; `runs` says whether a build with these options runs it;
    `reads_proof`: emitted again with the proof; `packaged`: its files are members of archives."""
    name: str
    emit: Callable[[ControlLaw, EmitOptions], dict[str, str]]
    runs: Callable[[EmitOptions], bool]
    reads_proof: bool = False
    packaged: bool = False


def _always(options: EmitOptions) -> bool:
    return True


def _never(options: EmitOptions) -> bool:
    """Not a build's output: `synth simulate` and the PIL run call these backends themselves."""
    return False


BACKENDS = (
    Backend("c", c.emit, _always),
    Backend("casadi", casadi.emit, _always),
    Backend("manifest", manifest.emit, _always, reads_proof=True),
    Backend("report", report.emit, _always, reads_proof=True),
    Backend("proof", proof.emit, lambda o: o.proof is not None, reads_proof=True),
    Backend("fmu", fmu.emit, lambda o: o.fmu or o.fmu_plant, packaged=True),
    Backend("plant", plant.emit, _never),
    Backend("pil", pil.emit, _never),
)
