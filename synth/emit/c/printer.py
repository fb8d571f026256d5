"""SymPy -> C99 expression text for firmware, in double or float32.

Small integer powers become multiplications (never `pow`), halves become
`sqrt`, every literal is a real literal of the chosen type (`1.5f` in
float32, so no double promotion), and the math functions take their `f`
forms in float32.  Symbols print through a name map prepared by the emitter.

No operation can raise a floating-point exception on a value outside its
domain: a divisor that is not a constant is tested first (`synth__div`),
`sqrt`, `log` and `pow` of arguments that can leave their real domain are
guarded (`synth__sqrt`, ...), each giving a quiet NaN that the law reports as
a domain error, and ordered comparisons use C99's quiet macros (`isless`).

Example:
    >>> import sympy
    >>> from synth.model.expressions import symbol
    >>> x, y = symbol("x"), symbol("y")
    >>> CPrinter({x: "x", y: "y"}, "float").doprint(3*x**2/(y + 1) + sympy.sqrt(y))
    'synth__div(3.0f*(x*x), y + 1.0f) + synth__sqrt(y)'
    >>> CPrinter({x: "x"}, "double").doprint(x**2/3 + sympy.sqrt(x**2 + 1))
    '0.3333333333333333*(x*x) + sqrt((x*x) + 1.0)'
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
        "acos": "acos", "erfc_": "erfc"}
MAX_MUL_POWER = 8
#: the largest finite float32 value (C's FLT_MAX)
FLT_MAX = float(np.finfo(np.float32).max)
#: C99 comparison macros that do not raise FE_INVALID on NaN
QUIET = {"<": "isless", "<=": "islessequal", ">": "isgreater", ">=": "isgreaterequal"}
#: guarded operations the printer may call (defined by templates/c_guards.j2 where used)
GUARDS = ("synth__div", "synth__sqrt", "synth__sqrt_near", "synth__log", "synth__pow", "synth__sign")
_MATH_FUNCTIONS = """acos asin atan atan2 cos sin tan acosh asinh atanh cosh sinh tanh exp exp2 expm1 frexp
ilogb ldexp log log10 log1p log2 logb modf scalbn scalbln cbrt fabs hypot pow sqrt erf erfc lgamma tgamma
ceil floor nearbyint rint lrint llrint round lround llround trunc fmod remainder remquo copysign nan
nextafter nexttoward fdim fmax fmin fma y0 y1 yn j0 j1 jn gamma drem finite significand exp10 pow10 sincos
isinf isnan""".split()
#: Identifiers a model name must not become in C: C99/C11/C23 and C++ keywords; everything <math.h>
#: declares or defines (C99 7.12, POSIX M_* constants, SVID/glibc extras, with f/l variants); common
#: macros and types of the standard headers firmware includes next to ours; the generated code's own
#: parameter names.  A model name in this set is renamed by appending "__" (model names never contain
#: "__", generated locals start with "synth__").
C_RESERVED = frozenset("""auto break case char const continue default do double else enum extern
float for goto if inline int long register restrict return short signed sizeof static struct
switch typedef union unsigned void volatile while _Bool _Complex _Imaginary bool true false
_Alignas _Atomic _Generic _Noreturn _Static_assert _Thread_local alignas alignof static_assert
thread_local noreturn nullptr typeof typeof_unqual constexpr complex imaginary I
and and_eq asm bitand bitor catch class compl concept consteval constinit co_await co_return co_yield
decltype delete explicit export friend mutable namespace new noexcept not not_eq operator or or_eq
private protected public reinterpret_cast requires static_cast dynamic_cast const_cast template this
throw try typeid typename using virtual wchar_t xor xor_eq char8_t char16_t char32_t
HUGE_VAL HUGE_VALF HUGE_VALL INFINITY NAN FP_INFINITE FP_NAN FP_NORMAL FP_SUBNORMAL FP_ZERO
FP_FAST_FMA FP_FAST_FMAF FP_FAST_FMAL FP_ILOGB0 FP_ILOGBNAN FP_INT_UPWARD FP_INT_DOWNWARD
FP_INT_TOWARDZERO FP_INT_TONEARESTFROMZERO FP_INT_TONEAREST MATH_ERRNO MATH_ERREXCEPT math_errhandling
fpclassify isfinite isnormal signbit isgreater isgreaterequal isless islessequal islessgreater
isunordered iscanonical issignaling issubnormal iszero float_t double_t signgam
M_E M_LOG2E M_LOG10E M_LN2 M_LN10 M_PI M_PI_2 M_PI_4 M_1_PI M_2_PI M_2_SQRTPI M_SQRT2 M_SQRT1_2
M_El M_LOG2El M_LOG10El M_LN2l M_LN10l M_PIl M_PI_2l M_PI_4l M_1_PIl M_2_PIl M_2_SQRTPIl M_SQRT2l
M_SQRT1_2l MAXFLOAT HUGE DOMAIN SING OVERFLOW UNDERFLOW TLOSS PLOSS X_TLOSS exception matherr
FE_DIVBYZERO FE_INEXACT FE_INVALID FE_OVERFLOW FE_UNDERFLOW FE_ALL_EXCEPT FE_DOWNWARD FE_TONEAREST
FE_TOWARDZERO FE_UPWARD FE_DFL_ENV fenv_t fexcept_t
errno EDOM ERANGE EILSEQ NULL EOF BUFSIZ FILE stdin stdout stderr size_t ptrdiff_t max_align_t
offsetof assert CHAR_BIT INT_MAX INT_MIN UINT_MAX LONG_MAX LONG_MIN SIZE_MAX FLT_MAX FLT_MIN
FLT_EPSILON DBL_MAX DBL_MIN DBL_EPSILON int8_t int16_t int32_t int64_t uint8_t uint16_t uint32_t
uint64_t intptr_t uintptr_t intmax_t uintmax_t
abs labs div ldiv rand exit free malloc calloc realloc signal raise time clock index main
p x u ref dist status sum derived d xdot y""".split())
C_RESERVED = C_RESERVED | set(_MATH_FUNCTIONS) | {f + s for f in _MATH_FUNCTIONS for s in ("f", "l")}


def c_name(name: str) -> str:
    """A C local name for a model name (unchanged unless C or math.h claims it).

    Example:
        >>> c_name("V_A"), c_name("gamma")
        ('V_A', 'gamma__')
    """
    return name + "__" if name in C_RESERVED else name


def limit_literals(lo: float | None, hi: float | None, fallback: float, real: str) -> tuple[str | None, str | None, str]:
    """C literals of an input's limits, rounded inward, and its fallback value within them.

    With float, 0.1 is 0.100000001490116; as a maximum it must not let u
    exceed the declared 0.1, so the limit is the next float toward the inside.

    Example:
        >>> limit_literals(-0.1, 0.1, 0.0, "float")
        ('-0.099999994f', '0.099999994f', '0.0f')
        >>> limit_literals(-0.1, 0.1, 0.0, "double")
        ('-0.1', '0.1', '0.0')
    """
    if real == "double":
        lit = lambda v: None if v is None else real_literal(v, real)  # noqa: E731
        return lit(lo), lit(hi), real_literal(fallback, real)
    f32 = np.float32
    lo_f = None if lo is None else f32(lo)
    hi_f = None if hi is None else f32(hi)
    if lo_f is not None and float(lo_f) < lo:
        lo_f = np.nextafter(lo_f, f32(np.inf))
    if hi_f is not None and float(hi_f) > hi:
        hi_f = np.nextafter(hi_f, f32(-np.inf))
    fb = f32(fallback)
    if lo_f is not None and fb < lo_f:
        fb = lo_f
    if hi_f is not None and fb > hi_f:
        fb = hi_f
    lit = lambda v: None if v is None else real_literal(float(v), real)  # noqa: E731
    return lit(lo_f), lit(hi_f), lit(fb)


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
#: a field of the params struct, read in place: p->m_ta, p->derived[3]
_FIELD = re.compile(r"p->[A-Za-z_][A-Za-z0-9_]*(\[[0-9]+\])?")
_LITERAL = re.compile(r"[0-9][0-9.]*(e[+-]?[0-9]+)?f?")


def is_atomic(text: str) -> bool:
    """True for C text that no operator can regroup: a name, a non-negative literal,
    a call `f(...)` or a group `(...)` whose parentheses enclose all of it.

    Example:
        >>> is_atomic("x1"), is_atomic("2.5e-3f"), is_atomic("exp(x)"), is_atomic("(a) + (b)")
        (True, True, True, False)
    """
    if _NAME.fullmatch(text) or _LITERAL.fullmatch(text) or _FIELD.fullmatch(text):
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


def used_guards(source: str) -> tuple[str, ...]:
    """The guarded operations (GUARDS) that generated C text calls."""
    return tuple(g for g in GUARDS if g + "(" in source)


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

    def _print_SqrtNear(self, expr):
        return f"synth__sqrt_near({self._print(expr.args[0])}, {self._print(expr.args[1])})"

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
            return self._divide(one, self._repeat(base, int(-exp)), base)
        if exp.is_Rational and exp.q == 2 and abs(exp.p) <= 2 * MAX_MUL_POWER + 1:
            sqrt = f"sqrt{self.suffix}" if base.is_nonnegative else "synth__sqrt"
            root = f"{sqrt}({self._print(base)})"
            whole = abs(exp.p) // 2
            value = root if whole == 0 else f"({self._repeat(base, whole)}*{root})"
            return value if exp > 0 else self._divide(one, value, base)
        plain = base.is_positive or (base.is_nonnegative and exp.is_nonnegative) or \
            (exp.is_Integer and exp > 0)
        power = f"pow{self.suffix}" if plain else "synth__pow"
        return f"{power}({self._print(base)}, {self._print(exp)})"

    def _divide(self, num: str, den: str, den_expr) -> str:
        """num / den; a divisor that can be zero is tested first (synth__div: a quiet NaN, no trap)."""
        if den_expr.is_number:
            return f"({num}/{den})"
        if den.startswith("(") and is_atomic(den):
            den = den[1:-1]
        return f"synth__div({num}, {den})"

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
            divisor = dens[0] if len(dens) == 1 else "(" + "*".join(dens) + ")"
            if all(d.is_number for d in den):
                text += "/" + divisor
            else:
                text = self._divide(text, divisor, sympy.Mul(*den))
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

    def _print_log(self, expr):
        arg = expr.args[0]
        log = f"log{self.suffix}" if arg.is_positive else "synth__log"
        return f"{log}({self._print(arg)})"

    def _print_Function(self, expr):
        name = type(expr).__name__
        if name in MATH:
            args = ", ".join(self._print(a) for a in expr.args)
            return f"{MATH[name]}{self.suffix}({args})"
        raise NotImplementedError(f"no C translation for function {name}")

    for _name in MATH:
        if _name != "log":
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
        """Ordered comparisons as C99's quiet macros (isless, ...): a NaN operand gives false
        without raising FE_INVALID, where `<` would trap on a target with exceptions enabled."""
        lhs, rhs = self._print(expr.lhs), self._print(expr.rhs)
        if expr.rel_op in QUIET:   # != 0: essentially Boolean where it controls an if (MISRA 14.4)
            return f"({QUIET[expr.rel_op]}({lhs}, {rhs}) != 0)"
        return f"({lhs} {expr.rel_op} {rhs})"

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
