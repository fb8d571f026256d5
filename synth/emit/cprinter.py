"""SymPy -> C99 expression text for firmware, in double or float32.

Small integer powers become multiplications (never `pow`), halves become
`sqrt`, every literal is a real literal of the chosen type (`1.5f` in
float32, so no double promotion), and the math functions take their `f`
forms in float32.  Symbols print through a name map prepared by the emitter.

Example:
    >>> import sympy
    >>> from synth.model.expressions import symbol
    >>> x, y = symbol("x"), symbol("y")
    >>> CPrinter({x: "x", y: "y"}, "float").doprint(3*x**2/(y + 1) + sympy.sqrt(y))
    '3.0f*(x*x)/(y + 1.0f) + sqrtf(y)'
"""
from __future__ import annotations

import math
import re
from typing import Mapping

import numpy as np
import sympy
from sympy.printing.c import C99CodePrinter

MATH = {"exp": "exp", "log": "log", "sin": "sin", "cos": "cos", "tan": "tan", "atan": "atan",
        "atan2": "atan2", "sinh": "sinh", "cosh": "cosh", "tanh": "tanh", "asin": "asin",
        "acos": "acos"}
MAX_MUL_POWER = 8
#: C keywords and names from <math.h>/<stdlib.h> a local must not take.
C_RESERVED = frozenset("""auto break case char const continue default do double else enum extern
float for goto if inline int long register restrict return short signed sizeof static struct
switch typedef union unsigned void volatile while _Bool _Complex _Imaginary bool true false
exp log sin cos tan atan atan2 sinh cosh tanh sqrt pow fabs floor ceil round fmin fmax fmod
y0 y1 yn j0 j1 jn gamma lgamma tgamma erf erfc expm1 log1p log2 log10 cbrt hypot trunc rint
abs labs div ldiv rand exit free malloc calloc realloc signal raise time clock index isnan
isinf isfinite signbit nan NAN INFINITY HUGE_VAL errno assert main p x u ref dist status sum
copysign""".split())
C_RESERVED = C_RESERVED | {n + "f" for n in C_RESERVED if n.islower() and len(n) > 2}


def c_name(name: str) -> str:
    """A C local name for a model name (unchanged unless C or math.h claims it).

    Example:
        >>> c_name("V_A"), c_name("gamma")
        ('V_A', 'gamma__')
    """
    return name + "__" if name in C_RESERVED else name


class LiteralRangeError(ValueError):
    """A constant that the chosen C real type cannot represent (non-finite there)."""


def real_literal(value: float, real: str) -> str:
    """A C floating literal of the real type: always has a '.' or exponent.

    Example:
        >>> real_literal(2, "double"), real_literal(0.1, "float")
        ('2.0', '0.1f')
    """
    try:
        as_float = float(value)
    except OverflowError:
        as_float = math.inf
    with np.errstate(over="ignore"):
        text = repr(as_float) if real == "double" else str(np.float32(as_float))
    if text in ("inf", "-inf", "nan"):
        raise LiteralRangeError(f"the constant {value:.6g} is outside the range of C {real}")
    if "." not in text and "e" not in text:
        text += ".0"
    return text + ("f" if real == "float" else "")


_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_LITERAL = re.compile(r"[0-9][0-9.]*(e[+-]?[0-9]+)?f?")


def is_atomic(text: str) -> bool:
    """True for C text that no operator can regroup: a name, a non-negative literal,
    a call `f(...)` or a group `(...)` whose parentheses enclose all of it.

    Example:
        >>> is_atomic("x1"), is_atomic("2.5e-3f"), is_atomic("exp(x)"), is_atomic("(a) + (b)")
        (True, True, True, False)
    """
    if _NAME.fullmatch(text) or _LITERAL.fullmatch(text):
        return True
    head = _NAME.match(text)
    rest = text[head.end():] if head else text
    if not rest.startswith("("):
        return False
    depth = 0
    for k, ch in enumerate(rest):
        depth += {"(": 1, ")": -1}.get(ch, 0)
        if depth == 0:
            return k == len(rest) - 1
    return False


class CopySign(sympy.Function):
    """|x| with the sign of y, as C's copysign; only ever built by the printer."""
    nargs = 2


class CPrinter(C99CodePrinter):
    """C99 printer with synth's conventions; `names` maps every SymPy symbol to C text."""

    def __init__(self, names: Mapping[sympy.Symbol, str], real: str = "double"):
        super().__init__({"strict": False})
        self.names = names
        self.real = real
        self.suffix = "f" if real == "float" else ""

    def lit(self, value: float) -> str:
        return real_literal(value, self.real)

    def _print_CopySign(self, expr):
        return f"copysign{self.suffix}({self._print(expr.args[0])}, {self._print(expr.args[1])})"

    def _print_Symbol(self, expr):
        try:
            return self.names[expr]
        except KeyError:
            raise KeyError(f"no C name for symbol {expr}") from None

    def _print_Integer(self, expr):
        return self.lit(int(expr))

    _print_Zero = _print_One = _print_NegativeOne = _print_Integer

    def _print_Rational(self, expr):
        return self.lit(float(expr))

    _print_Half = _print_Rational

    def _print_Float(self, expr):
        return self.lit(float(expr))

    def _print_Pi(self, expr):
        return self.lit(float(sympy.pi))

    def _print_Exp1(self, expr):
        return self.lit(float(sympy.E))

    # Arithmetic is printed with explicit parentheses: every operand whose text is
    # not atomic (a name, a non-negative literal, a call or a fully parenthesized
    # group) is wrapped, so C's precedence can never regroup what SymPy meant.

    def _operand(self, expr) -> str:
        """`expr` as an operand of *, / or a power: parenthesized unless atomic."""
        text = self._print(expr)
        return text if is_atomic(text) else f"({text})"

    def _repeat(self, base, n: int) -> str:
        b = self._operand(base)
        return b if n == 1 else "(" + "*".join([b] * n) + ")"

    def _print_Pow(self, expr):
        base, exp = expr.base, expr.exp
        if base == sympy.E:
            return f"exp{self.suffix}({self._print(exp)})"
        one = self.lit(1)
        if exp.is_Integer and 0 < exp <= MAX_MUL_POWER:
            return self._repeat(base, int(exp))
        if exp.is_Integer and -MAX_MUL_POWER <= exp < 0:
            return f"({one}/{self._repeat(base, int(-exp))})"
        if exp.is_Rational and exp.q == 2 and abs(exp.p) <= 2 * MAX_MUL_POWER + 1:
            root = f"sqrt{self.suffix}({self._print(base)})"
            whole = abs(exp.p) // 2
            value = root if whole == 0 else f"({self._repeat(base, whole)}*{root})"
            return value if exp > 0 else f"({one}/{value})"
        return f"pow{self.suffix}({self._print(base)}, {self._print(exp)})"

    def _signed_power(self, factors: list) -> list:
        """sign(a)*|a|**k (k > 0) is copysign(|a|**k, a): equal everywhere, and branch-free."""
        for s in [f for f in factors if isinstance(f, sympy.sign)]:
            arg = s.args[0]
            for f in factors:
                if (f.is_Pow and isinstance(f.base, sympy.Abs) and f.exp.is_positive
                        and f.base.args[0] in (arg, -arg)):
                    rest = [g for g in factors if g is not s and g is not f]
                    return rest + [CopySign(f, arg)]
        return factors

    def _print_Mul(self, expr):
        coeff, factors = expr.as_coeff_mul()
        factors = self._signed_power(list(factors))
        sign = ""
        if coeff < 0:
            sign, coeff = "-", -coeff
        num, den = [], []
        for f in factors:
            if f.is_Pow and f.exp.is_Rational and f.exp.is_negative and f.base != sympy.E:
                den.append(sympy.Pow(f.base, -f.exp))
            else:
                num.append(f)
        parts = ([] if coeff == 1 else [self._print(coeff)]) + [self._operand(f) for f in num]
        text = "*".join(parts) if parts else self.lit(1)
        if den:
            dens = [self._operand(d) for d in den]
            text += "/" + (dens[0] if len(dens) == 1 else "(" + "*".join(dens) + ")")
        return sign + text

    def _print_Add(self, expr, order=None):
        out = []
        for term in self._as_ordered_terms(expr, order=order):
            text = self._print(term)
            negative = text.startswith("-") and (term.is_Mul or term.is_Number)
            if negative:
                text = text[1:]
            if not (term.is_Mul or term.is_Number or is_atomic(text)):
                text = f"({text})"
            out.append(("- " if negative else "+ ") + text)
        first = out[0]
        return (("-" + first[2:]) if first.startswith("-") else first[2:]) + \
            "".join(" " + t for t in out[1:])

    def _print_Function(self, expr):
        name = type(expr).__name__
        if name in MATH:
            args = ", ".join(self._print(a) for a in expr.args)
            return f"{MATH[name]}{self.suffix}({args})"
        raise NotImplementedError(f"no C translation for function {name}")

    for _name in MATH:
        locals()[f"_print_{_name}"] = _print_Function
    del _name

    def _print_Abs(self, expr):
        return f"fabs{self.suffix}({self._print(expr.args[0])})"

    def _print_sign(self, expr):
        return f"synth__sign({self._print(expr.args[0])})"

    def _print_Piecewise(self, expr):
        *pieces, (last, _) = expr.args
        text = self._print(last)
        for value, cond in reversed(pieces):
            text = f"({self._print(cond)} ? {self._print(value)} : {text})"
        return text

    def _print_Relational(self, expr):
        return f"({self._print(expr.lhs)} {expr.rel_op} {self._print(expr.rhs)})"

    def _print_And(self, expr):
        return "(" + " && ".join(self._print(a) for a in expr.args) + ")"

    def _print_Or(self, expr):
        return "(" + " || ".join(self._print(a) for a in expr.args) + ")"

    def _print_ITE(self, expr):
        cond, then, other = (self._print(a) for a in expr.args)
        return f"({cond} ? {then} : {other})"

    def _print_Not(self, expr):
        return f"(!{self._print(expr.args[0])})"

    def _print_BooleanTrue(self, expr):
        return "1"

    def _print_BooleanFalse(self, expr):
        return "0"
