"""Jinja2 environment for all text output; each backend keeps its templates beside its code.

A template is named `<backend>/<file>` and read from `synth/emit/<backend>/templates/<file>`
(`c/c_step.c.j2`), through importlib.resources so it works from a wheel; a template of one backend
may include another's by the same name (the FMU plant includes `c/c_guards.j2`).
StrictUndefined makes a missing variable an error instead of empty text.

Example:
    >>> render("c/c_header.h.j2")
    Traceback (most recent call last):
    jinja2.exceptions.UndefinedError: 'name' is undefined
"""
from __future__ import annotations

from functools import lru_cache
from importlib import resources

import jinja2


def _load(name: str) -> str:
    backend, sep, file = name.partition("/")
    if not sep or "/" in file or not backend.isidentifier():
        raise jinja2.TemplateNotFound(name)
    path = resources.files(f"synth.emit.{backend}").joinpath("templates", file)
    if not path.is_file():
        raise jinja2.TemplateNotFound(name)
    return path.read_text(encoding="utf-8")


@lru_cache(maxsize=1)
def environment() -> jinja2.Environment:
    """The shared environment (strict, no autoescape: the output is C, JSON and Markdown)."""
    return jinja2.Environment(loader=jinja2.FunctionLoader(_load), undefined=jinja2.StrictUndefined,
                              trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True,
                              autoescape=False)


def render(template: str, **context) -> str:
    """Render the template `<backend>/<file>` with `context`."""
    return environment().get_template(template).render(**context)
