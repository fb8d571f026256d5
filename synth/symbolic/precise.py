"""CasADi SX functions evaluated the same way on every machine.

Some numbers of the analysis go into the manifest and the report (the zero dynamics' equilibria
and eigenvalues), so they must not depend on the CPU, libm or BLAS that computes them.
`PreciseFunction(f)` runs the algorithm of an SX function -- the very instructions CasADi would
run, Jacobians and branch selections included -- instruction by instruction in Python:

- `real="double"`: in Python floats, whose + - * / and square root are IEEE 754's, correctly
  rounded and the same everywhere; every other function (exp, log, pow, the trigonometric and
  hyperbolic ones, erf) is computed by mpmath in DIGITS digits and rounded once to a double, so
  no libm is asked;
- `real="mp"`: everything in mpmath at DIGITS significant digits.

mpmath computes on integers: its results are the same on every machine.  C's semantics are kept
where Python's or mpmath's differ: division by zero gives an infinity or NaN, a square root or
logarithm of a negative number and a power that would be complex give NaN, comparisons with NaN
are false.

Example:
    >>> import casadi as ca
    >>> x = ca.SX.sym("x")
    >>> f = ca.Function("f", [x], [ca.if_else(x >= 0, ca.sqrt(x), -x), ca.exp(x) - 1, 1 / (x - 2)])
    >>> PreciseFunction(f)([[2.0]])
    [[1.4142135623730951], [6.38905609893065], [inf]]
    >>> [mpmath.nstr(v[0], 20) for v in PreciseFunction(f, "mp")([[2]])[:2]]
    ['1.4142135623730950488', '6.3890560989306502272']
"""
from __future__ import annotations

import math

import casadi as ca
import mpmath

#: significant digits of mpmath's evaluations
DIGITS = 30

_INF, _NAN = float("inf"), float("nan")


class _Double:
    """The operations on Python floats (IEEE where IEEE is exact, mpmath where a libm would be asked)."""

    @staticmethod
    def number(v):
        return float(v)

    @staticmethod
    def via_mp(fn, *args):
        if any(math.isnan(a) for a in args):
            return _NAN
        with mpmath.workdps(DIGITS):
            try:
                out = fn(*(mpmath.mpf(a) for a in args))
            except (ValueError, ZeroDivisionError, OverflowError):
                return _NAN
            if isinstance(out, mpmath.mpc):
                return float(out.real) if out.imag == 0 else _NAN
            return float(out)

    @staticmethod
    def isnan(v):
        return math.isnan(v)

    @staticmethod
    def div(a, b):
        if b == 0:
            if a == 0 or math.isnan(a):
                return _NAN
            return math.copysign(_INF, a) * math.copysign(1.0, b)
        return a / b

    @staticmethod
    def sqrt(a):
        return _NAN if math.isnan(a) or a < 0 else math.sqrt(a)   # IEEE: correctly rounded

    zero, one = 0.0, 1.0
    inf = _INF


class _Mp:
    """The operations on mpmath numbers at DIGITS digits."""

    @staticmethod
    def number(v):
        return mpmath.mpf(v)

    @staticmethod
    def via_mp(fn, *args):
        if any(mpmath.isnan(a) for a in args):
            return mpmath.nan
        try:
            out = fn(*args)
        except (ValueError, ZeroDivisionError, OverflowError):
            return mpmath.nan
        if isinstance(out, mpmath.mpc):
            return out.real if out.imag == 0 else mpmath.nan
        return out

    @staticmethod
    def isnan(v):
        return mpmath.isnan(v)

    @staticmethod
    def div(a, b):
        if b == 0:      # mpmath has no signed zero: the sign of the quotient is the numerator's
            return mpmath.nan if a == 0 or mpmath.isnan(a) else mpmath.inf * (1 if a > 0 else -1)
        return a / b

    @staticmethod
    def sqrt(a):
        return mpmath.nan if mpmath.isnan(a) or a < 0 else mpmath.sqrt(a)

    zero, one = mpmath.mpf(0), mpmath.mpf(1)
    inf = mpmath.inf


def _log(a):
    if a < 0:
        raise ValueError
    return -mpmath.inf if a == 0 else mpmath.log(a)


def _pow(b, e):
    if b < 0 and not mpmath.isint(e):
        raise ValueError
    if b == 0:
        return mpmath.inf if e < 0 else (mpmath.mpf(1) if e == 0 else mpmath.mpf(0))
    return mpmath.power(b, e)


def _limited(fn, lo, hi, open_ends=False):
    def f(a):
        if (a <= lo or a >= hi) if open_ends else (a < lo or a > hi):
            raise ValueError
        return fn(a)
    return f


#: operations that go through mpmath (none of them is correctly rounded by every libm)
_TRANSCENDENTAL = {
    ca.OP_EXP: mpmath.exp, ca.OP_LOG: _log, ca.OP_SIN: mpmath.sin, ca.OP_COS: mpmath.cos,
    ca.OP_TAN: mpmath.tan, ca.OP_ASIN: _limited(mpmath.asin, -1, 1), ca.OP_ACOS: _limited(mpmath.acos, -1, 1),
    ca.OP_ATAN: mpmath.atan, ca.OP_ERF: mpmath.erf, ca.OP_SINH: mpmath.sinh, ca.OP_COSH: mpmath.cosh,
    ca.OP_TANH: mpmath.tanh, ca.OP_ASINH: mpmath.asinh, ca.OP_ACOSH: _limited(mpmath.acosh, 1, mpmath.inf),
    ca.OP_ATANH: _limited(mpmath.atanh, -1, 1, open_ends=True), ca.OP_EXPM1: mpmath.expm1,
    ca.OP_LOG1P: _limited(mpmath.log1p, -1, mpmath.inf, open_ends=True),
    ca.OP_POW: _pow, ca.OP_CONSTPOW: _pow, ca.OP_ATAN2: mpmath.atan2, ca.OP_HYPOT: mpmath.hypot,
    ca.OP_FMOD: mpmath.fmod,
}


def _operations(r):
    """op -> function of the register values, for the real type `r` (_Double or _Mp)."""
    def flag(b):
        return r.one if b else r.zero

    def nan_in(*args):
        return any(r.isnan(a) for a in args)

    def sign(a):
        return a if r.isnan(a) else r.one if a > 0 else -r.one if a < 0 else r.zero
    ops = {
        ca.OP_ASSIGN: lambda a: a, ca.OP_NEG: lambda a: -a, ca.OP_SQRT: r.sqrt, ca.OP_SQ: lambda a: a * a,
        ca.OP_TWICE: lambda a: 2 * a, ca.OP_FABS: abs, ca.OP_SIGN: sign,
        ca.OP_NOT: lambda a: flag(not nan_in(a) and a == 0),
        ca.OP_FLOOR: lambda a: a if nan_in(a) or abs(a) == r.inf else r.number(math.floor(a)),
        ca.OP_CEIL: lambda a: a if nan_in(a) or abs(a) == r.inf else r.number(math.ceil(a)),
        ca.OP_INV: lambda a: r.div(r.one, a),
        ca.OP_ADD: lambda a, b: a + b, ca.OP_SUB: lambda a, b: a - b, ca.OP_MUL: lambda a, b: a * b,
        ca.OP_DIV: r.div,
        ca.OP_LT: lambda a, b: flag(not nan_in(a, b) and a < b),
        ca.OP_LE: lambda a, b: flag(not nan_in(a, b) and a <= b),
        ca.OP_EQ: lambda a, b: flag(not nan_in(a, b) and a == b),
        ca.OP_NE: lambda a, b: flag(nan_in(a, b) or a != b),
        ca.OP_AND: lambda a, b: flag(a != 0 and b != 0), ca.OP_OR: lambda a, b: flag(a != 0 or b != 0),
        ca.OP_COPYSIGN: lambda a, b: -abs(a) if b < 0 else abs(a),
        # as C: a false condition gives 0 whatever the value (a NaN value included)
        ca.OP_IF_ELSE_ZERO: lambda c, v: v if (not nan_in(c) and c != 0) else r.zero,
        ca.OP_FMIN: lambda a, b: b if nan_in(a) else a if nan_in(b) else min(a, b),
        ca.OP_FMAX: lambda a, b: b if nan_in(a) else a if nan_in(b) else max(a, b),
    }
    for op, fn in _TRANSCENDENTAL.items():
        ops[op] = (lambda f: lambda *args: r.via_mp(f, *args))(fn)
    return ops


_OPS = {"double": _operations(_Double), "mp": _operations(_Mp)}
_REALS = {"double": _Double, "mp": _Mp}


class PreciseFunction:
    """`f(inputs) -> outputs` of an SX function (lists of numbers, one per dense entry, column-major),
    evaluated in Python floats (`real="double"`) or mpmath (`"mp"`), the same on every machine."""

    def __init__(self, function: ca.Function, real: str = "double"):
        if not function.is_a("SXFunction"):
            function = function.expand()
        self.real = _REALS[real]
        ops = _OPS[real]
        self.program = []
        for k in range(function.n_instructions()):
            op = function.instruction_id(k)
            if op not in ops and op not in (ca.OP_CONST, ca.OP_INPUT, ca.OP_OUTPUT):
                raise ValueError(f"operation {op} of {function.name()} has no precise evaluation")
            const = self.real.number(function.instruction_constant(k)) if op == ca.OP_CONST else None
            self.program.append((op, ops.get(op), tuple(function.instruction_input(k)),
                                 tuple(function.instruction_output(k)), const))
        self.shapes_out = [function.sparsity_out(i) for i in range(function.n_out())]
        self._dense = [[col * sp.size1() + row for row, col in zip(sp.row(), sp.get_col())]
                       for sp in self.shapes_out]

    def __call__(self, inputs):
        """Outputs as lists of numbers (dense, column-major) for inputs given as sequences of numbers."""
        with mpmath.workdps(DIGITS):
            r = self.real
            args = [[r.number(v) for v in values] for values in inputs]
            work: dict[int, object] = {}
            out = [[r.zero] * sp.numel() for sp in self.shapes_out]
            for op, fn, i, o, const in self.program:
                if op == ca.OP_CONST:
                    work[o[0]] = const
                elif op == ca.OP_INPUT:
                    work[o[0]] = args[i[0]][i[1]]
                elif op == ca.OP_OUTPUT:
                    out[o[0]][self._dense[o[0]][o[1]]] = work[i[0]]
                elif len(i) == 2:
                    work[o[0]] = fn(work[i[0]], work[i[1]])
                else:
                    work[o[0]] = fn(work[i[0]])
            return out
