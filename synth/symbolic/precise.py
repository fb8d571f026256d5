"""CasADi SX functions evaluated in 30-digit arithmetic (mpmath): numbers that no machine changes.

Some numbers of the analysis go into the manifest and the report (the zero dynamics' equilibria
and eigenvalues), so they must not depend on the CPU, libm or BLAS that computes them.
`PreciseFunction(f)` runs the algorithm of an SX function -- the very instructions CasADi would
run in double, Jacobians and branch selections included -- in mpmath at DIGITS significant
digits, whose arithmetic and elementary functions are computed on integers: the same result on
every machine.  C's semantics are kept where mpmath's differ: a square root or logarithm of a
negative number, or a power that would be complex, is NaN; comparisons with NaN are false.

Example:
    >>> import casadi as ca
    >>> x = ca.SX.sym("x")
    >>> f = PreciseFunction(ca.Function("f", [x], [ca.if_else(x >= 0, ca.sqrt(x), -x), ca.exp(x) - 1]))
    >>> [mpmath.nstr(v[0], 20) for v in f([[2]])]
    ['1.4142135623730950488', '6.3890560989306502272']
"""
from __future__ import annotations

import casadi as ca
import mpmath

#: significant digits of every evaluation
DIGITS = 30

_NAN = mpmath.mpf("nan")


def _isnan(v) -> bool:
    return mpmath.isnan(v)


def _sqrt(v):
    return _NAN if _isnan(v) or v < 0 else mpmath.sqrt(v)


def _log(v):
    if _isnan(v) or v < 0:
        return _NAN
    return -mpmath.inf if v == 0 else mpmath.log(v)


def _pow(b, e):
    if _isnan(b) or _isnan(e):
        return _NAN
    if b < 0 and not mpmath.isint(e):
        return _NAN
    if b == 0:
        return mpmath.inf if e < 0 else (mpmath.mpf(1) if e == 0 else mpmath.mpf(0))
    out = mpmath.power(b, e)
    return out.real if isinstance(out, mpmath.mpc) else out


def _sign(v):
    if _isnan(v):
        return _NAN
    return mpmath.mpf(1) if v > 0 else mpmath.mpf(-1) if v < 0 else mpmath.mpf(0)


def _div(a, b):
    if _isnan(a) or _isnan(b):
        return _NAN
    if b == 0:      # mpmath has no signed zero: the sign of the quotient is the numerator's
        return _NAN if a == 0 else mpmath.inf * _sign(a)
    return a / b


def _flag(b: bool):
    return mpmath.mpf(1) if b else mpmath.mpf(0)


def _safe(fn):
    def wrapped(*args):
        if any(_isnan(a) for a in args):
            return _NAN
        try:
            out = fn(*args)
        except (ValueError, ZeroDivisionError, OverflowError):
            return _NAN
        return out.real if isinstance(out, mpmath.mpc) and out.imag == 0 else (
            _NAN if isinstance(out, mpmath.mpc) else out)
    return wrapped


_UNARY = {
    ca.OP_ASSIGN: lambda a: a, ca.OP_NEG: lambda a: -a, ca.OP_EXP: _safe(mpmath.exp), ca.OP_LOG: _log,
    ca.OP_SQRT: _sqrt, ca.OP_SQ: lambda a: a * a, ca.OP_TWICE: lambda a: 2 * a,
    ca.OP_SIN: _safe(mpmath.sin), ca.OP_COS: _safe(mpmath.cos), ca.OP_TAN: _safe(mpmath.tan),
    ca.OP_ASIN: _safe(lambda a: mpmath.asin(a) if -1 <= a <= 1 else _NAN),
    ca.OP_ACOS: _safe(lambda a: mpmath.acos(a) if -1 <= a <= 1 else _NAN), ca.OP_ATAN: _safe(mpmath.atan),
    ca.OP_NOT: lambda a: _flag(not a) if not _isnan(a) else _flag(False), ca.OP_FLOOR: _safe(mpmath.floor),
    ca.OP_CEIL: _safe(mpmath.ceil), ca.OP_FABS: lambda a: abs(a), ca.OP_SIGN: _sign,
    ca.OP_ERF: _safe(mpmath.erf), ca.OP_INV: lambda a: _div(mpmath.mpf(1), a), ca.OP_SINH: _safe(mpmath.sinh),
    ca.OP_COSH: _safe(mpmath.cosh), ca.OP_TANH: _safe(mpmath.tanh), ca.OP_ASINH: _safe(mpmath.asinh),
    ca.OP_ACOSH: _safe(lambda a: mpmath.acosh(a) if a >= 1 else _NAN),
    ca.OP_ATANH: _safe(lambda a: mpmath.atanh(a) if -1 < a < 1 else _NAN),
    ca.OP_LOG1P: _safe(lambda a: mpmath.log1p(a) if a > -1 else _NAN), ca.OP_EXPM1: _safe(mpmath.expm1),
}
_BINARY = {
    ca.OP_ADD: lambda a, b: a + b, ca.OP_SUB: lambda a, b: a - b, ca.OP_MUL: lambda a, b: a * b,
    ca.OP_DIV: _div, ca.OP_POW: _pow, ca.OP_CONSTPOW: _pow,
    ca.OP_LT: lambda a, b: _flag(not (_isnan(a) or _isnan(b)) and a < b),
    ca.OP_LE: lambda a, b: _flag(not (_isnan(a) or _isnan(b)) and a <= b),
    ca.OP_EQ: lambda a, b: _flag(not (_isnan(a) or _isnan(b)) and a == b),
    ca.OP_NE: lambda a, b: _flag(_isnan(a) or _isnan(b) or a != b),
    ca.OP_AND: lambda a, b: _flag(bool(a) and bool(b)), ca.OP_OR: lambda a, b: _flag(bool(a) or bool(b)),
    ca.OP_FMOD: _safe(mpmath.fmod), ca.OP_COPYSIGN: lambda a, b: -abs(a) if b < 0 else abs(a),
    # as C: a false condition gives 0 whatever the value (a NaN value included)
    ca.OP_IF_ELSE_ZERO: lambda c, v: v if (not _isnan(c) and c != 0) else mpmath.mpf(0),
    ca.OP_FMIN: lambda a, b: b if _isnan(a) else a if _isnan(b) else min(a, b),
    ca.OP_FMAX: lambda a, b: b if _isnan(a) else a if _isnan(b) else max(a, b),
    ca.OP_ATAN2: _safe(mpmath.atan2), ca.OP_HYPOT: _safe(mpmath.hypot),
}


class PreciseFunction:
    """`f(inputs) -> outputs` of an SX function in mpmath (lists of mpf, one per dense entry)."""

    def __init__(self, function: ca.Function):
        if not function.is_a("SXFunction"):
            function = function.expand()
        self.function = function
        self.program = []
        for k in range(function.n_instructions()):
            op = function.instruction_id(k)
            if op not in _UNARY and op not in _BINARY and op not in (ca.OP_CONST, ca.OP_INPUT, ca.OP_OUTPUT):
                raise ValueError(f"operation {op} of {function.name()} has no precise evaluation")
            const = mpmath.mpf(function.instruction_constant(k)) if op == ca.OP_CONST else None
            self.program.append((op, tuple(function.instruction_input(k)), tuple(function.instruction_output(k)),
                                 const))
        self.sizes_in = [function.nnz_in(i) for i in range(function.n_in())]
        self.shapes_out = [function.sparsity_out(i) for i in range(function.n_out())]

    def __call__(self, inputs):
        """Outputs as lists of mpf (dense, column-major) for inputs given as sequences of numbers."""
        with mpmath.workdps(DIGITS):
            args = [[mpmath.mpf(v) for v in values] for values in inputs]
            work: dict[int, object] = {}
            out = [[mpmath.mpf(0)] * sp.numel() for sp in self.shapes_out]
            rows = [sp.row() for sp in self.shapes_out]
            cols = [sp.get_col() for sp in self.shapes_out]
            for op, i, o, const in self.program:
                if op == ca.OP_CONST:
                    work[o[0]] = const
                elif op == ca.OP_INPUT:
                    work[o[0]] = args[i[0]][i[1]]
                elif op == ca.OP_OUTPUT:
                    k, nz = o
                    out[k][cols[k][nz] * self.shapes_out[k].size1() + rows[k][nz]] = work[i[0]]
                elif op in _BINARY:
                    work[o[0]] = _BINARY[op](work[i[0]], work[i[1]])
                else:
                    work[o[0]] = _UNARY[op](work[i[0]])
            return out
