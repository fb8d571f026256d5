"""The front end keeps its promises on every cause the fuzzer found (issue 8), one test each.

Each model runs through `synth analyze --json` and `synth build` in process
(tests/fuzzing.py's `check_case`, 20 s limit): the outcome must be exit 0 with
strict JSON and C that compiles, or exit 1 with one located line; never exit
2, a hang or a stray file.  Where the right answer is a refusal the test names
the message; where it is a build, it says so.
"""
from __future__ import annotations

import ctypes
import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import fuzzing
from helpers import CYLINDER, MODELS
from synth.cli import main

BASE = """name: m
states: {x1: {}, x2: {}}
inputs: {U: {min: -1, max: 1}}
outputs: {y: x1}
parameters: {a: 2.0}
definitions:
  g: x1
dynamics:
  x1: x2
  x2: DYN
controller: {poles: {y: [-2, -3]}}
"""


def model(dyn="-a*x1 + U", defs="g: x1", name="m", params="a: 2.0", poles="[-2, -3]", limits="{min: -1, max: 1}"):
    return (BASE.replace("DYN", dyn).replace("g: x1", defs).replace("name: m", "name: " + name)
            .replace("a: 2.0", params).replace("[-2, -3]", poles).replace("{min: -1, max: 1}", limits))


def pieces(k: int) -> str:
    return ", ".join(f"(x1*{i}, U >= {i / k:.3f})" for i in range(k))


#: case -> (model text, None for "builds", or a fragment of the one-line refusal)
CAUSES = {
    # 1. exit 0 with C that did not compile
    "switched_definition_in_drift": ((MODELS / "switched_definition.yaml").read_text(), None),
    "math_h_macro_FP_NAN": (model(params="FP_NAN: 2.0", dyn="-FP_NAN*x1 + U"), None),
    "math_h_macro_HUGE_VALF": (model(params="HUGE_VALF: 2.0", dyn="-HUGE_VALF*x1 + U"), None),
    "posix_M_PI": (model(name="plant", params="M_PI: 2.0", dyn="-M_PI*x1 + U"), None),
    "errno": (model(params="errno: 2.0", dyn="-errno*x1 + U"), None),
    "cpp_keyword_class": (model(params="class_: 1.0, new: 2.0", dyn="-new*x1 + U"), None),
    "header_macro_NX": (model(params="M_NX: 2.0", dyn="-M_NX*x1 + U"), "collides with the C names generated"),
    "header_macro_MAX_U": (model(params="M_MAX_U: 2.0", dyn="-M_MAX_U*x1 + U"), "names must not begin with 'M_'"),
    "generated_solve": (model(params="m_solve: 2.0", dyn="-m_solve*x1 + U"), "names must not begin with 'm_'"),
    "generated_real_t": (model(params="m_real_t: 2.0", dyn="-m_real_t*x1 + U"), "collides with the C names"),
    # 2. exponential time and memory
    "piecewise_16_input_conditions": (model(dyn=f"Piecewise({pieces(16)}, (x1, True)) + U"), None),
    "piecewise_40_input_conditions": (model(dyn=f"Piecewise({pieces(40)}, (x1, True)) + U"), None),
    "min_of_10_with_inputs": (model(dyn="Min(U, x1, x2, 2*U, U - 1, x1 + U, 3*U, x2 - U, 0, U + 2)"),
                              "input-switched branches"),
    "max_of_10_affine": (model(dyn="Max(U + x1, U + x2, U - 1, U + 2, U, U + 3*x1, U - x2, U + 4, U - 5, U + 0.5)"),
                         None),
    "tower_of_powers": (model(dyn="U + ((9**999)**999)**999"), "beyond double precision"),
    "3000_chained_definitions": (model(defs="\n".join(f"  d{i}: d{i + 1} + 1" for i in range(3000)).lstrip()
                                       + "\n  d3000: 1", dyn="U + d0"), "more than 1000 definitions"),
    # 3. internal errors on bad files
    "non_utf8": (model().encode("utf-8").replace(b"a: 2.0", b"a: 2.0 \xff\xfe"), "UTF-8"),
    "merge_key": (model(params="<<: {a: 1}"), "merge keys"),
    "python_tag_on_key": (model(params="!!python/name:os.system a: 1.0"), "is not allowed"),
    "bool_maybe": (model(params="a: !!bool maybe"), "not a valid !!bool"),
    "int_abc": (model(params="a: !!int abc"), "invalid value 'abc'"),
    "int_empty": (model(params="a: !!int ''"), "not a valid !!int"),
    "invalid_date_key": (model(params="2001-02-30: 1.0"), "is not allowed"),
    "integer_309_digits": (model(params="a: " + "1" * 309), None),
    "integer_4400_digits": (model(params="a: " + "1" * 4400), "invalid value"),
    "yaml_nested_1500": ("a: " + "[" * 1500 + "]" * 1500 + "\n", "nested more than 64 levels"),
    "minus_19000": (model(dyn="U + " + "-" * 19000 + "x1"), "longer than 10000 characters"),
    "power_chain_4000": (model(dyn="U + x1" + "**x1" * 4000), "longer than 10000 characters"),
    "not_4000": (model(dyn="U + " + "not " * 4000 + "x1"), "longer than 10000 characters"),
    "power_chain_deep": (model(dyn="U + x1" + "**x1" * 1500), "nested more than 100 levels"),
    # 4. internal errors on valid-looking models
    "abs_of_input_and_state": (model(dyn="Abs(U + x1)"), None),
    "state_to_a_state_power": (model(dyn="x2**x1 + U"), None),
    "log_in_a_condition": (model(dyn="Piecewise((U, log(x1) >= 0), (0, True))"), None),
    "huge_coefficient": (model(dyn="U + 10**400*x1"), "beyond double precision"),
    "pole_of_320_digits": (model(poles="[-" + "1" * 320 + ", -2]"), "beyond double precision"),
    "poles_minus_1e200": (model(poles="[-1.0e+200, -1.0e+200]"), "coefficients overflow"),
    "complex_disturbance_signal": (model(dyn="-a*x1 + U + F_d", params="a: 2.0").replace(
        "outputs:", "disturbances: {F_d: {}}\noutputs:") + """scenarios:
  s: {duration: 1, sample_time: 0.01, reference: {y: "0"}, initial_state: {x1: 0, x2: 0},
      disturbance: {F_d: "(t - 0.5)**0.5"}}
""", "not real and finite at t = 0 s"),
    "sample_time_1e308": (model().replace("controller: {poles: {y: [-2, -3]}}",
                                          "controller: {poles: {y: [-2, -3]}, sample_time: 1e308}"),
                          "too long to check the sampled loop"),
    "condition_as_potential": ((MODELS / "published" / "cartpole.yaml").read_text().replace(
        "potential: ", "potential: g > ", 1), "expected a numeric expression, not a condition"),
    # 6. messages without a line
    "min_not_below_max": (model(limits="{min: 1, max: -1}"), "min (1) must be below max (-1)"),
    "control_character": (model(dyn="-a*x1 + U\x07"), "is not allowed in YAML"),
    "gain_name_clash": (model(params="a: 2.0, c0_y: 1.0", dyn="-c0_y*x1 + U"), "gain name 'c0_y' is taken"),
    # 7. found by the fuzzer after the measurements arrived (issue 10): a condition as a number
    "condition_as_argument": (model(dyn="-a*x1 + sin(True)*U"), "sin() takes numeric arguments, not a condition"),
    "condition_in_arithmetic": (model(dyn="-a*x1 + (x1 > 0)*U"), "'*' takes numbers, not a condition"),
    "condition_negated": (model(dyn="-(x1 > 0) + U"), "a sign takes a number, not a condition"),
}


@pytest.mark.parametrize("case", sorted(CAUSES))
def test_cause_is_handled(case, tmp_path):
    text, fragment = CAUSES[case]
    data = text if isinstance(text, bytes) else text.encode("utf-8")
    outcomes = fuzzing.check_case(data, tmp_path, seconds=20)
    kinds = [o.kind for o in outcomes]
    assert set(kinds) <= {"ok", "error"}, outcomes
    if fragment is None:
        assert kinds[-1] == "ok", outcomes      # the build went through and its C compiled
    else:
        assert "error" in kinds and all(fragment in o.detail or o.kind == "ok" for o in outcomes), outcomes


def test_float32_parameter_beyond_float_is_located(tmp_path):
    data = model(params="a: 1.0e+39").encode()
    outcomes = fuzzing.check_case(data, tmp_path, float32=True)
    assert [o.kind for o in outcomes] == ["ok", "error"], outcomes
    assert "outside the range of float" in outcomes[1].detail


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


# 5. the output directory

def test_output_naming_a_file_or_a_path_under_a_file(capsys, tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("keep me")
    for target in (afile, afile / "sub"):
        code, out, err = run(capsys, str(CYLINDER), "-o", str(target))
        assert code == 1 and out == "" and err.count("\n") == 1, err
        assert err.startswith(f"{CYLINDER}:1: output: "), err
    assert afile.read_text() == "keep me"


def test_output_not_writable(capsys, tmp_path, monkeypatch):
    """An OSError while writing (a read-only or full disk) is a located error, and nothing is left."""
    import synth.build
    original = synth.build.Path.write_text

    def refuse(self, *args, **kwargs):
        # only the output's disk is full: the build's own scratch files (the sampled loop's C,
        # compiled in a temporary directory unless an earlier test left it compiled) still write
        if tmp_path in self.parents:
            raise PermissionError(13, "Permission denied", str(self))
        return original(self, *args, **kwargs)
    monkeypatch.setattr(synth.build.Path, "write_text", refuse)
    # any model writes the same way; the pendulum's build takes a second where the reference's takes ten
    code, _, err = run(capsys, str(MODELS / "pendulum.yaml"), "-o", str(tmp_path / "out"), "--no-compile-check")
    assert code == 1 and "output: cannot write the output directory" in err and "Permission denied" in err
    assert list(tmp_path.iterdir()) == []


def test_failed_build_leaves_the_old_files(capsys, tmp_path, monkeypatch):
    """Writes are all-or-nothing: a failure half-way keeps the old .c and .h together, no temporaries."""
    import synth.build
    out = tmp_path / "hc"
    # the old files: another model's (first_order builds in a second, the reference in ten)
    assert run(capsys, str(MODELS / "first_order.yaml"), "-o", str(out))[0] == 0
    (out / "sim").mkdir()
    (out / "sim" / "bell.csv").write_text("t\n0\n")
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    real_write = Path.write_text
    calls = []

    def fail_second(self, *args, **kwargs):
        calls.append(self)
        if len(calls) == 2:
            raise OSError(28, "No space left on device", str(self))
        return real_write(self, *args, **kwargs)
    monkeypatch.setattr(synth.build.Path, "write_text", fail_second)
    code, _, err = run(capsys, str(MODELS / "pendulum.yaml"), "-o", str(out), "--no-compile-check")
    assert code == 1 and "No space left on device" in err
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hc"]
    monkeypatch.undo()
    # a successful rebuild replaces the files and keeps the simulation results
    assert run(capsys, str(MODELS / "pendulum.yaml"), "-o", str(out))[0] == 0
    assert (out / "pendulum.c").exists() and not (out / "first_order.c").exists()
    assert (out / "sim" / "bell.csv").read_text() == "t\n0\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hc"]


def test_directory_with_foreign_files_is_refused(capsys, tmp_path):
    out = tmp_path / "firmware"
    out.mkdir()
    (out / "main.c").write_text("int main(void) { return 0; }\n")
    code, _, err = run(capsys, str(CYLINDER), "-o", str(out))
    assert code == 1 and "holds files synth did not write (main.c)" in err
    assert sorted(p.name for p in out.iterdir()) == ["main.c"]


# the build proves its C

def test_c_the_compiler_rejects_is_an_internal_error(capsys, tmp_path, monkeypatch):
    from dataclasses import replace
    import synth.build
    from synth.emit.registry import BACKENDS

    def broken(law, options):
        files = BACKENDS[0].emit(law, options)
        return {k: (v + "\nint broken(void) { return undeclared; }\n" if k.endswith(".c") else v)
                for k, v in files.items()}
    assert BACKENDS[0].name == "c"
    monkeypatch.setattr(synth.build, "BACKENDS", (replace(BACKENDS[0], emit=broken),) + BACKENDS[1:])
    code, out, err = run(capsys, str(CYLINDER), "-o", str(tmp_path / "out"))
    assert code == 2 and "does not compile" in err and out == ""
    assert not (tmp_path / "out").exists()


def test_missing_compiler_is_a_located_error(capsys, tmp_path, monkeypatch):
    # a model with a sample time and declared uncertainty (its build verifies the sampled loop), smaller
    # than the cylinder: the error and the way past it are the same, the suite's seconds are not
    path = MODELS / "uncertain_double_integrator.yaml"
    monkeypatch.setenv("CC", "no-such-compiler-synth")
    code, _, err = run(capsys, str(path), "-o", str(tmp_path / "out"))
    assert code == 1 and err.startswith(f"{path}:1: output: no C compiler") and "--no-compile-check" in err
    assert not (tmp_path / "out").exists()
    code, _, _ = run(capsys, str(path), "-o", str(tmp_path / "out"), "--no-compile-check")
    assert code == 0 and (tmp_path / "out" / "uncertain_double_integrator.c").exists()


# 7. generated C outside the stated promises

def test_float32_limits_are_rounded_inward(capsys, tmp_path):
    path = tmp_path / "m.yaml"
    path.write_text(model(limits="{min: -0.3, max: 0.1}"))
    assert run(capsys, str(path), "-o", str(tmp_path / "out"), "--float32")[0] == 0
    header = (tmp_path / "out" / "m.h").read_text()
    lo = np.float32(header.split("#define M_MIN_U (")[1].split("f)")[0])
    hi = np.float32(header.split("#define M_MAX_U (")[1].split("f)")[0])
    assert float(lo) >= -0.3 and float(hi) <= 0.1
    assert float(np.nextafter(lo, np.float32(-1))) < -0.3 and float(np.nextafter(hi, np.float32(1))) > 0.1


TRAP_MAIN = r"""
#define _GNU_SOURCE
#include <fenv.h>
#include <stdio.h>
#include "hydraulic_cylinder.h"
int main(void)
{
    /* the issue's point: x3 = p0, x4 = pt makes the input gain zero on the U >= 0 branch */
    static const double cases[][4] = {{0.25, 0.0, 8.0e6, 1.0e5}, {0.25, 0.0, 1.0e5, 8.0e6},
                                      {-0.0002 / 0.0031172, 0.0, 4.0e6, 4.0e6}, {0.25, 0.0, 0.0, 0.0}};
    const double ref[4] = {0.25, 0.0, 0.0, 0.0};
    const double dist[2] = {0.0, 0.0};
    hydraulic_cylinder_params_t p = hydraulic_cylinder_params_default;
    unsigned k;
    feenableexcept(FE_DIVBYZERO | FE_INVALID);
    for (k = 0; k < sizeof cases / sizeof cases[0]; ++k) {
        double u[1];
        int status = hydraulic_cylinder_control(&p, cases[k], ref, dist, u);
        printf("%d %.17g\n", status, u[0]);
    }
    p.m_ta = 0.0;   /* a parameter of zero at run time: a divisor, tested when derived[] is updated */
    printf("%d update\n", hydraulic_cylinder_params_update(&p));
    {
        double u[1];
        int status = hydraulic_cylinder_control(&p, cases[0], ref, dist, u);
        printf("%d %.17g\n", status, u[0]);
    }
    return 0;
}
"""


def test_no_floating_point_trap_where_divisors_vanish(tmp_path):
    """With FE_DIVBYZERO and FE_INVALID trapping (glibc), the cylinder's C at the points where
    its divisors vanish returns the fallback with a status, and never raises SIGFPE."""
    src = Path("generated/hydraulic_cylinder")
    (tmp_path / "main.c").write_text(TRAP_MAIN)
    exe = tmp_path / "trap"
    subprocess.run(["gcc", "-std=c99", "-O0", "-I", str(src), str(tmp_path / "main.c"),
                    str(src / "hydraulic_cylinder.c"), "-o", str(exe), "-lm"], check=True)
    proc = subprocess.run([str(exe)], capture_output=True, text=True)
    assert proc.returncode == 0, f"trapped (signal {-proc.returncode})"
    lines = proc.stdout.split("\n")
    assert "32 update" in lines          # params_update reports the zero divisor (STATUS_DOMAIN)
    rows = [line.split() for line in lines if line and not line.endswith("update")]
    assert len(rows) == 5
    for status, u in rows:
        assert -1.0 <= float(u) <= 1.0
    domain = 32   # STATUS_DOMAIN: V_A = 0 and m_ta = 0 are zero divisors, tested and reported
    assert int(rows[2][0]) & domain and int(rows[4][0]) & domain, rows


def test_analyze_prints_each_warning_on_stderr_with_its_file(capsys):
    """The report on stdout holds the warning; standard error carries it as `FILE: warning: ...`, as
    every warning of synth does (the documentation's promise, docs/guides/command-line.md)."""
    path = "tests/models/published/pvtol.yaml"
    assert main(["analyze", path, "--no-robustness"]) == 0
    out, err = capsys.readouterr()
    assert "zero dynamics (theta, thetad) are unstable" in out
    lines = err.strip().splitlines()
    assert lines and all(line.startswith(f"{path}: warning: ") for line in lines), err
    assert any("zero dynamics (theta, thetad) are unstable" in line for line in lines)
