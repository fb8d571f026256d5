"""The README's Python examples run as written."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path("README.md").read_text()
BLOCKS = re.findall(r"```python\n(.*?)```", README, flags=re.S)


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_readme_python_example_runs(index, tmp_path, monkeypatch, capsys):
    (tmp_path / "examples").symlink_to(Path("examples").resolve())
    monkeypatch.chdir(tmp_path)
    exec(compile(BLOCKS[index], f"README.md[python {index}]", "exec"), {})
    out = capsys.readouterr().out
    assert out


def test_readme_gives_the_two_setup_commands():
    assert "make demo" in README and "make test" in README
    assert len(BLOCKS) >= 2
