"""Jinja2 environment for all text output; templates live in the package `synth.templates`.

StrictUndefined makes a missing variable an error instead of empty text, and
templates are read through importlib.resources so they work from a wheel.

Example:
    >>> "hydraulic" in render("report.md.j2", **{}) # doctest: +SKIP
    True
"""
from __future__ import annotations

from functools import lru_cache
from importlib import resources

import jinja2


def _load(name: str) -> str:
    return resources.files("synth.templates").joinpath(name).read_text(encoding="utf-8")


@lru_cache(maxsize=1)
def environment() -> jinja2.Environment:
    """The shared environment (strict, no autoescape: the output is C, JSON and Markdown)."""
    return jinja2.Environment(loader=jinja2.FunctionLoader(_load), undefined=jinja2.StrictUndefined,
                              trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True,
                              autoescape=False)


def render(template: str, **context) -> str:
    """Render a template from `templates/` with `context`.

    Example:
        >>> render("c_header.h.j2")  # doctest: +SKIP
        Traceback (most recent call last):
        jinja2.exceptions.UndefinedError: 'name' is undefined
    """
    return environment().get_template(template).render(**context)
