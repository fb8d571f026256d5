"""`synth identify --update [--ranges FACTOR]`: the estimates written into the model file itself.

The file is edited round-trip (ruamel.yaml): comments, key order, flow or block style and every
other value stay as they were; only each estimated parameter's `value` (and with `--ranges` its
`min` and `max`: the 99 % interval widened by FACTOR about the estimate, kept on the side of zero
the estimate is on) changes, written as any YAML reader reads it back (`model.numbers`).  The
model's digest then changes, so a design recorded for the old values is stale and the build says
so (run `synth design` again: it designs against what the data showed).

Example:
    >>> import os, tempfile
    >>> path = os.path.join(tempfile.mkdtemp(), "m.yaml")
    >>> _ = open(path, "w").write("parameters:\\n  k: {value: 0.02, unit: m}   # outflow\\n")
    >>> update_model_file(path, {"k": (0.0301, (0.029, 0.031))}, ranges=None)
    >>> print(open(path).read(), end="")
    parameters:
      k: {value: 0.0301, unit: m}   # outflow
"""
from __future__ import annotations

from pathlib import Path

from synth.errors import SynthError
from synth.files import staged
from synth.identification.fit import Z95
from synth.model.numbers import number_text

#: the 99 % quantile of the normal distribution (two-sided)
Z99 = 2.5758293035489004


class UpdateError(SynthError):
    """The model file cannot be updated as asked (located at the parameter)."""


def _offsets(text: str) -> list[int]:
    """The offset of each line's first character."""
    out, k = [0], 0
    for line in text.splitlines(keepends=True):
        k += len(line)
        out.append(k)
    return out


def _token_end(text: str, start: int) -> int:
    """The end of the scalar token that starts at `start` (quoted, or plain up to `,`, `}`, `]`, the
    line's end or a comment)."""
    quote = text[start]
    if quote in "\"'":
        k = start + 1
        while k < len(text):
            if quote == '"' and text[k] == "\\":
                k += 2
                continue
            if text[k] == quote:
                if quote == "'" and text[k + 1:k + 2] == "'":
                    k += 2
                    continue
                return k + 1
            k += 1
        return len(text)
    k = start
    while k < len(text) and text[k] not in ",}]\n" and not (text[k] == "#" and text[k - 1] in " \t"):
        k += 1
    while k > start and text[k - 1] in " \t":
        k -= 1
    return k


def _closing_brace(text: str, start: int) -> int:
    """The offset of the `}` that closes the flow mapping opened at `start`."""
    depth, k, quote = 0, start, None
    while k < len(text):
        c = text[k]
        if quote:
            if c == quote:
                quote = None
        elif c in "\"'":
            quote = c
        elif c in "{[":
            depth += 1
        elif c in "}]":
            depth -= 1
            if depth == 0:
                return k
        k += 1
    raise ValueError("unclosed flow mapping")


def update_model_file(path: str | Path, estimates: dict, ranges: float | None) -> None:
    """Write `estimates` ({name: (value, (lo95, hi95))}) into the model file at `path`; with
    `ranges`, each one's min/max too (see the module docstring).  Only the scalars that change are
    replaced in the file's text (ruamel.yaml says where each is); all-or-nothing."""
    from ruamel.yaml import YAML
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    data = YAML().load(text)
    params = data.get("parameters") if isinstance(data, dict) else None
    if not isinstance(params, dict):
        raise UpdateError("the model file has no parameters section to update", file=str(path), line=1,
                          key="parameters")
    lines = _offsets(text)
    edits = []      # (start, end, replacement)
    for name, (value, interval) in estimates.items():
        if name not in params:
            raise UpdateError(f"'{name}' is not in the file's parameters section: update it by hand",
                              file=str(path), line=1, key=f"parameters.{name}")
        bounds = _range(value, interval, ranges) if ranges is not None else None
        entry = params[name]
        line, col = params.lc.value(name)
        at = lines[line] + col
        if not isinstance(entry, dict):
            new = number_text(value) if bounds is None else \
                f"{{value: {number_text(value)}, min: {number_text(bounds[0])}, max: {number_text(bounds[1])}}}"
            edits.append((at, _token_end(text, at), new))
            continue
        updates = {"value": value} if bounds is None else {"value": value, "min": bounds[0], "max": bounds[1]}
        missing = []
        for key, v in updates.items():
            if key in entry:
                kl, kc = entry.lc.value(key)
                start = lines[kl] + kc
                edits.append((start, _token_end(text, start), number_text(v)))
            else:
                missing.append(f"{key}: {number_text(v)}")
        if missing and entry.fa.flow_style():
            close = _closing_brace(text, at)
            edits.append((close, close, ", " + ", ".join(missing)))
        elif missing:
            kl, kc = entry.lc.key("value")
            edits.append((lines[kl + 1], lines[kl + 1], "".join(f"{' ' * kc}{m}\n" for m in missing)))
    for start, end, new in sorted(edits, reverse=True):
        text = text[:start] + new + text[end:]
    with staged(path) as tmp:
        tmp.write_text(text, encoding="utf-8", newline="\n")


def _range(value: float, interval: tuple[float, float], factor: float) -> tuple[float, float]:
    """The 99 % interval (from the 95 % one) widened by `factor` about the estimate, kept on the
    estimate's side of zero."""
    lo, hi = interval
    half = max(value - lo, hi - value) * Z99 / Z95 * factor
    new_lo, new_hi = value - half, value + half
    if value > 0 and new_lo <= 0:
        new_lo = value / (1.0 + half / value)
    if value < 0 and new_hi >= 0:
        new_hi = value / (1.0 + half / abs(value))
    return float(f"{new_lo:.6g}"), float(f"{new_hi:.6g}")
