"""Last-bit noise in the numeric kernels, for the tests that a build does not depend on them.

`install(seed)` replaces, in this process, every floating-point kernel whose last bits differ
between machines (another CPU's SIMD path, another libm, another BLAS kernel or thread count)
by one whose result is moved by a few units in the last place, pseudo-randomly from the seed:
NumPy's transcendental ufuncs and its linear algebra and products, SciPy's matrix exponential,
special functions and least squares, Python's math module, and CasADi's numeric evaluation of a
Function.  Correctly rounded operations (+ - * / and sqrt) are left alone: IEEE 754 gives them
one result everywhere.  Run a build after `install` and compare its bytes with a build without:
any difference is a number that a machine's last bits reach.

`python tests/numeric_noise.py SEED ARGS...` runs `synth ARGS...` with the noise installed.
"""
from __future__ import annotations

import functools
import math
import sys
import threading

import numpy as np

#: units in the last place a result is moved by, at most
ULPS = 4

_NUMPY_UFUNCS = ("exp", "expm1", "log", "log1p", "log2", "log10", "sin", "cos", "tan", "arcsin", "arccos",
                 "arctan", "arctan2", "sinh", "cosh", "tanh", "arcsinh", "arccosh", "arctanh", "power",
                 "float_power", "hypot", "exp2", "cbrt")
_NUMPY_FUNCS = ("dot", "matmul", "einsum", "inner", "outer", "tensordot", "vdot", "sum", "mean", "prod",
                "cumsum", "std", "var", "poly", "roots", "polyval", "interp", "trapezoid", "convolve")
_LINALG = ("eig", "eigvals", "eigh", "eigvalsh", "svd", "solve", "inv", "pinv", "lstsq", "qr", "norm", "det",
           "slogdet", "cholesky", "matrix_power", "cond", "multi_dot")
_MATH = ("exp", "expm1", "log", "log1p", "log2", "log10", "pow", "sin", "cos", "tan", "asin", "acos", "atan",
         "atan2", "sinh", "cosh", "tanh", "asinh", "acosh", "atanh", "erf", "erfc", "gamma", "lgamma",
         "hypot", "cbrt", "exp2", "fsum")


class _Noise:
    def __init__(self, seed: int):
        self.rng = np.random.default_rng(seed)
        self.inside = threading.local()

    def __call__(self, value):
        if getattr(self.inside, "on", False):      # the noise's own arithmetic is not noisy
            return value
        self.inside.on = True
        try:
            return self._apply(value)
        finally:
            self.inside.on = False

    def _apply(self, value):
        """`value` (a float, an array, a tuple of them) with each entry moved by up to ULPS ulps."""
        if isinstance(value, tuple) and not hasattr(value, "_fields"):
            return tuple(self._apply(v) for v in value)
        if hasattr(value, "_fields"):          # a named tuple (eig, svd, slogdet, ...)
            return type(value)(*(self._apply(v) for v in value))
        if isinstance(value, (np.floating, np.complexfloating)):
            return value.dtype.type(self._array(np.asarray(value))[()])
        if isinstance(value, float):
            return float(self._array(np.asarray(value, dtype=np.float64))[()])
        if isinstance(value, complex):
            return complex(self._array(np.asarray(value, dtype=np.complex128))[()])
        if isinstance(value, np.ndarray) and value.dtype.kind in "fc":
            return self._array(value)
        return value

    def _array(self, a: np.ndarray) -> np.ndarray:
        if a.dtype.kind == "c":
            return self._array(a.real) + 1j * self._array(a.imag)
        steps = self.rng.integers(-ULPS, ULPS + 1, size=a.shape)
        out = a.copy()
        finite = np.isfinite(out) & (out != 0)
        towards = np.where(steps > 0, np.inf, -np.inf)
        for _ in range(ULPS):
            move = finite & (steps != 0)
            if not move.any():
                break
            out = np.where(move, np.nextafter(out, towards), out)
            steps = steps - np.sign(steps)
        return out


def _wrap(fn, noise: _Noise):
    @functools.wraps(fn)
    def noisy(*args, **kwargs):
        if getattr(noise.inside, "on", False):
            return fn(*args, **kwargs)
        return noise(fn(*args, **kwargs))
    noisy.__wrapped_by_noise__ = True
    return noisy


def install(seed: int = 1) -> None:
    """Put the noise into this process (before anything is computed)."""
    noise = _Noise(seed)
    for name in _NUMPY_UFUNCS + _NUMPY_FUNCS:
        if hasattr(np, name):
            setattr(np, name, _wrap(getattr(np, name), noise))
    for name in _LINALG:
        if hasattr(np.linalg, name):
            setattr(np.linalg, name, _wrap(getattr(np.linalg, name), noise))
    for name in _MATH:
        if hasattr(math, name):
            setattr(math, name, _wrap(getattr(math, name), noise))
    import scipy.linalg
    import scipy.optimize
    import scipy.special
    for module, names in ((scipy.linalg, ("expm", "solve", "inv", "eig", "eigvals", "svd", "lstsq", "qr")),
                          (scipy.special, ("erfc", "erf", "expit", "logit")),
                          (scipy.optimize, ("least_squares", "minimize", "brentq", "root"))):
        for name in names:
            if hasattr(module, name):
                setattr(module, name, _wrap_result(getattr(module, name), noise))
    import casadi as ca
    call = ca.Function.__call__

    def noisy_call(self, *args, **kwargs):
        out = call(self, *args, **kwargs)
        if getattr(noise.inside, "on", False):
            return out
        if isinstance(out, ca.DM):
            return ca.DM(noise(np.array(out.full())))
        if isinstance(out, (list, tuple)):
            return type(out)(ca.DM(noise(np.array(v.full()))) if isinstance(v, ca.DM) else v for v in out)
        if isinstance(out, dict):
            return {k: ca.DM(noise(np.array(v.full()))) if isinstance(v, ca.DM) else v for k, v in out.items()}
        return out
    ca.Function.__call__ = noisy_call


def _wrap_result(fn, noise: _Noise):
    """An optimizer or solver: its result object's arrays (x, fun, ...) moved by a few ulps."""
    @functools.wraps(fn)
    def noisy(*args, **kwargs):
        out = fn(*args, **kwargs)
        if hasattr(out, "x") and hasattr(out, "keys"):
            for key in list(out.keys()):
                out[key] = noise(out[key])
            return out
        return noise(out)
    return noisy


if __name__ == "__main__":
    install(int(sys.argv[1]))
    from synth.cli import main
    sys.exit(main(sys.argv[2:]))
