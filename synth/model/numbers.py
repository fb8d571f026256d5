"""Numbers and poles as the model file and the design record write them.

Every file synth writes and reads again (the design record, the report's lines) spells a number
so that any YAML 1.1 or 1.2 reader reads it back as the same double; this module is that spelling,
below the stages that write (the design, the report).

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
