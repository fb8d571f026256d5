"""Numbers, strings, keys and poles as the files synth writes spell them.

Every file synth writes and reads again (the design record, the identification record, the
report's lines) spells a number so that any YAML 1.1 or 1.2 reader reads it back as the same
double, and a string or a key as the same text; this module is that spelling, below the stages
that write (identification, design, the report).

Example:
    >>> number_text(8e-05), pole_text(complex(-89, 89)), pole_text(-89.5)
    ('8.0e-05', '"-89+89j"', '-89.5')
"""
from __future__ import annotations

from typing import Mapping


def number_text(v: float) -> str:
    """A finite number as every YAML reader reads it back as that number: the shortest repr of the
    double, an integral value without ".0", and an exponent with a dot in the mantissa and a signed
    exponent (YAML 1.1 reads 8e-05 as a string; 8.0e-05 is a float in 1.1 and 1.2 alike).

    Example:
        >>> [number_text(v) for v in (8e-05, 1e+20, 100.0, -0.5, 1.5e-300, -0.0)]
        ['8.0e-05', '1.0e+20', '100', '-0.5', '1.5e-300', '-0.0']
    """
    text = repr(float(v))
    if "e" in text:
        mantissa, exponent = text.split("e")
        if "." not in mantissa:
            mantissa += ".0"
        if exponent[0] not in "+-":
            exponent = "+" + exponent
        return f"{mantissa}e{exponent}"
    return text[:-2] if text.endswith(".0") and text != "-0.0" else text


def pole_text(p: complex) -> str:
    """A pole as the model file writes it: the shortest decimal of each part (YAML-quoted if complex)."""
    p = complex(p)
    if p.imag == 0:
        return number_text(p.real)
    return f'"{number_text(p.real)}{"+" if p.imag > 0 else "-"}{number_text(abs(p.imag))}j"'


def poles_line(poles: Mapping[str, tuple[complex, ...]]) -> str:
    """One set of poles, output by output, as the summary and the report print it.

    Example:
        >>> poles_line({"y": (-49.3, -75.6 + 228j, -75.6 - 228j)})
        'y: [-49.3, -75.6+228j, -75.6-228j]'
    """
    return "; ".join(f"{n}: [{', '.join(pole_text(p).strip(chr(34)) for p in ps)}]" for n, ps in poles.items())


def string_text(text: str) -> str:
    r"""A YAML double-quoted scalar that reads back as `text`: printable characters as they are, the
    rest escaped (YAML allows no control character or DEL unescaped and folds its line breaks NEL,
    LS and PS); a lone surrogate, from a file name that is not UTF-8, becomes U+FFFD.

    Example:
        >>> import yaml
        >>> text = 'a "b" \\ c\x7f\n\x85\u2028 \u00e9\U0001f600'
        >>> yaml.safe_load(string_text(text)) == text
        True
    """
    out = []
    for ch in text:
        code = ord(ch)
        if ch in '"\\':
            out.append("\\" + ch)
        elif 0xD800 <= code <= 0xDFFF:
            out.append("\ufffd")
        elif (0x20 <= code <= 0x7E or 0xA0 <= code <= 0xFFFD or code >= 0x10000) and code not in (0x2028, 0x2029,
                                                                                                0xFEFF):
            out.append(ch)
        elif code <= 0xFF:
            out.append(f"\\x{code:02x}")
        else:
            out.append(f"\\u{code:04x}")
    return '"' + "".join(out) + '"'


#: the plain scalars YAML 1.1's resolvers (PyYAML's among them) read as a boolean or null, not as the
#: name they spell (the specification's y and n are read as names by PyYAML and by YAML 1.2, so an
#: output named y stays plain)
_NOT_NAMES = frozenset("yes Yes YES no No NO true True TRUE false False FALSE on On ON off Off OFF "
                       "null Null NULL".split())


def key_text(name: str) -> str:
    """A mapping key that reads back as the name: plain where YAML takes it as a string, else quoted
    (a scenario named `no` is the boolean false to YAML 1.1)."""
    plain = name and name not in _NOT_NAMES and all(c.isascii() and (c.isalnum() or c in "_.") for c in name) \
        and name[0].isalpha()
    return name if plain else string_text(name)
