"""`make fuzz`: the model-file mutation fuzzer (tests/fuzzing.py) for a while, then the outcome table.

    python fuzz/run.py [--minutes M] [--workers N] [--seed S] [--timeout T]

Each worker process imports synth once, runs cases with a time limit per run
and a 2 GiB address-space limit, and is replaced if it dies.  Every case that
broke a promise is saved to fuzz/out/ (git-ignored) as <kind>-<n>.yaml for
reproduction (`synth analyze fuzz/out/internal-3.yaml`).
"""
from __future__ import annotations

import argparse
import collections
import concurrent.futures as cf
import random
import re
import resource
import shutil
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

import fuzzing  # noqa: E402

BATCH = 10


def _limits() -> None:
    gib = 2 * 1024 ** 3
    resource.setrlimit(resource.RLIMIT_AS, (gib, gib))
    sys.setrecursionlimit(10000)


def _batch(seed: int, timeout: int) -> list[tuple[bytes, list[tuple[str, str, str]]]]:
    rng = random.Random(seed)
    corpus = fuzzing.seeds()
    results = []
    work = fuzzing.fresh_workdir()
    try:
        for _ in range(BATCH):
            name, data = rng.choice(corpus)
            case = fuzzing.mutate(rng, data)
            try:
                outcomes = fuzzing.check_mutated(name, case, work, timeout, float32=rng.random() < 0.3)
            except MemoryError:
                outcomes = [fuzzing.Outcome("any", "memory", "over 2 GiB")]
            results.append((case, [(o.command, o.kind, o.detail) for o in outcomes]))
            shutil.rmtree(work / "out", ignore_errors=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return results


def _signature(detail: str) -> str:
    """The part of a failure message that names its cause (paths and numbers left out)."""
    text = re.sub(r"/tmp/[^ :]+", "FILE", detail)
    text = re.sub(r"\d+", "N", text)
    if "internal error" in text:
        text = text.split("internal error: ", 1)[1]
    return text[:110]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=5.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=int(time.time()))
    ap.add_argument("--timeout", type=int, default=20)
    args = ap.parse_args()
    out = HERE / "out"
    shutil.rmtree(out, ignore_errors=True)   # the cases of this run only
    out.mkdir()
    counts: collections.Counter = collections.Counter()
    kept: collections.Counter = collections.Counter()
    causes: collections.Counter = collections.Counter()
    cases = 0
    deadline = time.time() + args.minutes * 60
    rng = random.Random(args.seed)
    pool = cf.ProcessPoolExecutor(args.workers, initializer=_limits)
    pending = {}
    while time.time() < deadline or pending:
        while time.time() < deadline and len(pending) < 2 * args.workers:
            s = rng.randrange(2**31)
            pending[pool.submit(_batch, s, args.timeout)] = s
        done, _ = cf.wait(pending, timeout=5, return_when=cf.FIRST_COMPLETED)
        for fut in done:
            s = pending.pop(fut)
            try:
                results = fut.result()
            except cf.process.BrokenProcessPool:
                counts[("any", "crash")] += 1
                print(f"worker died on batch seed {s}", flush=True)
                pool = cf.ProcessPoolExecutor(args.workers, initializer=_limits)
                pending = {pool.submit(_batch, v, args.timeout): v for v in pending.values()}
                break
            for case, outcomes in results:
                cases += 1
                for command, kind, detail in outcomes:
                    counts[(command, kind)] += 1
                    if kind not in ("ok", "error"):
                        cause = f"{kind}: {_signature(detail)}"
                        causes[cause] += 1
                        if causes[cause] <= 3:
                            kept[kind] += 1
                            (out / f"{kind}-{kept[kind]}.yaml").write_bytes(case)
                            (out / f"{kind}-{kept[kind]}.txt").write_text(f"{command}: {detail}\n")
    pool.shutdown(cancel_futures=True)
    print(f"\n{cases} model files, {sum(counts.values())} runs in {args.minutes:g} min (seed {args.seed})")
    print(f"{'command':<10}{'outcome':<14}{'runs':>8}")
    for (command, kind), n in sorted(counts.items()):
        print(f"{command:<10}{kind:<14}{n:>8}")
    if causes:
        print("\nbroken promises by cause (runs):")
        for cause, n in causes.most_common(40):
            print(f"{n:>6}  {cause}")
    bad = sum(n for (_, kind), n in counts.items() if kind not in ("ok", "error"))
    print(f"promises broken: {bad}" + (f" (cases in {out})" if bad else ""))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
