"""A build is a function of the repository's files: not of the CPU, libm, BLAS or their last bits.

The committed generated/hydraulic_cylinder is what `synth examples/hydraulic_cylinder.yaml`
makes (test_build.py); here the same build runs in fresh processes under other numeric
configurations -- NumPy's SIMD kernels limited to AVX2 and to the SSE baseline, OpenBLAS with
one thread and with another kernel family, and (with the first) every machine-dependent kernel's
result moved by a few ulps (tests/numeric_noise.py) -- and must write the same bytes.  The numbers that
reach the files are exact or computed in mpmath (gains from decimal poles in rational
arithmetic, the sampled error loop, the zero dynamics' equilibria), or recorded (the design).
"""
from __future__ import annotations

import os
import subprocess
import sys
from fractions import Fraction

import numpy as np
import pytest

from synth.design.record import DesignError, read_record_text, record_text
from synth.sim.sampled_loop import MARGINAL_BAND, LoopCase
from synth.symbolic.gains import coefficients_from_poles, hurwitz, sampled_loop_stable

from helpers import CYLINDER, ROOT

GOLDEN = ROOT / "generated" / "hydraulic_cylinder"


def _cpu_features() -> set[str]:
    """NumPy's dispatched SIMD features this machine has."""
    from numpy._core._multiarray_umath import __cpu_features__
    return {name for name, present in __cpu_features__.items() if present}


def _configurations() -> list[tuple[str, dict[str, str], list[str]]]:
    have = _cpu_features()
    wide = [f for f in ("X86_V4", "AVX512_ICL", "AVX512_SPR", "AVX512F", "AVX512_SKX") if f in have]
    narrow = wide + [f for f in ("X86_V3", "AVX2", "FMA3") if f in have]
    # two fresh processes (each a whole build of the reference): the ulp noise rides on the AVX2
    # configuration; the default kernels are those test_build.py's build ran on
    return [
        ("AVX2 kernels, one BLAS thread, every machine-dependent kernel moved by a few ulps",
         {"NPY_DISABLE_CPU_FEATURES": " ".join(wide), "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"},
         ["noise"]),
        ("SSE baseline, Sandy Bridge BLAS kernels, two threads",
         {"NPY_DISABLE_CPU_FEATURES": " ".join(narrow), "OPENBLAS_CORETYPE": "Sandybridge",
          "OPENBLAS_NUM_THREADS": "2"}, []),
    ]


def test_the_reference_build_is_the_same_bytes_under_other_numeric_kernels(tmp_path):
    runs = []
    for k, (label, env, how) in enumerate(_configurations()):
        out = tmp_path / f"out{k}"
        if how == ["noise"]:
            argv = [sys.executable, str(ROOT / "tests" / "numeric_noise.py"), "7", str(CYLINDER), "-o", str(out)]
        else:
            argv = [sys.executable, "-c", "import sys; from synth.cli import main; sys.exit(main(sys.argv[1:]))",
                    str(CYLINDER), "-o", str(out)]
        proc = subprocess.Popen(argv, cwd=ROOT, env={**os.environ, **env}, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        runs.append((label, out, proc))
    for label, out, proc in runs:
        _, err = proc.communicate(timeout=600)
        assert proc.returncode == 0, (label, err[-2000:])
        made = sorted(p.name for p in out.iterdir())
        assert made == sorted(p.name for p in GOLDEN.iterdir() if p.is_file()), label
        for name in made:
            assert (out / name).read_bytes() == (GOLDEN / name).read_bytes(), f"{label}: {name} differs"


DIGESTS = r"""
import hashlib, json, sys
sys.path.insert(0, sys.argv[2])
if sys.argv[1] != "clean":
    import numeric_noise
    numeric_noise.install(int(sys.argv[1]))
import synth
from helpers import LAW_MODELS
from synth.design.shipped import shipped_law
out = {}
for path in LAW_MODELS:
    law = shipped_law(synth.load_model(path)).law
    for real in ("double", "float"):
        for rel, text in synth.build_files(law, real).items():
            out[f"{path}:{real}:{rel}"] = hashlib.sha256(text.encode()).hexdigest()
print(json.dumps(out))
"""


def test_every_model_builds_the_same_bytes_when_the_kernels_move_by_a_few_ulps():
    """The zoo and the published plants, double and float32: every file the same with the noise."""
    import json
    runs = [subprocess.Popen([sys.executable, "-c", DIGESTS, seed, str(ROOT / "tests")], cwd=ROOT,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for seed in ("clean", "11")]
    (clean, err0), (noisy, err1) = (p.communicate(timeout=600) for p in runs)
    assert runs[0].returncode == 0 and runs[1].returncode == 0, (err0[-2000:], err1[-2000:])
    clean, noisy = json.loads(clean), json.loads(noisy)
    assert len(clean) > 300 and clean.keys() == noisy.keys()
    assert [k for k in clean if clean[k] != noisy[k]] == []


def test_gains_are_the_exact_product_of_the_decimal_poles():
    """107 (80.1^2 + 80^2) = 1371313.07: the double nearest it, printed as written; the products of
    the floats would give 1371313.0699999998."""
    c = coefficients_from_poles([-107, "-80.1+80j", "-80.1-80j"])
    assert c == (1371313.07, 29957.41, 267.2) and repr(c[0]) == "1371313.07"
    exact = Fraction("107") * (Fraction("80.1") ** 2 + 80 ** 2)
    assert c[0] == float(exact)
    rng = np.random.default_rng(3)
    for _ in range(200):            # random decimal poles: each coefficient the double nearest the exact one
        reals = [Fraction(int(v), 100) for v in rng.integers(1, 100000, rng.integers(0, 3))]
        pairs = [(Fraction(int(a), 10), Fraction(int(b), 10)) for a, b in rng.integers(1, 10000, (rng.integers(0, 3), 2))]
        if not reals and not pairs:
            continue
        poles = [complex(-float(r)) for r in reals]
        for a, b in pairs:
            poles += [complex(-float(a), float(b)), complex(-float(a), -float(b))]
        poly = [Fraction(1)]
        for r in reals:
            poly = [(poly[i - 1] if i else 0) + (r * poly[i] if i < len(poly) else 0) for i in range(len(poly) + 1)]
        for a, b in pairs:
            q = [a * a + b * b, 2 * a, Fraction(1)]
            poly = [sum(q[j] * poly[i - j] for j in range(3) if 0 <= i - j < len(poly)) for i in range(len(poly) + 2)]
        assert coefficients_from_poles(poles) == tuple(float(v) for v in poly[:-1])


def test_stability_is_decided_exactly():
    assert hurwitz([Fraction(6), Fraction(5), Fraction(1)])                   # (s + 2)(s + 3)
    assert not hurwitz([Fraction(0), Fraction(1), Fraction(1)])               # a root at 0
    assert not hurwitz([Fraction(1), Fraction(0), Fraction(1)])               # +-j
    assert not hurwitz([Fraction(-6), Fraction(1), Fraction(1)])              # 2 and -3
    # the double integrator under sampled feedback: stable for T c1 < 2 (c0 T^2 small)
    assert sampled_loop_stable((6.0, 5.0), 0.1) and not sampled_loop_stable((6.0, 5.0), 0.45)


def test_a_rho_within_the_band_of_its_limit_is_marginal_never_flipped():
    limit = MARGINAL_GROWTH_LIMIT = 10.0 ** (1 / 2500)
    band = MARGINAL_BAND["moving"]

    def case(rho):
        return LoopCase("p", {}, {"s": rho}, {"s": MARGINAL_GROWTH_LIMIT}, {"s": band})
    assert case(0.95).verdict == "stable" and case(1.2).verdict == "unstable"
    assert case(limit).verdict == "marginal"
    assert case(limit * (1 + 0.5 * band)).verdict == "marginal" and case(limit * (1 - 0.5 * band)).verdict == "marginal"
    # noise of 1e-12 at either edge of the band moves a verdict to marginal, never across it
    for edge in (limit * (1 - band), limit * (1 + band)):
        verdicts = {case(edge * (1 + e)).verdict for e in (-1e-12, 1e-12)}
        assert "marginal" in verdicts and verdicts != {"stable", "unstable"}


def test_a_design_file_reads_back_as_written_and_its_errors_are_located():
    text = (ROOT / "examples" / "hydraulic_cylinder.design.yaml").read_text()
    record = read_record_text(text, "d.design.yaml")
    assert record_text(record) == text          # the file is what synth design writes for it
    poles = text.split("\npoles:\n", 1)[1].splitlines()[0] + "\n"    # '  y: [-49.3, "-75.6+228j", ...]'
    assert poles.count('+') == 1
    for old, new, key in [
        ("changed: true", "changed: maybe", "changed"),
        (poles, poles.replace("+", "+9x"), "poles.y.1"),
        ("sample_time: 0.004", "sample_time: -1", "sample_time"),
        ("    verdict: stable\n", "    verdict: fine\n", "plants.0.verdict"),
        ("design_of:", "extra: 1\ndesign_of:", "extra"),
        ("model_digest:", "model_hash:", "model_hash"),
    ]:
        assert old in text, old
        with pytest.raises(DesignError) as info:
            read_record_text(text.replace(old, new, 1), "d.design.yaml")
        message = str(info.value)
        assert message.startswith("d.design.yaml:") and f": {key}: " in message, message
        mutated = text.replace(old, new, 1)
        first = new.strip().splitlines()[0]
        expected = next(i for i, ln in enumerate(mutated.splitlines(), 1) if first in ln)
        assert int(message.split(":")[1]) == expected, message


def test_the_cli_refuses_a_malformed_design_file_with_one_located_line(tmp_path, capsys):
    from synth.cli import main
    model = tmp_path / "cyl.yaml"
    model.write_text(CYLINDER.read_text())
    design = tmp_path / "cyl.design.yaml"
    text = (ROOT / "examples" / "hydraulic_cylinder.design.yaml").read_text()
    poles = text.split("\npoles:\n", 1)[1].splitlines()[0]
    design.write_text(text.replace("\npoles:\n" + poles, "\npoles:\n" + poles.replace("]", ", -5]")))
    for argv in ([str(model), "-o", str(tmp_path / "out")], ["simulate", str(model), "--scenario", "bell"],
                 ["analyze", str(model)]):
        assert main(argv) == 1
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith(f"{design}:") and ": poles.y: 4 poles for 'y', the model gives 3" \
            in err, err
    assert not (tmp_path / "out").exists()
