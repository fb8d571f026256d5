"""Differential test of the C printer and the CasADi translation on random expression trees.

Independent of the model zoo: hypothesis draws expressions over the whole
whitelist (tests/trees.py), they are parsed like model files, printed to C
through the emitter's own statement planner (CSE and temporaries included),
compiled with the strict flags in double and float32, and compared at random
points with SymPy's NumPy evaluation of the same expression.  A point is
compared only where that evaluation is trustworthy: finite, and agreeing with
the same evaluation in extended precision (no catastrophic cancellation).
"""
from __future__ import annotations

import ctypes
import subprocess
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import sympy
from hypothesis import given
from hypothesis import strategies as st

from synth.symbolic.casadi_bridge import Translator
from synth.emit.c.code import guard_source
from synth.emit.c.printer import CPrinter, LiteralRangeError, used_guards
from synth.emit.c.statements import Scope
from synth.errors import ExpressionError
from sympy.printing.numpy import NumPyPrinter

from synth.model.expressions import not_real_reason, parse_expression, symbol

from helpers import FLOAT_STRICT, STRICT, fuzz_settings
from trees import VARIABLES, trees

SYMS = [symbol(v) for v in VARIABLES]
NAMES = {v: s for v, s in zip(VARIABLES, SYMS)}
POINTS = 8
BATCH = 250
_MODULES = [{"sign": np.sign, "Abs": np.abs}, "numpy"]


def parsed(texts):
    """(text, expression) for every tree the parser accepts as a finite real expression."""
    out = []
    for text in texts:
        try:
            expr = parse_expression(text, NAMES)
        except ExpressionError:
            continue
        if isinstance(expr, sympy.Expr) and not_real_reason(expr) is None:  # as the model checks
            out.append((text, expr))
    return out


def c_source(exprs, real: str, syms) -> str:
    """One C function per expression (printed like the emitter does) and a loop over points."""
    zero, one = ("0.0f", "1.0f") if real == "float" else ("0.0", "1.0")
    lines = []
    for k, expr in enumerate(exprs):
        scope = Scope(CPrinter({s: str(s) for s in syms}, real), "real_t", indent=1)
        try:
            scope.assign([("*out", expr)], [False])
        except LiteralRangeError:  # a constant beyond float32: the emitter refuses such models
            scope.lines = ["    *out = NAN;"]
        lines.append(f"static void f{k}(const real_t *in, real_t *out)")
        lines.append("{")
        for j, s in enumerate(syms):
            lines.append(f"    const real_t {s} = in[{j}];")
            lines.append(f"    (void){s};")
        lines.extend(scope.lines)
        lines.append("}")
    head = ["#include <math.h>", f"typedef {real} real_t;",
            guard_source("real_t", real, used_guards("\n".join(lines))),
            "void eval_all(int np, const real_t *pts, real_t *out);"]
    lines = head + lines
    lines.append("typedef void (*fn_t)(const real_t *, real_t *);")
    lines.append("static const fn_t table[] = {" + ", ".join(f"f{k}" for k in range(len(exprs))) + "};")
    lines.append(f"""void eval_all(int np, const real_t *pts, real_t *out)
{{
    int f;
    int p;
    for (f = 0; f < {len(exprs)}; ++f) {{
        for (p = 0; p < np; ++p) {{
            table[f](pts + {len(syms)} * p, out + f * np + p);
        }}
    }}
}}""")
    return "\n".join(lines) + "\n"


def run_c(exprs, points: np.ndarray, real: str, syms=SYMS) -> np.ndarray:
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "trees.c"
        src.write_text(c_source(exprs, real, syms))
        lib = Path(tmp) / "trees.so"
        flags = STRICT + (FLOAT_STRICT if real == "float" else [])
        proc = subprocess.run(["gcc", *flags, "-O0", "-shared", "-fPIC", str(src), "-o", str(lib), "-lm"],
                              capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr[:3000]
        dll = ctypes.CDLL(str(lib))
        dtype = np.float64 if real == "double" else np.float32
        pts = np.ascontiguousarray(points, dtype=dtype)
        out = np.zeros((len(exprs), len(points)), dtype=dtype)
        dll.eval_all(ctypes.c_int(len(points)), pts.ctypes.data_as(ctypes.c_void_p),
                     out.ctypes.data_as(ctypes.c_void_p))
        return out.astype(np.float64)


class _Float32Printer(NumPyPrinter):
    """NumPy code with every constant a float32, so that all of it runs in float32 like the C."""

    def _print_Float(self, expr):
        return f"float32({float(expr)!r})"

    _print_Integer = _print_Rational = _print_Float

    def _print_Pi(self, expr):
        return f"float32({float(expr)!r})"

    def _print_Pow(self, expr, rational=False):
        if expr.exp.is_Integer:   # integer powers stay exact (x**3, not x**float32(3))
            return f"({self._print(expr.base)})**({int(expr.exp)})"
        return super()._print_Pow(expr, rational)


def numpy_evaluators(exprs, float32: bool = False):
    """SymPy's NumPy translation of each expression (lambdify); with `float32`, constants too."""
    fns = []
    for expr in exprs:
        # exact constants as doubles: huge integers and fractions would overflow Python's
        # int -> float conversion or make NumPy arrays of Python objects
        expr = expr.xreplace({r: sympy.Float(r) for r in expr.atoms(sympy.Rational)
                              if not r.is_Integer or abs(r) > 2**53})
        printer = _Float32Printer({"fully_qualified_modules": False, "inline": True,
                                   "allow_unknown_functions": True, "user_functions": {}}) if float32 else None
        fns.append(sympy.lambdify(SYMS, expr, modules=_MODULES, printer=printer))
    return fns


def _real(value) -> float:
    """A real number, or NaN for a complex one (Python's float powers of negatives are complex)."""
    value = complex(value)
    return value.real if value.imag == 0 else np.nan


def numpy_eval(fns, points: np.ndarray) -> np.ndarray:
    """Every evaluator at every point, computed in the points' dtype."""
    out = np.empty((len(fns), len(points)))
    for k, fn in enumerate(fns):
        with np.errstate(all="ignore"):
            try:
                value = np.asarray(fn(*points.T), dtype=points.dtype)
            except TypeError:  # np.select on a Piecewise of mixed constants: go point by point
                value = np.array([_real(fn(*row)) for row in points], dtype=points.dtype)
            out[k] = np.broadcast_to(value, (len(points),)).astype(np.float64)
    return out


def casadi_eval(exprs, points: np.ndarray) -> np.ndarray:
    x = ca.SX.sym("x", len(SYMS))
    tr = Translator({s: x[j] for j, s in enumerate(SYMS)})
    f = ca.Function("f", [x], [ca.vertcat(*[tr(e) for e in exprs])])
    return np.asarray(f.map(len(points))(points.T))


def trustworthy(ref64, ref_ext, ref_perturbed):
    """Finite, and well conditioned: the double evaluation agrees with extended precision (no
    cancellation of inputs) and with the constants perturbed by a few ulps (no cancellation of
    constants, which extended precision cannot see: they are doubles in both)."""
    with np.errstate(invalid="ignore"):
        return np.isfinite(ref64) & np.isfinite(ref_ext) & (np.abs(ref64) < 1e300) & (
            np.abs(ref64 - ref_ext) <= 1e-10 * np.abs(ref_ext)) & (
            np.abs(ref64 - ref_perturbed) <= 1e-9 * np.abs(ref64))


def perturbed(exprs, seed: int):
    """The expressions with every constant multiplied by 1 +- 4e-15."""
    rng = np.random.default_rng(seed)
    out = []
    for e in exprs:
        consts = [c for c in e.atoms(sympy.Number) if c != 0 and not (c.is_Integer and abs(c) < 10)]
        out.append(e.xreplace({c: sympy.Float(c) * (1 + rng.choice([-4e-15, 4e-15])) for c in consts}))
    return out


def ill_posed(expr, points: np.ndarray) -> np.ndarray:
    """Points where no double evaluation means anything: a sin/cos/tan argument beyond 1e6 (one
    ulp of it is a large part of a period), atan2 exactly on its branch cut (y = 0, where
    the sign of a zero decides between pi and -pi, and SymPy's rewriting changes zero signs),
    a zero divisor or a log of zero."""
    mask = np.zeros(len(points), dtype=bool)
    for f in expr.atoms(sympy.sin, sympy.cos, sympy.tan):
        arg = numpy_eval(numpy_evaluators([f.args[0]]), points)[0]
        with np.errstate(invalid="ignore"):
            mask |= ~(np.abs(arg) <= 1e6)
    for f in expr.atoms(sympy.atan2):
        mask |= numpy_eval(numpy_evaluators([f.args[0]]), points)[0] == 0
    # A divisor that is exactly zero, or log of zero: the mathematics is undefined there; IEEE's
    # limits (1/(1/0) = 0) are not it, and the C tests divisors and reports a domain error.
    divisors = [p.base for p in expr.atoms(sympy.Pow) if p.exp.is_negative and not p.base.is_number]
    divisors += [f.args[0] for f in expr.atoms(sympy.log)]
    for d in divisors:
        mask |= numpy_eval(numpy_evaluators([d]), points)[0] == 0
    return mask


def float32_constants(expr) -> bool:
    """Every constant subexpression fits float32 (NumPy folds constants in double, the C's
    float32 code does not: cosh(123.4) is finite for one and Inf for the other)."""
    for sub in sympy.preorder_traversal(expr):
        if isinstance(sub, sympy.Expr) and not sub.free_symbols and not sub.is_Rational:
            value = abs(complex(sub.evalf(20)))
            if value > 1e37 or 0 < value < 1e-37:
                return False
    return True


def close(got, ref, rtol):
    with np.errstate(invalid="ignore"):
        return np.abs(got - ref) <= rtol * np.abs(ref)


def sample_points(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-3.0, 3.0, (POINTS, len(SYMS)))
    pts[0] = [0.5, -1.25, 2.0, 3.0]
    return pts


@fuzz_settings(8)
@given(st.lists(trees, min_size=BATCH, max_size=BATCH), st.integers(0, 2**31))
def test_printed_c_and_casadi_equal_sympy_on_random_trees(texts, seed):
    texts, exprs = zip(*parsed(texts))
    points = sample_points(seed)
    c64 = run_c(exprs, points, "double")
    c32 = run_c(exprs, points, "float")
    checked = checked32 = overflows = 0
    fns = numpy_evaluators(exprs)
    refs, exts = numpy_eval(fns, points), numpy_eval(fns, points.astype(np.longdouble))
    perts = numpy_eval(numpy_evaluators(perturbed(exprs, seed)), points)
    refs32 = numpy_eval(numpy_evaluators(exprs, float32=True), points.astype(np.float32))
    cas = casadi_eval(exprs, points)
    for k, expr in enumerate(exprs):
        ref = refs[k]
        ok = trustworthy(ref, exts[k], perts[k]) & ~ill_posed(expr, points)
        checked += int(ok.sum())
        bad = ok & ~close(c64[k], ref, 1e-9)
        assert not bad.any(), (f"C (double) != SymPy for {texts[k]!r} at {points[bad][0]}: "
                               f"C {c64[k][bad][0]!r}, SymPy {ref[bad][0]!r}")
        ca_vals = cas[k]
        bad = ok & ~close(ca_vals, ref, 1e-9)
        assert not bad.any(), (f"CasADi != SymPy for {texts[k]!r} at {points[bad][0]}: "
                               f"CasADi {ca_vals[bad][0]!r}, SymPy {ref[bad][0]!r}")
        # float32: only where SymPy's own float32 evaluation is accurate; a C value that
        # is not finite there is a float32 overflow of an intermediate (counted below)
        ref32 = refs32[k]
        ok32 = ok & np.isfinite(ref32) & close(ref32, ref, 1e-4) & (np.abs(ref) < 1e30) & \
            float32_constants(expr)
        overflow = ok32 & ~np.isfinite(c32[k])
        overflows += int(overflow.sum())
        ok32 &= ~overflow
        checked32 += int(ok32.sum())
        bad = ok32 & ~close(c32[k], ref, 2e-3)
        assert not bad.any(), (f"C (float32) != SymPy for {texts[k]!r} at {points[bad][0]}: "
                               f"C {c32[k][bad][0]!r}, SymPy {ref[bad][0]!r}")
    # the comparison is not vacuous: most trees have trustworthy points
    assert len(exprs) > 0.8 * len(texts)
    assert checked > 0.4 * len(exprs) * POINTS and checked32 > 0.25 * len(exprs) * POINTS
    assert overflows < 0.05 * checked32


@pytest.mark.parametrize("text, at, value", [
    ("u/(k + x**2)", {"u": 1.0, "k": 2.0, "x": 1.0}, 1 / 3),
    ("1/(4*(k + x**2)**2)", {"k": 2.0, "x": 1.0}, 1 / 36),
    ("(k + x)**(3/2)", {"k": 2.0, "x": 2.0}, 8.0),
    ("(k + x)**(-3/2)", {"k": 2.0, "x": 2.0}, 1 / 8),
    ("1/(M + m*sin(x)**2)", {"M": 1.0, "m": 0.5, "x": 1.0}, 1 / (1 + 0.5 * np.sin(1.0) ** 2)),
])
def test_known_printer_defects_stay_fixed(text, at, value):
    """The shapes that once came out wrong (issue: C printer dropped parentheses)."""
    names = {n: symbol(n) for n in at}
    expr = parse_expression(text, names)
    got = run_c([expr], np.array([list(at.values())]), "double", list(names.values()))[0, 0]
    assert got == pytest.approx(value, rel=1e-12)
