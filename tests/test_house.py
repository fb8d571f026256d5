"""The house: imports inside synth/ run down the flow and form no circle.

The import graph is read from the AST of every module (imports inside functions and under
TYPE_CHECKING count: a lazy import is still an arrow). The layers, bottom up, are the data flow
of the README's layout (docs/guides/python-api.md); an import from a lower layer to a higher one runs against it.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

#: bottom up; a module imports only from its own layer or below
LAYERS = (
    ("synth.errors", "synth.progress", "synth.files"),
    ("synth.model",),
    ("synth.symbolic",),
    ("synth.emit",),
    ("synth.sim", "synth.build", "synth.proof", "synth.identification"),
    ("synth.design",),
    ("synth.sweeps",),
    ("synth.cli", "synth.api", "synth.__main__"),
)


def modules(package: Path) -> dict[str, Path]:
    """Dotted name -> file of every module under `package` (a package is its __init__)."""
    out = {}
    for path in sorted(package.rglob("*.py")):
        name = ".".join(path.relative_to(package.parent).with_suffix("").parts)
        out[name.removesuffix(".__init__")] = path
    return out


def import_graph(package: Path) -> dict[str, set[str]]:
    """module -> the modules of the same package it imports (from the AST, lazy imports included)."""
    mods = modules(package)
    top = package.name
    graph = {}
    for name, path in mods.items():
        targets = set()
        is_package = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    parts = name.split(".")
                    base = parts[: len(parts) - node.level + (1 if is_package else 0)]
                    full = ".".join(base + ([node.module] if node.module else []))
                else:
                    full = node.module or ""
                for alias in node.names:
                    candidate = f"{full}.{alias.name}"
                    targets.add(candidate if candidate in mods else full)
            elif isinstance(node, ast.Import):
                targets.update(alias.name for alias in node.names)
        graph[name] = {t for t in targets if t in mods and t not in (name, top)}
    return graph


def layer_of(module: str, layers=LAYERS) -> int | None:
    for k, names in enumerate(layers):
        if any(module == n or module.startswith(n + ".") for n in names):
            return k
    return None


def against_the_flow(graph: dict[str, set[str]], layers=LAYERS) -> list[str]:
    return sorted(f"{a} -> {b}" for a, targets in graph.items() for b in targets
                  if layer_of(a, layers) is not None and layer_of(b, layers) is not None
                  and layer_of(b, layers) > layer_of(a, layers))


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan, iterative)."""
    index, low, on_stack, stack, found = {}, {}, set(), [], []
    counter = 0
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            for w in children:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    component = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        component.append(w)
                        if w == v:
                            break
                    if len(component) > 1:
                        found.append(sorted(component))
    return sorted(found)


def test_no_import_circle_in_synth():
    assert circles(import_graph(ROOT / "synth")) == []


def test_no_import_against_the_flow():
    assert against_the_flow(import_graph(ROOT / "synth")) == []


def test_every_module_has_a_layer():
    unplaced = [m for m in import_graph(ROOT / "synth") if m != "synth" and layer_of(m) is None]
    assert unplaced == []


def _package(tmp_path: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        path = tmp_path / "pkg" / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return tmp_path / "pkg"


def test_the_check_sees_a_lazy_circle_and_a_back_arrow(tmp_path):
    pkg = _package(tmp_path, {
        "__init__.py": "",
        "low/__init__.py": "",
        "low/a.py": "def f():\n    from pkg.low.b import g\n",
        "low/b.py": "from . import a\nfrom pkg.high import h\n",
        "high.py": "from pkg.low.a import f\n",
    })
    graph = import_graph(pkg)
    assert circles(graph) == [["pkg.high", "pkg.low.a", "pkg.low.b"]]
    assert against_the_flow(graph, layers=(("pkg.low",), ("pkg.high",))) == ["pkg.low.b -> pkg.high"]


@pytest.mark.parametrize("text", ["import pkg.other\n", "from pkg import other\n", "from .other import x\n"])
def test_the_check_reads_every_import_form(tmp_path, text):
    pkg = _package(tmp_path, {"__init__.py": "", "one.py": text, "other.py": ""})
    assert import_graph(pkg)["pkg.one"] == {"pkg.other"}
