"""SymPy -> C99 expression text for firmware, in double or float32.

Small integer powers become multiplications (never `pow`), halves become
`sqrt`, every literal is a real literal of the chosen type (`1.5f` in
float32, so no double promotion), and the math functions take their `f`
forms in float32.  Symbols print through a name map prepared by the emitter.

Example:
    >>> import sympy
    >>> from synth.expressions import symbol
    >>> x, y = symbol("x"), symbol("y")
    >>> CPrinter({x: "x", y: "y"}, "float").doprint(3*x**2/(y + 1) + sympy.sqrt(y))
    '3.0f*(x*x)/(y + 1.0f) + sqrtf(y)'
"""
from __future__ import annotations

from typing import Mapping

import numpy as np
import sympy
from sympy.printing.c import C99CodePrinter
from sympy.printing.precedence import PRECEDENCE, precedence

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


def real_literal(value: float, real: str) -> str:
    """A C floating literal of the real type: always has a '.' or exponent.

    Example:
        >>> real_literal(2, "double"), real_literal(0.1, "float")
        ('2.0', '0.1f')
    """
    text = repr(float(value)) if real == "double" else str(np.float32(value))
    if text in ("inf", "-inf", "nan"):
        raise ValueError(f"non-finite literal {value}")
    if "." not in text and "e" not in text:
        text += ".0"
    return text + ("f" if real == "float" else "")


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

    def _print_Pow(self, expr):
        base, exp = expr.base, expr.exp
        if base == sympy.E:
            return f"exp{self.suffix}({self._print(exp)})"
        b = self.parenthesize(base, PRECEDENCE["Mul"] + 1)
        if exp.is_Integer and 0 < exp <= MAX_MUL_POWER:
            return "(" + "*".join([b] * int(exp)) + ")" if exp > 1 else b
        if exp.is_Integer and -MAX_MUL_POWER <= exp < 0:
            return f"({self.lit(1)}/{self._print(base ** -exp)})"
        if exp == sympy.S.Half:
            return f"sqrt{self.suffix}({self._print(base)})"
        if exp == -sympy.S.Half:
            return f"({self.lit(1)}/sqrt{self.suffix}({self._print(base)}))"
        if exp.is_Rational and exp.q == 2 and 0 < exp.p <= 2 * MAX_MUL_POWER + 1:
            whole = sympy.Integer(exp.p // 2)
            return f"({self._print(base ** whole)}*sqrt{self.suffix}({self._print(base)}))"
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
                den.append(f.base ** -f.exp)
            else:
                num.append(f)
        prec = PRECEDENCE["Mul"]
        parts = ([] if coeff == 1 else [self._print(coeff)]) + [self.parenthesize(f, prec) for f in num]
        text = "*".join(parts) if parts else self.lit(1)
        if den:
            d = sympy.Mul(*den)
            dtext = self._print(d)
            if len(den) > 1 or precedence(d) <= prec or dtext.startswith("-"):
                dtext = f"({dtext})"
            text = f"{text}/{dtext}"
        return sign + text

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
