"""The contract of the generated functions, shared by every implementation of the law.

The C, the CasADi functions, the NumPy reference evaluator, the manifest and the
simulation agree on these: the status bits `<name>_control` returns, the limits at
which a solution counts as singular, the fallback input, and the array layouts and
params struct (`symbolic.interface`, which reads the law). They live here, below the law's
evaluators and the emitters, so that each of them reads the contract rather than another's code.

Example:
    >>> [name for name, _, _ in STATUS][:3], fallback_value(0.2, 1.0)
    (['SATURATED', 'INPUT_NONFINITE', 'FALLBACK'], 0.2)
"""
from __future__ import annotations


#: (name, bit, meaning): the contract of the return value, also in the manifest.
STATUS = (
    ("SATURATED", 1, "an input was clipped to its declared limits"),
    ("INPUT_NONFINITE", 2, "x, ref or dist held NaN or Inf; the fallback was returned"),
    ("FALLBACK", 4, "the law had no valid value and the fallback (0 clipped to the limits; with SINGULAR, "
                    "an input's declared on_singular value) was used"),
    ("SINGULAR", 8, "the law's denominator / decoupling matrix was too close to singular"),
    ("NO_BRANCH", 16, "no input-sign branch agreed with its own condition"),
    ("DOMAIN", 32, "the law evaluated to NaN or Inf (sqrt/log domain, division by zero)"),
)
#: pivot threshold of the linear solve, relative to the row's size
SINGULAR_TOL = {"double": 1e-12, "float": 1e-6}
#: a branch's solution with |u| at or above this (or NaN) counts as singular
SINGULAR_LIMIT = {"double": 1e12, "float": 1e6}
#: a single input's gain |a| at or below this counts as singular, whatever w: a quotient w / a
#: the C computes is then bounded by |w| / FLOOR, visibly to a static analyser (no overflow for
#: |w| < 1e158 in double, 3e18 in float)
SINGULAR_FLOOR = {"double": 1e-150, "float": 1e-20}
#: variances of the EKF's scaled covariance are kept inside [min, max] by every implementation of
#: `_step` (float: the floor above its resolution)
VARIANCE_BOUNDS = {"double": (1e-15, 1e6), "float": (1e-13, 1e6)}


def fallback_value(lo: float | None, hi: float | None) -> float:
    """The safe value of an input: 0, clipped into its limits.

    Example:
        >>> fallback_value(-1.0, 1.0), fallback_value(0.2, 1.0), fallback_value(None, None)
        (0.0, 0.2, 0.0)
    """
    value = 0.0
    if lo is not None:
        value = max(value, lo)
    if hi is not None:
        value = min(value, hi)
    return value
