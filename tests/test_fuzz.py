"""A short seeded run of the model-file mutation fuzzer (tests/fuzzing.py) inside `make test`.

`make fuzz` runs the same mutations for as long as asked (fuzz/run.py); here
a fixed seed keeps CI reproducible.  Every case must keep the CLI's promises:
exit 0 with strict JSON / compilable C, or exit 1 with one located line.
SYNTH_FUZZ_SCALE=N runs N times as many cases.
"""
from __future__ import annotations

import os
import random
import shutil

import pytest

import fuzzing

CASES = 200 * max(int(os.environ.get("SYNTH_FUZZ_SCALE", "1") or 1), 1)


@pytest.mark.parametrize("seed", range(4))
def test_mutated_model_files_keep_the_promises(seed, tmp_path):
    rng = random.Random(1000 + seed)
    corpus = fuzzing.seeds()
    broken = []
    for _ in range(CASES // 4):
        name, data = rng.choice(corpus)
        case = fuzzing.mutate(rng, data)
        outcomes = fuzzing.check_mutated(name, case, tmp_path, 20, float32=rng.random() < 0.3)
        bad = [o for o in outcomes if o.kind not in ("ok", "error")]
        if bad:
            broken.append((name, case[:2000], bad))
        shutil.rmtree(tmp_path / "out", ignore_errors=True)
    assert not broken, broken[:3]
