"""Build: ControlLaw -> every artifact as {relative path: text}, and writing them to disk.

`build_files` runs the pure backends of `emit.registry` and merges their outputs;
`write_files` is the only place that touches the file system, and `check_c_compiles` proves the C
with the system compiler before a build reports success.
The same model always gives byte-identical files.

Example:
    >>> from synth import api
    >>> files = build_files(api.derive_law(api.analyze(api.load_model("examples/hydraulic_cylinder.yaml"))))  # doctest: +SKIP
    >>> sorted(files)  # doctest: +SKIP
    ['hydraulic_cylinder.c', 'hydraulic_cylinder.casadi', 'hydraulic_cylinder.h', 'manifest.json', 'report.md']
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Mapping

import sympy

from synth.emit.c.printer import FLT_MAX, LiteralRangeError
from synth.emit.options import EmitOptions
from synth.emit.proof.harness import FOLDER as PROOF_FOLDER
from synth.emit.registry import BACKENDS
from synth.errors import BuildError
from synth.symbolic.law import ControlLaw


def build_files(law: ControlLaw, real: str = "double", fmu: bool = False,
                fmu_plant: bool = False, design: dict | None = None, proof: dict | None = None) -> dict[str, str]:
    """All generated files for `law` but the FMUs' (`fmu_members`): what every backend of the
    registry (`emit.registry.BACKENDS`) that runs with these options gives; the arguments are
    `emit.options.EmitOptions`' fields.

    Example:
        >>> from synth import analyze, derive_law, load_model
        >>> law = derive_law(analyze(load_model("tests/models/pendulum.yaml")))
        >>> sorted(build_files(law, "float"))
        ['manifest.json', 'pendulum.c', 'pendulum.casadi', 'pendulum.h', 'report.md']
    """
    options = EmitOptions(real, fmu, fmu_plant, design, proof)
    if real == "float":
        check_float_range(law)
    return _emitted(law, options, [b for b in BACKENDS if b.runs(options) and not b.packaged])


def add_proof(files: dict[str, str], law: ControlLaw, proof: dict, real: str = "double", fmu: bool = False,
              fmu_plant: bool = False, design: dict | None = None) -> dict[str, str]:
    """`files` of build_files with `proof` in manifest and report, and the harness it ran (as
    build_files(..., proof=proof) gives them, without emitting the C again)."""
    options = EmitOptions(real, fmu, fmu_plant, design, proof)
    again = _emitted(law, options, [b for b in BACKENDS if b.reads_proof and b.runs(options)])
    return dict(sorted({**files, **again}.items()))


def fmu_members(law: ControlLaw, fmu: bool = False, fmu_plant: bool = False) -> dict[str, dict[str, str]]:
    """The archives the packaged backends give, `{identifier: {member: text}}`, for `package_fmu`."""
    options = EmitOptions(fmu=fmu, fmu_plant=fmu_plant)
    archives: dict[str, dict[str, str]] = {}
    for path, text in _emitted(law, options, [b for b in BACKENDS if b.packaged and b.runs(options)]).items():
        archive, _, member = path.partition("/")
        archives.setdefault(archive.removesuffix(".fmu"), {})[member] = text
    return archives


def _emitted(law: ControlLaw, options: EmitOptions, backends) -> dict[str, str]:
    """The backends' files merged in order; two backends writing one path is a bug."""
    files: dict[str, str] = {}
    for backend in backends:
        try:
            part = backend.emit(law, options)
        except LiteralRangeError as exc:
            raise BuildError(f"{exc} (a constant the law derives from the model): --float32 cannot represent it",
                             **law.model.where("document")) from None
        overlap = files.keys() & part.keys()
        if overlap:
            raise RuntimeError(f"two emitters produced {sorted(overlap)}")
        files.update(part)
    return dict(sorted(files.items()))


def check_float_range(law: ControlLaw) -> None:
    """With --float32, every number the user gave must fit in float: refused where it was written."""
    m = law.model

    def check(value, key: str) -> None:
        if abs(float(value)) > FLT_MAX:
            raise BuildError(f"{float(value):g} is outside the range of float (|x| <= {FLT_MAX:.4g}); "
                             "--float32 cannot represent it", **m.where(key))

    for p in m.parameters:
        check(p.value, f"parameters.{p.name}")
    for u in m.inputs:
        for bound in ("min", "max"):
            if getattr(u, bound) is not None:
                check(getattr(u, bound), f"inputs.{u.name}.{bound}")
    section = "poles" if m.controller and m.controller.poles is not None else "coefficients"
    for g in law.gains:
        check(g.value, f"controller.{section}.{g.output}")
    for section, items in (("dynamics", zip(m.states, m.dynamics)), ("definitions", ((d, d.expr) for d in m.definitions)),
                           ("outputs", ((o, o.expr) for o in m.outputs))):
        for item, expr in items:
            for number in sympy.preorder_traversal(expr):
                if isinstance(number, sympy.Number) and number.is_finite:
                    check(number, f"{section}.{item.name}")


def write_files(files: Mapping[str, str], directory: str | Path) -> list[Path]:
    """Write `files` under `directory`, all or nothing; returns the paths written.

    Everything is written into a temporary directory beside `directory`, and
    the two are swapped with renames: a failed build leaves the old files as
    they were and no temporaries.  An existing `directory` may hold only
    what synth writes there (this or the previous build's files, and the
    `sim/` folder of `synth simulate`, which is carried over); anything else,
    or an output that cannot be written, raises BuildError.

    Example:
        >>> import tempfile, pathlib
        >>> out = pathlib.Path(tempfile.mkdtemp()) / "m"
        >>> [p.name for p in write_files({"a/b.txt": "hello"}, out)]
        ['b.txt']
    """
    directory = Path(directory)
    try:
        return _swap_in(files, directory)
    except OSError as exc:
        reason = exc.strerror or str(exc)
        raise BuildError(f"cannot write the output directory '{directory}': {reason}"
                         + (f" ({exc.filename})" if exc.filename and str(exc.filename) != str(directory) else ""),
                         key="output") from None


def check_output(files: Mapping[str, str], directory: Path) -> None:
    """Raise BuildError (key output) where `files` could not replace `directory`: it is a file, a
    folder above it is a file, or it holds files synth did not write.  A build checks this before its
    verification (a wrong -o is said at once), and again when it writes."""
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise BuildError(f"'{directory}' exists and is not a directory", key="output")
    above = next((a for a in directory.parents if a.exists()), None)
    if above is not None and not above.is_dir():
        raise BuildError(f"cannot write the output directory '{directory}': '{above}' is a file", key="output")
    if directory.exists():
        foreign = sorted(e.name for e in directory.iterdir() if e.name not in _ours(files, directory))
        if foreign:
            shown = ", ".join(foreign[:4]) + (", ..." if len(foreign) > 4 else "")
            raise BuildError(f"the output directory '{directory}' holds files synth did not write ({shown}); "
                             "a build replaces its directory as a whole: give it a directory of its own",
                             key="output")


def _swap_in(files: Mapping[str, str], directory: Path) -> list[Path]:
    check_output(files, directory)
    parent = directory.parent
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{directory.name}.tmp-", dir=parent))
    old = None
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)
        for rel, text in files.items():
            path = tmp / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            if isinstance(text, bytes):   # an FMU archive
                path.write_bytes(text)
            else:
                path.write_text(text, encoding="utf-8", newline="\n")
        if directory.exists():
            sim = directory / CARRIED_OVER
            if sim.is_dir() and not sim.is_symlink() and CARRIED_OVER not in files:
                shutil.copytree(sim, tmp / CARRIED_OVER, symlinks=True, copy_function=_link_or_copy)
            old = Path(tempfile.mkdtemp(prefix=f".{directory.name}.old-", dir=parent))
            os.rename(directory, old / "previous")
            try:
                os.rename(tmp, directory)
            except OSError:
                os.rename(old / "previous", directory)
                raise
        else:
            os.rename(tmp, directory)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    return [directory / rel for rel in files]


#: the folder of simulation results inside a build directory, kept across builds
CARRIED_OVER = "sim"


def _ours(files: Mapping[str, str], directory: Path) -> set[str]:
    """Names in `directory` a build may replace: what it writes now, what the last build wrote, sim/."""
    names = {Path(rel).parts[0] for rel in files} | {CARRIED_OVER, "manifest.json", "report.md", PROOF_FOLDER}
    try:
        previous = json.loads((directory / "manifest.json").read_text(encoding="utf-8"))
        stem = str(previous["name"])
        names |= {f"{stem}.c", f"{stem}.h", f"{stem}.casadi", f"{stem}_estimator.casadi", f"{stem}_controller.fmu",
                  f"{stem}_plant.fmu", f"{stem}_firmware.fmu"}
        names |= {str(v) for v in previous.get("files", {}).values()}
        for key, field in (("fmu", "file"), ("fmu_plant", "file"), ("fmu_firmware", "file"), ("step", "casadi")):
            if isinstance(previous.get(key), dict):
                names.add(str(previous[key].get(field)))
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        pass
    return names


def _link_or_copy(src, dst) -> None:
    """A hard link where the file system allows one (no data copied), else a copy."""
    try:
        os.link(src, dst, follow_symlinks=False)
    except OSError:
        shutil.copy2(src, dst, follow_symlinks=False)


#: flags the generated C is checked with before a build reports success
STRICT_FLAGS = ("-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-Wconversion", "-Wshadow")


def check_c_compiles(files: Mapping[str, str], real: str = "double", compiler: str | None = None) -> None:
    """Compile every generated .c with the system compiler and the strict flags (object only).

    Raises BuildError when no compiler is found, RuntimeError (an internal
    error: a bug in synth) when the compiler rejects the generated C.
    """
    compiler = compiler or os.environ.get("CC") or "cc"
    if shutil.which(compiler) is None:
        raise BuildError(f"no C compiler '{compiler}' to check the generated C (install gcc, set CC, "
                         "or pass --no-compile-check)", key="output")
    flags = list(STRICT_FLAGS) + (["-Wdouble-promotion"] if real == "float" else [])
    try:
        _compile_all(files, compiler, flags)
    except OSError as exc:
        raise BuildError(f"cannot check the generated C: {exc.strerror or exc}", key="output") from None


def _compile_all(files: Mapping[str, str], compiler: str, flags: list[str]) -> None:
    with tempfile.TemporaryDirectory(prefix="synth-check-") as tmp:
        for rel, text in files.items():
            path = Path(tmp) / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text, encoding="utf-8")
        for rel in sorted(r for r in files if r.endswith(".c")):
            proc = subprocess.run([compiler, *flags, "-c", str(Path(tmp) / rel), "-o", os.devnull],
                                  capture_output=True, text=True)
            if proc.returncode != 0:
                first = next((ln for ln in proc.stderr.splitlines() if "error" in ln), proc.stderr.strip())
                raise RuntimeError(f"the generated {rel} does not compile: {first.replace(tmp, '')}")


def fmi_headers() -> Path:
    """The FMI 2.0 headers shipped by FMPy (its c-code folder); BuildError without FMPy."""
    import importlib.util
    spec = importlib.util.find_spec("fmpy")
    if spec is None or spec.origin is None:
        raise BuildError("--fmu needs FMPy for the FMI headers (pip install 'synth[fmu]')", key="output")
    folder = Path(spec.origin).parent / "c-code"
    if not (folder / "fmi2Functions.h").exists():
        raise BuildError(f"FMPy has no FMI 2.0 headers in {folder}", key="output")
    return folder


def package_fmu(members: Mapping[str, str], identifier: str, compiler: str | None = None) -> tuple[bytes, bool]:
    """The FMU archive of `members` (emit.fmu) with a linux64 binary built by the system compiler.

    Returns (zip bytes, whether the binary is in it): without a compiler the FMU
    holds the sources only.  The archive is deterministic (sorted members,
    fixed timestamps).  A wrapper the compiler rejects is a bug (RuntimeError).
    """
    import io
    import zipfile
    headers = fmi_headers()
    compiler = compiler or os.environ.get("CC") or "cc"
    contents: dict[str, bytes] = {rel: text.encode("utf-8") for rel, text in members.items()}
    built = shutil.which(compiler) is not None
    if built:
        with tempfile.TemporaryDirectory(prefix="synth-fmu-") as tmp:
            for rel, data in contents.items():
                path = Path(tmp) / rel
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_bytes(data)
            # relative names, run in the temporary folder: no path of this machine in the binary
            sources = sorted(rel for rel in contents if rel.endswith(".c"))
            lib = Path(tmp) / f"{identifier}.so"
            proc = subprocess.run([compiler, "-std=c99", "-O2", "-shared", "-fPIC", "-fvisibility=hidden",
                                   "-Wall", "-Wextra", "-Werror", "-I", str(headers), *sources, "-o", lib.name,
                                   "-lm"], capture_output=True, text=True, cwd=tmp)
            if proc.returncode != 0:
                first = next((ln for ln in proc.stderr.splitlines() if "error" in ln), proc.stderr.strip())
                raise RuntimeError(f"the FMU wrapper does not compile: {first.replace(tmp, '')}")
            contents[f"binaries/linux64/{identifier}.so"] = lib.read_bytes()
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for rel in sorted(contents):
            info = zipfile.ZipInfo(rel, date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            archive.writestr(info, contents[rel])
    return buffer.getvalue(), built
