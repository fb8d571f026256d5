"""Sphinx directives that write synth's references from its code, so the pages cannot drift from it.

Both write Markdown, which MyST parses where the directive stands.

- `synth-cli`: every subcommand of `synth` with its usage and each option's help, from the argparse
  parser the command line itself uses (`synth.cli._parser`);
- `synth-model-format`: every section of a model file with each key it accepts and what it means,
  from the schema the loader refuses unknown keys with (`synth.model.schema.SECTIONS`).
"""
from __future__ import annotations

import argparse

from docutils import nodes
from docutils.statemachine import StringList
from sphinx.util.docutils import SphinxDirective
from sphinx.util.nodes import nested_parse_with_titles


def _parsed(directive: SphinxDirective, lines: list[str]) -> list[nodes.Node]:
    """`lines` of Markdown (the pages' language: MyST parses a directive's content) where the
    directive stands, headings allowed."""
    container = nodes.container()
    nested_parse_with_titles(directive.state, StringList(lines, source="synth_reference"), container)
    return container.children


def _text(text: str) -> str:
    """Plain text in Markdown: what would be markup (<name>, *, _, `, |) escaped."""
    for c in "\\`*_<>|[]":
        text = text.replace(c, "\\" + c)
    return text


def cli_lines() -> list[str]:
    """The CLI reference as Markdown: per subcommand its usage and each option's help."""
    from synth.cli import _parser
    parser = _parser()
    subparsers = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    helps = {a.dest: a.help for a in subparsers._choices_actions}
    lines = [_text(parser.description or ""), ""]
    for name, sub in subparsers.choices.items():
        lines += [f"## synth {name}", "", _text(helps.get(name) or ""), "", "```text"]
        lines += sub.format_usage().strip().splitlines() + ["```", ""]
        for action in sub._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            flags = ", ".join(action.option_strings) or action.dest
            metavar = f" {action.metavar or action.dest.upper()}" if action.option_strings and action.nargs != 0 else ""
            choices = f" (one of: {', '.join(map(str, action.choices))})" if action.choices and action.option_strings else ""
            lines += [f"- `{flags}{metavar}`: {_text(action.help or '')}{_text(choices)}"]
        lines += [""]
    return lines


def model_format_lines() -> list[str]:
    """The model-format reference as Markdown: a table of keys per section."""
    from synth.model.schema import SECTIONS
    lines = []
    for section, keys in SECTIONS.items():
        lines += [f"## `{section}`" if section else "## The top level", "", "| key | meaning |", "|---|---|"]
        lines += [f"| `{key}` | {_text(meaning)} |" for key, meaning in keys.items()]
        lines += [""]
    return lines


class CliReference(SphinxDirective):
    def run(self):
        return _parsed(self, cli_lines())


class ModelFormatReference(SphinxDirective):
    def run(self):
        return _parsed(self, model_format_lines())


def setup(app):
    app.add_directive("synth-cli", CliReference)
    app.add_directive("synth-model-format", ModelFormatReference)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
