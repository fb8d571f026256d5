"""MISRA C:2012 on the generated C: cppcheck's MISRA addon (Debian's cppcheck) on the double and
float32 C of the reference plant and the zoo. No finding of a mandatory or required rule; every
advisory finding is of a rule in the deviation table of docs/guides/generated-c.md, which gives the reason."""
from __future__ import annotations

import re
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from helpers import CYLINDER, MODELS, ZOO, have, law_of, write_sources

DEVIATIONS = Path(__file__).resolve().parent.parent / "docs" / "guides" / "generated-c.md"
pytestmark = pytest.mark.skipif(not have("cppcheck"), reason="cppcheck not installed (Debian: cppcheck)")


def deviations() -> dict[str, str]:
    """Rule -> reason, from the table "MISRA C:2012 deviations" of the guide to the generated C."""
    lines = DEVIATIONS.read_text().split("## MISRA C:2012 deviations", 1)[1].splitlines()
    start = next(k for k, line in enumerate(lines) if line.startswith("| rule"))
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        rows.append([cell.strip() for cell in line.strip("|").split("|")])
    assert all(row[1] == "advisory" for row in rows), "only advisory rules may deviate"
    return {row[0]: row[2] for row in rows}


def findings(source: Path) -> list[tuple[str, int]]:
    proc = subprocess.run(["cppcheck", "--addon=misra", "--std=c99", "-q", str(source)],
                          capture_output=True, text=True)
    return [(m.group(2), int(m.group(1))) for m in re.finditer(r":(\d+):\d+: \w+: .*\[misra-c2012-([\d.]+)\]",
                                                                 proc.stderr)]


def test_generated_c_has_no_required_misra_finding(tmp_path):
    allowed = deviations()
    assert allowed and all(reason for reason in allowed.values())
    sources = []
    for path in [str(CYLINDER)] + [str(MODELS / f"{z}.yaml") for z in ZOO]:
        for real in ("double", "float"):
            directory = tmp_path / f"{Path(path).stem}_{real}"
            sources.append(write_sources(law_of(path), real, directory)[0])
    with ThreadPoolExecutor(2) as pool:
        results = dict(zip(sources, pool.map(findings, sources)))
    outside = {f"{src.parent.name}:{line}": rule for src, found in results.items() for rule, line in found
               if rule not in allowed}
    assert not outside, outside
    seen = {rule for found in results.values() for rule, _ in found}
    assert seen <= set(allowed)
    # the check can fail: a controlling expression that is not essentially Boolean (rule 14.4, required)
    bad = tmp_path / "bad.c"
    bad.write_text("#include <math.h>\nint f(double a);\nint f(double a)\n{\n    int r = 0;\n"
                   "    if (isless(a, 1.0)) {\n        r = 1;\n    }\n    return r;\n}\n")
    assert ("14.4", 6) in findings(bad)
