"""Typed errors a user can cause, each able to say where it came from.

Every error that bad input can trigger is a `SynthError` carrying the file,
the line (when the YAML parser knows it) and the key, so the CLI can print
`FILE:LINE: key: what is wrong` and exit 1.  Anything else is a bug (exit 2).

Example:
    >>> str(ModelError("unknown symbol 'x9'", file="m.yaml", line=12, key="dynamics.x1"))
    "m.yaml:12: dynamics.x1: unknown symbol 'x9'"
"""
from __future__ import annotations


class SynthError(Exception):
    """Base of all errors caused by user input."""

    def __init__(self, message: str, *, file: str | None = None,
                 line: int | None = None, key: str | None = None):
        super().__init__(message)
        self.message = message
        self.file = file
        self.line = line
        self.key = key

    def located(self, *, file: str | None = None, line: int | None = None,
                key: str | None = None) -> "SynthError":
        """Fill in location fields that are still unknown; returns self."""
        self.file = self.file or file
        self.line = self.line or line
        self.key = self.key or key
        return self

    def __str__(self) -> str:
        """Always one line, always `FILE:LINE: key: message` (line 1 and key `document` when
        nothing more precise is known)."""
        message = " ".join(str(self.message).split())
        return f"{self.file or '<model>'}:{self.line or 1}: {self.key or 'document'}: {message}"


class ModelError(SynthError):
    """The model file or model description is malformed."""


class UnobservableParameter(ModelError):
    """A parameter the estimator is asked to estimate is not observable from the measurements."""

    def __init__(self, message: str, parameter: str, **where):
        super().__init__(message, **where)
        self.parameter = parameter
        #: every parameter found unobservable (the message names them all)
        self.parameters: tuple[str, ...] = (parameter,)


class ExpressionError(ModelError):
    """An expression is outside the whitelist or names an unknown symbol."""


class AnalysisError(SynthError):
    """The model is well-formed but the analysis cannot go through."""


class LawError(SynthError):
    """The controller section does not define a valid law."""


class ScenarioError(SynthError):
    """A simulation scenario is malformed."""


class BuildError(SynthError):
    """The output cannot be written, or the C cannot be checked (no compiler, a float32 constant out of range)."""
