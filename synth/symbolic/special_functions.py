"""Functions the law may hold that SymPy would rewrite: kept in their form for every back end.

`erfc_` is the complementary error function the estimate-aware law (`jumps`) writes; the
numeric evaluator, CasADi and C print it as erfc, and it differentiates as erfc does.

Example:
    >>> import sympy
    >>> t = sympy.Symbol("t")
    >>> sympy.diff(erfc_(t), t)
    -2*exp(-t**2)/sqrt(pi)
"""
from __future__ import annotations

import sympy


class erfc_(sympy.Function):
    """The complementary error function as the C, CasADi and NumPy back ends print it (SymPy's own
    erfc rewrites itself; this one keeps its form), with its derivative -2 exp(-t^2) / sqrt(pi)."""
    nargs = 1

    def fdiff(self, argindex=1):
        t = self.args[0]
        return -2 * sympy.exp(-t ** 2) / sympy.sqrt(sympy.pi)
