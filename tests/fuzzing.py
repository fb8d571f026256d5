"""Mutation fuzzer over model files, with the CLI's promises as its assertions.

Seeds are the project's model files (example, zoo, published, bad models);
each case applies a few mutations (text, YAML structure, expressions, numbers,
bytes) and runs `synth analyze --json` and `synth build` on the result, in
process, with a time limit.  The promises checked for every run:

- exit 0, 1 or 2 only, and never 2 (an internal error is a bug);
- exit 1: nothing on stdout, exactly one line on stderr, `FILE:LINE: key: message`;
- exit 0 for analyze: one JSON object (strict JSON: no NaN) on stdout;
- exit 0 for build: every file written, the C compiles with the strict flags,
  no stray temporary files;
- no run takes longer than the time limit (a hang).

`make fuzz` (fuzz/run.py) runs this for a given time and prints the outcome
table; tests/test_fuzz.py runs a short seeded set in `make test`.
"""
from __future__ import annotations

import contextlib
import functools
import io
import json
import math
import os
import random
import re
import shutil
import signal
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
STRICT = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-Wshadow", "-Wconversion",
          "-Wcast-qual", "-Wstrict-prototypes", "-Wmissing-prototypes"]
LOCATED = re.compile(r"^(?P<file>[^\n]+?):(?P<line>\d+): (?P<key>[^\n]+?): (?P<msg>.+)$")


def seeds() -> list[tuple[str, bytes]]:
    """The model files; the example as it builds (its recorded poles in place of its own: a case is
    written elsewhere, without the design file, whose digest a mutated copy would not match)."""
    from helpers import shipped_cylinder_text
    files = sorted((ROOT / "tests" / "models").glob("*.yaml"))
    files += sorted((ROOT / "tests" / "models" / "published").glob("*.yaml"))
    files += sorted((ROOT / "tests" / "models" / "bad").glob("*.yaml"))
    files += sorted(f for f in (ROOT / "tests" / "models" / "field").glob("*.yaml") if ".design." not in f.name)
    files += [ROOT / "tests" / "records" / "emps" / "emps.yaml"]      # a machine's model, as identify takes it
    return [("hydraulic_cylinder", shipped_cylinder_text().encode())] + [(f.stem, f.read_bytes()) for f in files]


NAMES = ["U", "u", "x1", "x2", "x3", "F_d", "y", "p0", "a1", "t", "pi", "E", "I", "int", "main", "exp", "FP_NAN",
         "HUGE_VALF", "M_PI", "INFINITY", "NAN", "errno", "sum", "status", "x", "ref", "dist", "p",
         "hydraulic_cylinder_solve", "hydraulic_cylinder_real_t", "HYDRAULIC_CYLINDER_NX", "m_NX", "m_MAX_U",
         "synth__x", "c0_y", "y__ref0", "u__", "__import__", "True", "None", "lambda", "T_s", "q_x2", "r_s",
         "sigma0_x1", "wr_y", "overlap_U", "meas", "filter", "hydraulic_cylinder_step", "s", "F", "step_poles",
         "c0_y_step", "poles", "schedule", "over", "c0_y_step0", "at", "min", "max"]
EXPRESSIONS = ["0", "-0.0", "1e308", "1e-320", "1e309", "nan", "inf", "1e39", "10**400", "9**9**9",
               "((9**999)**999)**999", "x1**x1", "sqrt(-1)", "log(0)", "1/0", "0/0", "atan2(0, 0)", "U**2",
               "Abs(U + x1)", "sign(U)*U", "x2**x1", "Piecewise((U, log(x1) >= 0), (0, True))",
               "Piecewise((U, U >= 0), (-U, True))", "Max(U, x1, 0, -U, 2*U, U - 1)", "Min(U, -U)",
               "U + 10**400*x1", "exp(1000)*U", "U/(x1 - x1)", "(x1 > 0) + 1", "U if x1 else 0",
               "not x1", "x1 == U", "x1.real", "open('f')", "__import__('os')", "lambda: 1", "[U]",
               "1" * 320, "1" * 4400, "(" * 300 + "x1" + ")" * 300, "U + " + "-" * 2000 + "x1",
               "x1" + "**x1" * 400, "not " * 400 + "x1", "U*" * 500 + "1",
               "sin(" * 10 + "x1" + ")" * 10, "sin(" * 12 + "2*x2 + x1" + ")" * 12]
#: units people write, right and wrong: scales, offsets, unknown and malformed ones
UNITS = ["m", "mm", "bar", "Pa", "kPa", "N s/m", "l/min", "cm^3", "kg", "kilogramz", "degC", "K", "-", "1", "rad",
         "m^3/(s sqrt(Pa))", "m/s^2", "Ohm", "ohm", "1/s", "s^-1", "m**", "(m", "sqrt(", "%", "percent", "N*m",
         "kg m^2", "m^1000", "1e9 m", "", "m/(s*s)", "\u00b5m", "inch", "psi", "degree", "rpm"]
YAML_BITS = ["!!python/object/apply:os.system ['true']", "!!bool maybe", "!!int abc", "!!int ''",
             "&a [1, 2]", "*a", "<<: {a: 1}", "? [1, 2]\n: 3", "2001-02-30", "{", "[", "'", '"', "- -",
             "\t", "\x00", "\x1b[31m", "\u00e9", "\ufeff", "%YAML 1.1", "---", "...", "@", "`", "|", ">",
             "{{{{{{{{{{{{{{{{{{{{" * 80, "[" * 1600 + "]" * 1600,
             '"\\ud835\\udc31"', '"x\\udfff"', '"\\U0001d431"']
NUMBERS = ["0", "-1", "1e-300", "1e300", "1e309", "-1e309", "nan", ".nan", ".inf", "-.inf", "1" * 320, "1" * 4400,
           "0x10", "1_000", "true", "null", "~", "[]", "{}", "''", "-1.0e+200", "1.0e+39", "3.4028236e38"]


def _mutate_text(rng: random.Random, text: str) -> str:
    lines = text.split("\n")
    choice = rng.randrange(14)
    if choice == 0 and lines:                        # delete a line
        del lines[rng.randrange(len(lines))]
    elif choice == 1 and lines:                      # duplicate a line
        k = rng.randrange(len(lines))
        lines.insert(k, lines[k])
    elif choice == 2 and len(lines) > 1:             # swap two lines
        a, b = rng.randrange(len(lines)), rng.randrange(len(lines))
        lines[a], lines[b] = lines[b], lines[a]
    elif choice == 3 and lines:                      # change indentation
        k = rng.randrange(len(lines))
        lines[k] = " " * rng.choice([0, 1, 2, 3, 4, 6]) + lines[k].lstrip()
    elif choice == 4:                                # replace an expression value
        cands = [k for k, ln in enumerate(lines) if re.match(r"^\s+\w+: ", ln)]
        if cands:
            k = rng.choice(cands)
            head = lines[k].split(":", 1)[0]
            lines[k] = f"{head}: \"{rng.choice(EXPRESSIONS)}\""
    elif choice == 5:                                # replace a number
        nums = [(k, m) for k, ln in enumerate(lines) for m in re.finditer(r"-?\d+(\.\d+)?(e[+-]?\d+)?", ln)]
        if nums:
            k, m = rng.choice(nums)
            lines[k] = lines[k][:m.start()] + rng.choice(NUMBERS) + lines[k][m.end():]
    elif choice == 6:                                # replace a name
        names = [(k, m) for k, ln in enumerate(lines) for m in re.finditer(r"\b[A-Za-z_]\w*\b", ln)]
        if names:
            k, m = rng.choice(names)
            lines[k] = lines[k][:m.start()] + rng.choice(NAMES) + lines[k][m.end():]
    elif choice == 7 and lines:                      # insert YAML oddities
        k = rng.randrange(len(lines))
        pos = rng.randrange(len(lines[k]) + 1)
        lines[k] = lines[k][:pos] + rng.choice(YAML_BITS) + lines[k][pos:]
    elif choice == 8:                                # truncate
        return text[:rng.randrange(len(text) + 1)]
    elif choice == 9:                                # an input-switched piecewise with many pieces
        k = rng.randint(2, 40)
        pieces = ", ".join(f"(x1*{i}, U >= {i / k:.3f})" for i in range(k))
        cands = [j for j, ln in enumerate(lines) if re.match(r"^\s+x\d+: ", ln)]
        if cands:
            j = rng.choice(cands)
            lines[j] = lines[j].split(":", 1)[0] + f": \"Piecewise({pieces}, (x1, True)) + U\""
    elif choice == 12:                               # another unit (a valid one, or not)
        units = [(k, m) for k, ln in enumerate(lines) for m in re.finditer(r"unit: *(\"[^\"]*\"|[^,}]+)", ln)]
        if units:
            k, m = rng.choice(units)
            lines[k] = lines[k][:m.start()] + f"unit: \"{rng.choice(UNITS)}\"" + lines[k][m.end():]
    elif choice == 13:                               # a value written with a unit
        nums = [(k, m) for k, ln in enumerate(lines) for m in re.finditer(r"(value|min|max|noise|resolution): *(-?[\d.]+(e[+-]?\d+)?)", ln)]
        if nums:
            k, m = rng.choice(nums)
            lines[k] = lines[k][:m.start(2)] + f"\"{m.group(2)} {rng.choice(UNITS)}\"" + lines[k][m.end(2):]
    elif choice == 10:                               # a long chain of definitions
        n = rng.choice([50, 500, 3000])
        defs = ["definitions:"] + [f"  d{i}: d{i + 1} + 1" for i in range(n)] + [f"  d{n}: 1"]
        lines = [ln for ln in lines if not ln.startswith("definitions:")] + defs
    else:                                            # random characters
        if text:
            pos = rng.randrange(len(text))
            return text[:pos] + "".join(rng.choice("{}[]:,-'\"!&*#|>%@` \n\t0123456789eE.+-_xU")
                                        for _ in range(rng.randint(1, 6))) + text[pos:]
    return "\n".join(lines)


def mutate(rng: random.Random, seed: bytes) -> bytes:
    """A few mutations of a seed file (sometimes at the byte level)."""
    if rng.random() < 0.05:
        data = bytearray(seed)
        for _ in range(rng.randint(1, 4)):
            if data:
                data[rng.randrange(len(data))] = rng.randrange(256)
        return bytes(data)
    text = seed.decode("utf-8", "replace")
    for _ in range(rng.randint(1, 3)):
        text = _mutate_text(rng, text)
    return text.encode("utf-8", "surrogatepass")


@dataclass
class Outcome:
    command: str
    kind: str         # ok, error, internal, hang, bad-message, bad-json, bad-c, stray-files
    detail: str = ""


class _Timeout(BaseException):
    """Not an Exception: the CLI's last-resort handler must not turn it into an exit 2."""


def _alarm(signum, frame):
    raise _Timeout()


def run_cli(argv: list[str], seconds: int) -> tuple[int | None, str, str]:
    """synth's main() in process with a time limit; (exit code or None on timeout, stdout, stderr)."""
    from synth.cli import main
    out, err = io.StringIO(), io.StringIO()
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(seconds)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(argv)
    except _Timeout:
        code = None
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    return code, out.getvalue(), err.getvalue()


def check_case(data: bytes, workdir: Path, seconds: int = 20, compile_c: bool = True,
               float32: bool = False) -> list[Outcome]:
    """Run analyze --json and build (with --float32 if asked) on one model file; every promise
    broken becomes an Outcome."""
    path = workdir / "case.yaml"
    path.write_bytes(data)
    outcomes = []
    for command in ("analyze", "build"):
        out_dir = workdir / "out"
        argv = ["analyze", str(path), "--json"] if command == "analyze" else [str(path), "-o", str(out_dir)]
        if command == "build" and float32:
            argv.append("--float32")
        code, out, err = run_cli(argv, seconds)
        if code is None:
            outcomes.append(Outcome(command, "hang", f"over {seconds} s"))
            break
        if code == 2:
            outcomes.append(Outcome(command, "internal", err.strip()[:300]))
            continue
        if code == 1:
            lines = err.strip("\n").split("\n")
            located = LOCATED.match(lines[0]) if len(lines) == 1 else None
            if out or not located or not located["file"].startswith(str(path)):
                outcomes.append(Outcome(command, "bad-message", err[:300]))
            else:
                outcomes.append(Outcome(command, "error", located["msg"][:300]))
            continue
        if code != 0:
            outcomes.append(Outcome(command, "internal", f"exit {code}: {err[:200]}"))
            continue
        if command == "analyze":
            try:
                json.loads(out, parse_constant=lambda c: (_ for _ in ()).throw(ValueError(c)))
            except ValueError as exc:
                outcomes.append(Outcome(command, "bad-json", str(exc)[:200]))
                continue
        else:
            stray = [p.name for p in out_dir.parent.iterdir() if p.name.endswith(".tmp") or ".tmp-" in p.name]
            if stray:
                outcomes.append(Outcome(command, "stray-files", ", ".join(stray)))
                continue
            sources = list(out_dir.glob("*.c"))
            if compile_c and sources:
                flags = STRICT + (["-Wdouble-promotion"] if float32 else [])
                proc = subprocess.run(["gcc", *flags, "-c", str(sources[0]), "-o", os.devnull],
                                      capture_output=True, text=True)
                if proc.returncode:
                    outcomes.append(Outcome(command, "bad-c", proc.stderr[:300]))
                    continue
        outcomes.append(Outcome(command, "ok"))
    return outcomes


#: a mutated case hangs when a command takes longer than this many times its unmutated seed (and
#: at least the caller's seconds): the reference plant's analyze simulates and linearizes its
#: declared plants for about 30 s, a pendulum's takes a second
HANG_FACTOR = 3


@functools.lru_cache(maxsize=None)
def seed_seconds(name: str) -> float:
    """Wall time of check_case on the unmutated seed `name` (both commands), measured once."""
    data = dict(seeds())[name]
    workdir = fresh_workdir()
    try:
        start = time.perf_counter()
        check_case(data, workdir, seconds=600)
        return time.perf_counter() - start
    finally:
        shutil.rmtree(workdir, ignore_errors=True)


def hang_seconds(name: str, seconds: int) -> int:
    """The time limit for a case mutated from seed `name`: HANG_FACTOR times the seed's own."""
    return max(seconds, math.ceil(HANG_FACTOR * seed_seconds(name)))


def check_mutated(name: str, case: bytes, workdir: Path, seconds: int, float32: bool = False) -> list[Outcome]:
    """check_case on a case mutated from seed `name`, within `seconds`, and where it takes longer,
    again within `hang_seconds` (HANG_FACTOR times the seed's own time): the seed is measured only
    where a case of it needs more than `seconds`, so that a slow seed (the reference plant's analysis,
    a field plant's verification) is timed only where its cases need it."""
    outcomes = check_case(case, workdir, seconds=seconds, float32=float32)
    if any(o.kind == "hang" for o in outcomes):
        limit = hang_seconds(name, seconds)
        if limit > seconds:
            shutil.rmtree(workdir / "out", ignore_errors=True)
            outcomes = check_case(case, workdir, seconds=limit, float32=float32)
    return outcomes


def fresh_workdir() -> Path:
    return Path(tempfile.mkdtemp(prefix="synth-fuzz-"))
