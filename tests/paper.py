"""The paper's eq. 19, written out once from the paper, independently of synth: the test oracle.

`eq19(x, ref, dist, p, ops, valve)` returns (U_n, U_d) with `ops` supplying the
arithmetic (SymPy, NumPy or CasADi): exp, sqrt, abs, sign and
friction(x2, value for x2 >= 0, value for x2 < 0).  `p` maps parameter and
gain names (c0_y, c1_y, c2_y) to values or symbols.
"""
from __future__ import annotations

from types import SimpleNamespace

PARAMS = "m_ta A_A phi E_oil V_pipeA V_pipeB H B_v K_v f_vi F_c F_s c_s p0 pt c0_y c1_y c2_y".split()


def eq19(x, ref, dist, p, ops: SimpleNamespace, valve: str = "U >= 0"):
    x1, x2, x3, x4 = x
    y0, y1, y2, y3 = ref
    Fd, dFd = dist
    m, A, phi, E = p["m_ta"], p["A_A"], p["phi"], p["E_oil"]
    fvi, Fc, Fs, cs, p0, pt = p["f_vi"], p["F_c"], p["F_s"], p["c_s"], p["p0"], p["pt"]
    c0, c1, c2 = p["c0_y"], p["c1_y"], p["c2_y"]
    VA = p["V_pipeA"] + x1 * A
    VB = p["V_pipeB"] + (p["H"] - x1) * A / phi
    Ff = ops.friction(x2, fvi * x2 + Fc + Fs * ops.exp(-x2 / cs), fvi * x2 - Fc - Fs * ops.exp(x2 / cs))
    dFf = ops.friction(x2, fvi - Fs / cs * ops.exp(-x2 / cs), fvi - Fs / cs * ops.exp(x2 / cs))
    Un = (y3 * VA * VB * phi**2 * m**2 + E * A**2 * m * VB * phi**2 * x2 + E * A**2 * m * VA * x2
          + dFd * VA * VB * phi**2 * m + dFf * VA * VB * phi * (phi * A * x3 - A * x4)
          - dFf * VA * VB * phi**2 * (Ff + Fd)
          + c2 * VA * VB * phi * m * (phi * m * y2 - phi * A * x3 + A * x4)
          + c2 * VA * VB * phi**2 * m * (Ff + Fd)
          + c1 * VA * VB * phi**2 * m**2 * (y1 - x2) + c0 * VA * VB * phi**2 * m**2 * (y0 - x1))
    signed_root = lambda v: ops.sign(v) * ops.sqrt(ops.abs(v))  # noqa: E731
    if valve == "U >= 0":
        a1, a2 = signed_root(p0 - x3), signed_root(x4 - pt)
    else:
        a1, a2 = signed_root(x3 - pt), signed_root(p0 - x4)
    Ud = E * A * m * phi * p["B_v"] * p["K_v"] * (VB * phi * a1 + VA * a2)
    return Un, Ud
