"""The emitters as backends: one folder each with its templates, one signature, one registry.

The build's files are what the registry's backends give (a backend added to the registry is in
the build, two writing one path is a bug), each template lives in the folder of the backend that
renders it, and the CasADi backend reads the law's contract from `symbolic`, not through the C.
"""
from __future__ import annotations

import ast
import inspect
from dataclasses import replace
from pathlib import Path

import pytest

from synth import analyze, derive_law, load_model
from synth.build import add_proof, build_files, fmu_members
from synth.emit import registry
from synth.emit.options import EmitOptions
from synth.emit.templating import render

ROOT = Path(__file__).resolve().parent.parent
EMIT = ROOT / "synth" / "emit"
MODELS = Path(__file__).parent / "models"


@pytest.fixture(scope="module")
def law():
    return derive_law(analyze(load_model(str(MODELS / "measured_cart.yaml"))))


def _backend_folders() -> list[str]:
    return sorted(p.parent.name for p in EMIT.glob("*/__init__.py"))


def test_every_backend_folder_is_in_the_registry_with_one_signature():
    names = [b.name for b in registry.BACKENDS]
    assert sorted(names + ["analysis"]) == _backend_folders()   # analysis: synth analyze's text, no law
    for backend in registry.BACKENDS:
        assert list(inspect.signature(backend.emit).parameters) == ["law", "options"], backend.name
        assert backend.emit.__module__ == f"synth.emit.{backend.name}", backend.name


def test_every_template_is_in_a_backend_folder_and_rendered_by_its_name():
    templates = sorted(EMIT.rglob("*.j2"))
    assert templates and all(t.parent.name == "templates" and t.parent.parent.parent == EMIT for t in templates)
    assert not (ROOT / "templates").exists()
    named = {f"{t.parent.parent.name}/{t.name}": t.name.split(".")[0] for t in templates}
    used = set()
    for path in list((ROOT / "synth").rglob("*.py")) + templates:
        text = path.read_text()
        # rendered or included by its name, or named in a plan of pieces (`c.estimator.step_pieces`,
        # the report's and analyze's sections), which adds the backend and the suffix
        used |= {n for n, stem in named.items() if f'"{n}"' in text or f'"{stem}"' in text}
    assert used == set(named)
    with pytest.raises(Exception, match="c_step.c.j2"):
        render("c_step.c.j2")  # a name without its backend is not found


def test_the_build_is_what_the_registry_gives(law, monkeypatch):
    files = build_files(law, "float")
    options = EmitOptions(real="float")
    expected = {}
    for b in registry.BACKENDS:
        if b.runs(options) and not b.packaged:
            expected.update(b.emit(law, options))
    assert files == dict(sorted(expected.items()))
    extra = registry.Backend("notes", lambda law, options: {"notes.txt": law.model.name}, lambda o: True)
    monkeypatch.setattr("synth.build.BACKENDS", registry.BACKENDS + (extra,))
    assert build_files(law)["notes.txt"] == "measured_cart"
    clash = replace(extra, emit=lambda law, options: {"report.md": ""})
    monkeypatch.setattr("synth.build.BACKENDS", registry.BACKENDS + (clash,))
    with pytest.raises(RuntimeError, match="two emitters produced"):
        build_files(law)


def test_the_proof_reemits_only_what_reads_it(law):
    files = build_files(law)
    proof = {"tool": "Frama-C (Eva)", "harness": "proof/measured_cart_eva.c", "box_not_declared": [], "entries": []}
    proven = add_proof(files, law, proof)
    assert proven == build_files(law, proof=proof)
    changed = {k for k in proven if files.get(k) != proven[k]}
    assert changed == {"manifest.json", "report.md", "proof/eva_prelude.h", "proof/measured_cart_eva.c"}


def test_fmu_members_group_the_packaged_backend_by_archive(law):
    from synth.emit.fmu import export
    archives = fmu_members(law, fmu=True, fmu_plant=True)
    assert archives == {export.controller_identifier(law): export.emit_controller_fmu(law),
                        export.firmware_identifier(law): export.emit_firmware_fmu(law),
                        export.plant_identifier(law.model): export.emit_plant_fmu(law.model)}
    assert fmu_members(law) == {}
    assert not any(k.endswith(".fmu") or ".fmu/" in k for k in build_files(law, fmu=True, fmu_plant=True))


def test_options_refuse_an_unknown_real():
    with pytest.raises(ValueError, match="real must be"):
        EmitOptions(real="half")


def test_the_casadi_backend_reads_the_contract_from_symbolic():
    for path in (EMIT / "casadi").glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                assert not node.module.startswith("synth.emit.c."), (path.name, node.module)


def _tag_lines_and_depth(text: str) -> tuple[int, int]:
    import re
    depth = deepest = 0
    for tag in re.findall(r"\{%-?\s*(\w+)", text):
        if tag in ("if", "for", "macro", "block"):
            depth += 1
            deepest = max(deepest, depth)
        elif tag in ("endif", "endfor", "endmacro", "endblock"):
            depth -= 1
    return sum(1 for line in text.splitlines() if "{%" in line), deepest


def test_templates_hold_few_decisions():
    """No template has more than 60 lines with Jinja tags or nests them deeper than 2: what varies
    is data prepared in Python (the step's pieces, the report's and analyze's sections, lists as text)."""
    over = {}
    for path in sorted(EMIT.rglob("*.j2")):
        lines, deepest = _tag_lines_and_depth(path.read_text())
        if lines > 60 or deepest > 2:
            over[f"{path.parent.parent.name}/{path.name}"] = (lines, deepest)
    assert over == {}
    assert _tag_lines_and_depth("{% if a %}{% for b in c %}{% if d %}{% endif %}{% endfor %}{% endif %}\n") == (1, 3)


def test_the_step_is_assembled_from_the_pieces_its_plan_names(law):
    """<name>_step's template only includes what c.estimator.step_pieces chose: the EKF's pieces for
    an EKF, the filters' for filters, the reference filters' where declared."""
    from synth.emit.c.code import emit_c
    from synth.emit.c.estimator import step_context, step_pieces
    from synth.symbolic.estimator import estimator_of
    design = estimator_of(law)                       # measured_cart: filters and a reference filter
    pieces = step_pieces(design, step_context(design, "double", "r"))
    assert "c/step_filters_readings.c.j2" in pieces and "c/step_ref_filtered.c.j2" in pieces
    assert not any("ekf" in p for p in pieces)
    for piece in pieces:
        assert (EMIT / "c" / "templates" / piece.split("/")[1]).is_file()
    cylinder = derive_law(analyze(load_model(str(ROOT / "examples" / "hydraulic_cylinder.yaml"))))
    ekf = estimator_of(cylinder)
    ekf_pieces = step_pieces(ekf, step_context(ekf, "double", "r"))
    assert "c/c_ekf.c.j2" in ekf_pieces and "c/step_ref_raw.c.j2" in ekf_pieces
    assert not any("filters" in p for p in ekf_pieces)
    source = emit_c(cylinder)["hydraulic_cylinder.c"]
    assert source.count("int hydraulic_cylinder_step(") == 1 and "hydraulic_cylinder_predict(" in source
