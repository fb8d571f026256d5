"""Sphinx configuration of synth's documentation (`make docs`: HTML in build/docs, warnings are errors).

Sphinx with MyST: the pages are Markdown, as the README was, and Sphinx gives what MkDocs does not
without plugins: the API reference from the docstrings (autodoc) and the CLI and model-format
references from the code (the directives of _ext/synth_reference.py), all offline.  The figures
the guides quote are MyST substitutions read from `make bench`'s output (_ext/bench_figures.py).
"""
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent / "_ext"))

import synth  # noqa: E402
from bench_figures import substitutions  # noqa: E402

project = "synth"
author = "the synth developers"
copyright = "2026, the synth developers"
release = version = synth.__version__
extensions = ["myst_parser", "sphinx.ext.autodoc", "synth_reference", "bench_figures"]
source_suffix = {".md": "markdown"}
exclude_patterns = ["_build"]
myst_heading_anchors = 3
# the figures the guides quote, read from `make bench`'s files (docs/_ext/bench_figures.py)
myst_enable_extensions = ["substitution"]
myst_substitutions = substitutions()
html_theme = "alabaster"
html_static_path: list[str] = []
html_theme_options = {"description": "nonlinear plant model -> proven nonlinear controller"}
autodoc_member_order = "bysource"
autodoc_default_options = {"members": False}
nitpicky = False
