"""The documentation: `make docs` builds it without a warning, its examples run as written, the
commands it shows are the CLI's, its references list everything the code has, and the README
stays short.

What is checked, block by block: every ```python block of the README and of docs/ runs; the
tutorial's ```yaml block marked `# file: NAME` is written and its ```console commands (`$ synth
...`) run in order, each with exit 0; every other ```yaml block reads as YAML (model files and the
format guide's annotated excerpt); every ```c block compiles against the committed header of the
reference plant; the ```sh blocks show commands on the reference plant, some minutes long: each
`synth` line in them is parsed by the CLI's own parser, so an option renamed or gone fails here.
"""
from __future__ import annotations

import argparse
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
PAGES = sorted(DOCS.rglob("*.md"))
FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)


def blocks(path: Path, language: str) -> list[str]:
    return [body for lang, body in FENCE.findall(path.read_text()) if lang == language]


PYTHON = [(path, k, code) for path in [ROOT / "README.md"] + PAGES for k, code in enumerate(blocks(path, "python"))]


def test_docs_build_without_warnings(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html", str(DOCS),
                           str(tmp_path / "html")], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    cli = (tmp_path / "html" / "reference" / "cli.html").read_text()
    assert "synth identify" in cli and "--no-compile-check" in cli
    api = (tmp_path / "html" / "reference" / "api.html").read_text()
    assert "synth.api.derive_law" in api


@pytest.mark.parametrize("path, index, code", PYTHON, ids=[f"{p.name}[{k}]" for p, k, _ in PYTHON])
def test_python_example_runs(path, index, code, tmp_path, monkeypatch, capsys):
    (tmp_path / "examples").symlink_to(ROOT / "examples")
    monkeypatch.chdir(tmp_path)
    exec(compile(code, f"{path.name}[python {index}]", "exec"), {})
    assert capsys.readouterr().out


def test_the_tutorial_runs_as_written(tmp_path, monkeypatch, capsys):
    from synth.cli import main
    page = DOCS / "tutorial.md"
    files = 0
    for body in blocks(page, "yaml"):
        first, _, rest = body.partition("\n")
        if first.startswith("# file: "):
            (tmp_path / first.removeprefix("# file: ").strip()).write_text(rest)
            files += 1
    commands = [line[2:] for body in blocks(page, "console") for line in body.splitlines() if line.startswith("$ ")]
    assert files == 1 and [c.split()[:2] for c in commands] == [
        ["synth", "analyze"], ["synth", "design"], ["synth", "motor.yaml"], ["synth", "simulate"]]
    monkeypatch.chdir(tmp_path)
    for command in commands:          # in this process, as `synth` runs them (main is its entry point)
        argv = shlex.split(command)
        code = main(argv[1:])
        err = capsys.readouterr().err
        if code != 0 and "--prove" in argv and "frama-c" in err.lower():
            pytest.skip(f"no Frama-C here: {err.strip()[:200]}")
        assert code == 0, (command, err[-2000:])
    assert (tmp_path / "generated" / "motor" / "proof" / "motor_eva.c").exists()
    assert (tmp_path / "generated" / "motor" / "sim" / "track.csv").exists()
    assert (tmp_path / "motor.design.yaml").exists()


def _synth_lines(text: str) -> list[str]:
    """The `synth ...` command lines of a shell block, continuation lines joined, comments dropped."""
    joined = text.replace("\\\n", " ")
    out = []
    for line in joined.splitlines():
        line = line.split("#", 1)[0].strip()
        line = line.split("&&")[-1].strip()
        if line.startswith("synth ") and "|" not in line:
            out.append(line)
    return out


SH = [(path, line) for path in [ROOT / "README.md"] + PAGES for body in blocks(path, "sh") for line in _synth_lines(body)]


@pytest.mark.parametrize("path, line", SH, ids=[f"{p.name}: {line[:40]}" for p, line in SH])
def test_every_command_shown_is_one_the_cli_takes(path, line):
    from synth.cli import _parser
    argv = shlex.split(line)[1:]
    if argv and argv[0] not in ("build", "design", "analyze", "simulate", "sweep", "tune", "identify",
                                "--help", "--version") and not argv[0].startswith("-"):
        argv = ["build", *argv]            # `synth MODEL.yaml` is `synth build MODEL.yaml`
    if argv[:1] in (["--help"], ["--version"]):
        return
    try:
        _parser().parse_args(argv)
    except SystemExit as exc:
        pytest.fail(f"{path.name}: `{line}` is refused by the CLI (exit {exc.code})")


def test_the_references_list_everything_the_code_has():
    sys.path.insert(0, str(DOCS / "_ext"))
    from synth_reference import cli_lines, model_format_lines
    from synth.cli import _parser
    from synth.model.schema import SECTIONS
    cli = "\n".join(cli_lines())
    parser = _parser()
    subparsers = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, sub in subparsers.choices.items():
        assert f"## synth {name}" in cli
        for action in sub._actions:
            if isinstance(action, argparse._HelpAction):
                continue           # every subcommand has -h, --help
            for flag in action.option_strings:
                assert flag in cli, (name, flag)
    keys = "\n".join(model_format_lines())
    for section, entries in SECTIONS.items():
        for key in entries:
            assert f"| `{key}` |" in keys, (section, key)


def test_the_loader_refuses_keys_with_the_schema(tmp_path):
    """The schema the reference is made from is the loader's: an unknown key's message lists it."""
    from synth.model.schema import keys
    path = tmp_path / "m.yaml"
    path.write_text((ROOT / "examples" / "hydraulic_cylinder.yaml").read_text()
                    .replace("controller:\n", "controller:\n  bogus: 1\n", 1))
    proc = subprocess.run([sys.executable, "-m", "synth", "analyze", str(path)], capture_output=True, text=True)
    assert proc.returncode == 1 and f"(allowed: {', '.join(sorted(keys('controller')))})" in proc.stderr


def test_the_readme_is_what_a_newcomer_needs_first():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 250
    assert "make demo" in text and "make test" in text and "make docs" in text
    for link in re.findall(r"\]\((docs/[^)#]+)", text):
        assert (ROOT / link).is_file(), link
    for page in ["getting-started", "tutorial"] + [p.stem for p in (DOCS / "guides").glob("*.md")]:
        assert page in text, page


YAML = [(path, k, body) for path in PAGES for k, body in enumerate(blocks(path, "yaml"))]


@pytest.mark.parametrize("path, index, body", YAML, ids=[f"{p.name}[{k}]" for p, k, _ in YAML])
def test_every_yaml_block_is_yaml(path, index, body):
    """A model file or an excerpt of one (the format guide's annotated example): each reads as YAML."""
    import yaml
    assert yaml.safe_load(body) is not None


C_BLOCKS = [(path, k, body) for path in PAGES for k, body in enumerate(blocks(path, "c"))]


@pytest.mark.parametrize("path, index, body", C_BLOCKS, ids=[f"{p.name}[{k}]" for p, k, _ in C_BLOCKS])
def test_every_c_block_compiles_against_the_reference_header(path, index, body, tmp_path):
    """The C the guides show is C the committed header of the reference plant takes (in a function,
    with the arrays a snippet uses but does not declare declared before it)."""
    import shutil
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        pytest.skip("no C compiler (cc, gcc)")
    includes = [line for line in body.splitlines() if line.startswith("#include")]
    code = "\n".join(line for line in body.splitlines() if not line.startswith("#include"))
    declared = set(re.findall(r"hydraulic_cylinder_real_t\s+([^;=]+)", code))
    arrays = {"x": "NX", "ref": "NREF", "dist": "NDIST", "u": "NU", "meas": "NM"}
    names = " ".join(declared)
    prelude = [f"hydraulic_cylinder_real_t {n}[HYDRAULIC_CYLINDER_{size}] = {{0}};" for n, size in arrays.items()
               if re.search(rf"\b{n}\b", code) and not re.search(rf"\b{n}\[", names)]
    source = "\n".join(['#include "hydraulic_cylinder.h"', *includes, "int main(void)", "{", *prelude, code,
                        "    return 0;", "}", ""])
    (tmp_path / "snippet.c").write_text(source)
    proc = subprocess.run([compiler, "-std=c99", "-fsyntax-only", "-I", str(ROOT / "generated" / "hydraulic_cylinder"),
                           str(tmp_path / "snippet.c")], capture_output=True, text=True)
    assert proc.returncode == 0, (source, proc.stderr)


def test_every_block_is_of_a_kind_the_suite_checks():
    """A new kind of block (or one without its language) must come with its check here; ```text
    blocks are what synth prints, MyST directives ({toctree}, ...) are the site's structure."""
    kinds = {p.name: {lang for lang in re.findall(r"^```(\S*)", p.read_text(), re.M)[::2]}
             for p in [ROOT / "README.md"] + PAGES}
    allowed = {"python", "console", "yaml", "c", "sh", "text"}
    assert {name: k - allowed for name, k in kinds.items()
            if {lang for lang in k - allowed if not lang.startswith("{")}} == {}


# --- the benchmark's figures (docs/_ext/bench_figures.py, docs/bench/, bench/run.py SECTIONS)
def _bench_figures():
    sys.path.insert(0, str(DOCS / "_ext"))
    import bench_figures
    return bench_figures


SUBSTITUTION = re.compile(r"\{\{\s*(\w+)\s*\}\}")


def test_every_figure_a_page_quotes_is_read_from_the_bench():
    """Each `{{ name }}` of a page is a figure of FIGURES, each figure is quoted somewhere (none
    left over), and each reads from its section's file exactly once (as the docs' build does)."""
    figures = _bench_figures()
    used = {name for path in PAGES for name in SUBSTITUTION.findall(FENCE.sub("", path.read_text()))}
    assert used - set(figures.FIGURES) == set()
    assert set(figures.FIGURES) - used == set()
    values = figures.substitutions()
    assert all(re.fullmatch(r"[-+]?[\d.]+(-[\d.]+)?", v) for v in values.values()), values


def test_every_bench_section_has_its_file_with_where_it_ran():
    """The Measurements page shows one file per section of `make bench` (bench/run.py SECTIONS),
    each saying the commit and day it ran at; no file of a section the bench no longer has."""
    figures = _bench_figures()
    names = figures.section_names()
    assert sorted(p.stem for p in figures.BENCH.glob("*.txt")) == sorted(names)
    for name in names:
        first, _, rest = figures.section_text(name).partition("\n")
        assert re.fullmatch(r"# make bench at commit ([0-9a-f]{7,}(\+changes)?|unknown), \d{4}-\d\d-\d\d", first), (name, first)
        assert rest.startswith("== "), name


def test_a_figure_that_is_not_printed_once_stops_the_docs(tmp_path, monkeypatch):
    """A pattern that matches no line, or two, is an error naming the figure (a bench that prints
    otherwise cannot leave a guide quoting a figure it no longer measures)."""
    figures = _bench_figures()
    monkeypatch.setitem(figures.FIGURES, "made_up", ("made", r"^x: ([\d.]+) s"))
    (tmp_path / "made.txt").write_text("# make bench at commit 0000000, 2026-01-01\n== made\nx: 1.5 s\n")
    assert figures.figure("made_up", tmp_path) == "1.5"
    for text in ("== made\ny: 1.5 s\n", "== made\nx: 1.5 s\nx: 2.5 s\n"):
        (tmp_path / "made.txt").write_text(text)
        with pytest.raises(ValueError, match="figure made_up: its pattern matches [02] times"):
            figures.figure("made_up", tmp_path)
    with pytest.raises(FileNotFoundError, match="make bench SECTIONS=gone"):
        figures.section_text("gone", tmp_path)
