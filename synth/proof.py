"""Proof stage: the generated C and its Eva harness -> Frama-C runs -> the `proof` record.

`prove` writes the build's C and `emit.proof.harness`'s files into a temporary folder, runs
Frama-C's Eva once per entry point of the harness (in parallel), and reads its property
report: every alarm (an operation Eva cannot prove free of run-time errors) with its kind and
line, and the status of every contract of the generated functions.  `synth_eva_control` runs
with Eva's default float checks (a NaN or infinite result is an alarm), `synth_eva_control_any`
on any double with `-warn-special-float none` (NaN and Inf allowed in between, the contract
must hold anyway), `synth_eva_step` with the default checks; the step's alarms are each named
with the run-time guard that catches what the analysis could not exclude (`STEP_GUARDS`).
`synth_eva_init_any` and `synth_eva_step_any` prove the step's inductive invariant on any double:
`_init` establishes `<name>_invariant`, and one `_step` from any state satisfying it keeps it and
its contract (u finite in its limits, z and P finite), so every step does.

A property Eva calls valid holds on every value of the box, under the hypotheses of the alarms
of the same run (none, for the law's two runs when they prove).

Example:
    >>> from synth import analyze, derive_law, load_model, build_files  # doctest: +SKIP
    >>> law = derive_law(analyze(load_model("examples/hydraulic_cylinder.yaml")))  # doctest: +SKIP
    >>> prove(build_files(law), law)["entries"][0]["alarms"]  # doctest: +SKIP
    []
"""
from __future__ import annotations

import csv
import os
import re
import shutil
import subprocess
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Mapping

from synth.emit.proof.harness import ENTRIES, FOLDER, STEP_ANY_ENTRIES, STEP_ENTRY, emit_proof_harness, harness_box
from synth.errors import BuildError
from synth.symbolic.estimator import estimator_of
from synth.symbolic.law import ControlLaw

#: options of every Eva run: loops up to 100 iterations analysed one by one (the zeroing of P,
#: the elimination), no progress output
EVA_OPTIONS = ("-eva", "-eva-no-show-progress", "-eva-auto-loop-unroll", "100")
#: a second run where the first leaves alarms: each interval of a variable that occurs more than
#: once in a nonlinear expression (x*x, 1 + v*v) cut in 10, which removes the alarms of
#: non-relational products; not the default, as it can take minutes on a large law
SUBDIVIDE = ("-eva-subdivide-non-linear", "10")
#: seconds a run may take before its result is the one without SUBDIVIDE
TIMEOUT = 120
#: the statuses of Frama-C's report that prove a property, or show its code unreachable
PROVEN = {"Valid", "Considered valid", "Dead", "Valid but dead", "Unknown but dead", "Invalid but dead"}
#: what catches at run time what Eva cannot exclude in _step, by the function the alarm is in
#: (the generated name without the model's prefix)
_HOLD = ("the finite test of z and P after the prediction in _step: a prediction that is not finite "
         "is undone (z and P held, P grown by the process noise) with STATUS_ESTIMATOR")
STEP_GUARDS = {
    "est_model": _HOLD,
    "tangent": _HOLD,
    "phi_times": _HOLD,
    "predict": _HOLD,
    "health": "the covariance health test: a Cholesky pivot that is not positive (NaN or -Inf "
              "included) drops P's correlations, its variances bounded (STATUS_ESTIMATOR)",
    "update": "the measurement update's tests: the gate, a positive innovation variance, and the "
              "finite test of z and P after the update (else the reading is not fused)",
    "finite": "it is that test (v - v is NaN for NaN and Inf): the value it meets may be anything",
    "control": "the law's own guards on the estimates: a non-finite w or a fails |w| < LIMIT |a| "
               "and the fallback is returned (STATUS_DOMAIN | STATUS_FALLBACK)",
    "div": "synth__div returns NaN for a zero divisor on purpose: the caller's finite test takes "
           "it (STATUS_DOMAIN, or the prediction's finite test: STATUS_ESTIMATOR)",
    "solve": "the solve's pivot test (STATUS_SINGULAR)",
}


#: what each run assumes, as the report says it
CHECKS = {
    "any": "any double, NaN and Inf allowed in between (-warn-special-float none)",
    "ranges": "the model's ranges, default float checks (a NaN or Inf is an alarm)",
    "synth_eva_init_any": "_init on any double parameters and readings (-warn-special-float none): it "
                          "must establish the state's invariant",
    "synth_eva_step_any": "_step from any state satisfying the invariant, any double parameters, readings and "
                          "references (-warn-special-float none): it must keep the invariant and the contract",
}


def frama_c() -> str | None:
    """The frama-c executable on PATH (FRAMA_C overrides), or None."""
    return shutil.which(os.environ.get("FRAMA_C", "frama-c"))


def frama_c_version(exe: str) -> str:
    proc = subprocess.run([exe, "-version"], capture_output=True, text=True)
    return proc.stdout.strip() or proc.stderr.strip()


def prove(files: Mapping[str, str], law: ControlLaw, real: str = "double", step: bool = True,
          progress=None, only: tuple[str, ...] | None = None) -> dict:
    """Run Eva on the build's C (`files`, from build.build_files); the `proof` record of the manifest.
    `step`: analyse the firmware step too, where the model has one; `only`: just these entry points
    (a test's choice; a build runs them all); `progress` (`synth.progress.Progress`) hears of every
    entry point proven.

    Raises BuildError when Frama-C is not installed; RuntimeError (a bug in synth) when it rejects
    the generated C or its harness."""
    exe = frama_c()
    if exe is None:
        raise BuildError("--prove needs Frama-C with its Eva plug-in, and 'frama-c' is not on PATH "
                         "(Debian/Ubuntu: apt install frama-c-base)", key="prove")
    name = law.model.name
    harness = emit_proof_harness(law, real)
    entries = [(entry, any_double) for entry, any_double in ENTRIES]
    if step and estimator_of(law) is not None:
        entries += [(STEP_ENTRY, False), *STEP_ANY_ENTRIES]
    if only is not None:
        entries = [e for e in entries if e[0] in only]
    with tempfile.TemporaryDirectory(prefix="synth-prove-") as tmp:
        for rel, text in {**{k: v for k, v in files.items() if k.endswith((".c", ".h"))}, **harness}.items():
            path = Path(tmp) / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text, encoding="utf-8")
        if progress is not None:
            progress.expect(len(entries))

        def run(entry):
            result = _run(exe, Path(tmp) / FOLDER, name, *entry)
            if progress is not None:
                progress.advance()
            return result
        with ThreadPoolExecutor(max_workers=max(1, min(len(entries), os.cpu_count() or 1))) as pool:
            runs = list(pool.map(run, entries))
    # the intervals of the ranges runs the model does not declare, and where each comes from
    elsewhere = [{"input": f"{r['where']}[{r['index']}] {r['name']}", "lo": r["lo"], "hi": r["hi"], "from": r["why"]}
                 for r in harness_box(law, real) if r["why"] != "declared"
                 and (step or not r["where"].startswith("step "))]
    return {"tool": f"Frama-C {frama_c_version(exe)} (Eva)", "harness": f"{FOLDER}/{name}_eva.c",
            "box_not_declared": elsewhere, "entries": runs}


def eva_command(name: str, entry: str, any_double: bool, subdivide: bool = False) -> list[str]:
    """The frama-c command line of one run, from the harness's folder (as the manifest records it)."""
    return ["frama-c", *EVA_OPTIONS, *(SUBDIVIDE if subdivide else ()),
            *(["-warn-special-float", "none"] if any_double else []),
            "-main", entry, "-cpp-extra-args=-I.. -include eva_prelude.h", f"{name}_eva.c", f"../{name}.c",
            "-then", "-report-csv", f"{entry}.csv"]


def _run(exe: str, folder: Path, name: str, entry: str, any_double: bool) -> dict:
    """One entry point: a plain run, and where it leaves alarms a subdivided one (kept if it ends)."""
    result = _eva(exe, folder, name, entry, any_double, False, None)
    if result["alarms"]:
        try:
            result = _eva(exe, folder, name, entry, any_double, True, TIMEOUT)
        except (subprocess.TimeoutExpired, RuntimeError):
            pass    # the plain run's result stands (Frama-C 25 can overflow its stack here)
    return result


def _eva(exe: str, folder: Path, name: str, entry: str, any_double: bool, subdivide: bool,
         timeout: float | None) -> dict:
    command = eva_command(name, entry, any_double, subdivide)
    report = folder / f"{entry}.csv"
    report.unlink(missing_ok=True)
    # Frama-C resolves its file arguments against $PWD, which a cwd= alone leaves as it was
    proc = subprocess.run([exe, *command[1:]], capture_output=True, text=True, cwd=folder,
                          env={**os.environ, "PWD": str(folder)}, timeout=timeout)
    if proc.returncode != 0 or not report.exists():
        last = [ln for ln in (proc.stdout + proc.stderr).splitlines() if "Error" in ln or "error" in ln]
        raise RuntimeError(f"Frama-C could not analyse the generated C ({entry}): "
                           f"{(last or ['exit status %d' % proc.returncode])[0].strip()}")
    with report.open(encoding="utf-8", newline="") as fh:
        rows = list(csv.DictReader(fh, delimiter="\t"))
    return {"entry": entry, "checks": CHECKS.get(entry, CHECKS["any"] if any_double else CHECKS["ranges"]),
            "command": " ".join(_quote(a) for a in command), **summarize(rows, name)}


def _quote(arg: str) -> str:
    return f'"{arg}"' if " " in arg else arg


#: report kinds that are contracts (ours or the libc's), not alarms of Eva
_CONTRACT = re.compile(r"^(postcondition|precondition|assigns clause|from clause|termination clause|"
                       r"user assertion|behavior|complete behaviors|disjoint behaviors)")


def summarize(rows: list[dict], name: str) -> dict:
    """Alarms and the generated functions' contracts from Frama-C's report rows."""
    ours = re.compile(rf"^{re.escape(name)}_(control|params_update|init|step)$")
    alarms, ensures, requires = [], {}, {}
    for row in rows:
        kind, status, function = row["property kind"], row["status"], row["function"]
        if row["file"].endswith("_eva.c") and kind.startswith("precondition of ") \
                and not ours.match(kind[len("precondition of "):]):
            continue    # the harness's own calls of Frama_C_*_interval
        callee = kind[len("precondition of "):] if kind.startswith("precondition of ") else None
        if (kind == "postcondition" and ours.match(function)) or (callee and ours.match(callee)):
            if "dead" not in status.lower():   # a function or call site this run does not reach
                table = ensures.setdefault(function, {}) if callee is None else requires.setdefault(callee, {})
                label = row["property"].split(":", 1)[0]
                # one row per call site: the worst of them
                table[label] = max(table.get(label, "valid"), _status(status), key=_RANK.index)
        elif status not in PROVEN and (not _CONTRACT.match(kind) or kind.startswith("precondition of ")):
            short = function[len(name) + 1:] if function.startswith(name + "_") else function
            alarms.append({"line": int(row["line"]), "function": function, "kind": kind,
                           "property": row["property"], "status": _status(status),
                           "guard": STEP_GUARDS.get(short.replace("synth__", ""), "")})
    alarms.sort(key=lambda a: (a["line"], a["kind"], a["property"]))
    by_kind: dict[str, int] = {}
    for a in alarms:
        by_kind[a["kind"]] = by_kind.get(a["kind"], 0) + 1
    return {"alarms": alarms, "alarms_by_kind": dict(sorted(by_kind.items())),
            "ensures": {f: dict(sorted(v.items())) for f, v in sorted(ensures.items())},
            "requires": {f: dict(sorted(v.items())) for f, v in sorted(requires.items())}}


_RANK = ["valid", "unknown", "invalid"]


def _status(status: str) -> str:
    return {"Valid": "valid", "Unknown": "unknown", "Invalid": "invalid"}.get(status, status.lower())


def alarm_sites(entry: dict, files: Mapping[str, str], model) -> str:
    """Where a run's alarms are in the generated C and which of the model's names their statements
    use, with their lines in the model file: "; at est_model line 631 (V_A: definitions.V_A, line
    42) ..." (empty where the C is not among `files`)."""
    source = next((text for path, text in files.items() if path.endswith(".c")), "")
    lines = source.splitlines()
    names = {}
    for section, items in (("definitions", model.definitions), ("states", model.states),
                           ("parameters", model.parameters)):
        for item in items:
            names[item.name] = f"{section}.{item.name}"
    out = []
    for line in sorted({a["line"] for a in entry["alarms"]})[:4]:
        if not 0 < line <= len(lines):
            continue
        used = [n for n in dict.fromkeys(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", lines[line - 1])) if n in names]
        cited = ", ".join(f"{n}: {names[n]}, line {model.where(names[n])['line']}" for n in used[:4])
        out.append(f"line {line}{f' ({cited})' if cited else ''}")
    return "; at C " + "; ".join(out) if out else ""


def proven(entry: dict) -> bool:
    """No alarm, and every contract of the run valid."""
    statuses = [s for f in entry["ensures"].values() for s in f.values()]
    statuses += [s for f in entry["requires"].values() for s in f.values()]
    return not entry["alarms"] and all(s == "valid" for s in statuses)
