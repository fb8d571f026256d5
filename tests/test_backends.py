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
    named = {f"{t.parent.parent.name}/{t.name}" for t in templates}
    used = set()
    for path in list((ROOT / "synth").rglob("*.py")) + templates:
        text = path.read_text()
        used |= {n for n in named if f'"{n}"' in text}
    assert used == named      # every template is rendered or included under its backend's name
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
