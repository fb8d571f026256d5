"""Reference evaluation of a ControlLaw in NumPy, with the semantics of the generated C.

Vectorized over many points: definitions, candidates per branch, the first
branch that agrees with its own condition, fallback, saturation and the status
bits, exactly as documented for `<name>_control`.  Tests compare the C and the
CasADi function against it; users can call it to try a law from Python.

Example:
    >>> from synth import api
    >>> law = api.derive_law(api.analyze(api.load_model("examples/hydraulic_cylinder.yaml")))  # doctest: +SKIP
    >>> u, status = LawEvaluator(law)([[0.25, 0.0, 40e5, 40e5]], [[0.25, 0, 0, 0]], [[0, 0]])  # doctest: +SKIP
"""
from __future__ import annotations

import numpy as np
import sympy

from synth.symbolic.contract import SINGULAR_FLOOR, SINGULAR_LIMIT, STATUS, fallback_value
from synth.symbolic.interface import Interface
from synth.symbolic.law import ControlLaw
from synth.symbolic.sign_facts import sqrt_near

BITS = {name: bit for name, bit, _ in STATUS}


def _sign(v):
    return np.sign(v)


def _erfc(v):
    from scipy.special import erfc
    return erfc(v)


_MODULES = [{"sign": _sign, "Abs": np.abs, "erfc_": _erfc, "SqrtNear": sqrt_near}, "numpy"]


def _compile(expr: sympy.Basic):
    args = sorted(expr.free_symbols, key=str)
    # an exact number beyond 2^53 as the double the C and CasADi use: lambdify would print the
    # integer, and NumPy has no log or sin of an 80-digit Python int
    big = {q: sympy.Float(q, 17) for q in expr.atoms(sympy.Rational)
           if max(abs(q.p), abs(q.q)) > 2 ** 53}
    fn = sympy.lambdify(args, expr.xreplace(big) if big else expr, modules=_MODULES)
    return fn, args


class LawEvaluator:
    """Callable (x, ref, dist, params=None) -> (u, status) on arrays of points (rows)."""

    def __init__(self, law: ControlLaw):
        self.law = law
        self.iface = Interface.of(law)
        self.shared = [(s, _compile(e)) for s, e in law.definitions]
        self.blocks = []
        for block in law.blocks:
            branches = []
            for br in block.branches:
                defs = [(s, _compile(e)) for s, e in br.definitions]
                mat = [[_compile(br.matrix[r, c]) for c in range(br.matrix.cols)]
                       for r in range(br.matrix.rows)]
                rhs = [_compile(w) for w in br.rhs]
                atoms = [(_compile(a.g), v) for a, v in zip(br.sides.atoms, br.sides.values)]
                branches.append((defs, mat, rhs, atoms))
            self.blocks.append((block, branches))

    def __call__(self, x, ref, dist, params=None):
        m = self.law.model
        x, ref, dist = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (x, ref, dist))
        n = x.shape[0]
        if params is None:
            params = [f.value for f in self.iface.params]
        params = np.broadcast_to(np.asarray(params, dtype=float), (n, len(self.iface.params)))
        values = {s.sym: x[:, k] for k, s in enumerate(m.states)}
        values.update({s.sym: ref[:, k] for k, s in enumerate(self.law.references)})
        values.update({s.sym: dist[:, k] for k, s in enumerate(self.law.disturbances)})
        values.update({sympy.Symbol(f.field, real=True): params[:, k] for k, f in enumerate(self.iface.params)})
        fallback = np.array([fallback_value(lo, hi) for _, lo, hi in self.iface.inputs])
        u = np.tile(fallback, (n, 1))
        status = np.zeros(n, dtype=int)
        with np.errstate(all="ignore"):
            bad_in = ~np.isfinite(np.hstack([x, ref, dist])).all(axis=1)
            for sym, fn in self.shared:
                values[sym] = self._eval(fn, values, n)
            for block, branches in self.blocks:
                self._block(block, branches, values, u, status, n)
        for j, (_, lo, hi) in enumerate(self.iface.inputs):
            if hi is not None:
                over = u[:, j] > hi
                u[over, j] = hi
                status[over] |= BITS["SATURATED"]
            if lo is not None:
                under = u[:, j] < lo
                u[under, j] = lo
                status[under] |= BITS["SATURATED"]
        u[bad_in] = fallback
        status[bad_in] = BITS["INPUT_NONFINITE"] | BITS["FALLBACK"]
        return u, status

    @staticmethod
    def _eval(compiled, values, n):
        fn, args = compiled
        return np.broadcast_to(np.asarray(fn(*(values[a] for a in args)), dtype=float), (n,)).copy()

    def _block(self, block, branches, values, u, status, n):
        k = len(block.inputs)
        solved = np.zeros(n, dtype=bool)
        singular = np.zeros(n, dtype=bool)
        domain = np.zeros(n, dtype=bool)
        limit = SINGULAR_LIMIT["double"]
        for defs, mat, rhs, atoms in branches:
            local = dict(values)
            for sym, fn in defs:
                local[sym] = self._eval(fn, local, n)
            w = np.stack([self._eval(f, local, n) for f in rhs], axis=1)
            a = np.stack([np.stack([self._eval(f, local, n) for f in row], axis=1) for row in mat], axis=1)
            if k == 1:
                cand = (w[:, 0] / a[:, 0, 0])[:, None]
            else:
                solvable = np.isfinite(a).all(axis=(1, 2)) & (np.abs(np.linalg.det(np.nan_to_num(a))) > 0)
                cand = np.full((n, k), np.nan)
                cand[solvable] = np.linalg.solve(a[solvable], w[solvable][..., None])[..., 0]
            ok = (np.abs(cand) < limit).all(axis=1)
            if k == 1:   # as the C: a gain at or below FLOOR is singular, whatever w
                ok &= np.abs(a[:, 0, 0]) > SINGULAR_FLOOR["double"]
            # DOMAIN when the branch's own terms are NaN (sqrt/log domain, 0*Inf), else SINGULAR
            nan = np.isnan(w).any(axis=1) | np.isnan(a).any(axis=(1, 2))
            domain |= ~ok & ~solved & nan
            singular |= ~ok & ~solved & ~nan
            side_vals = dict(local)
            for c, j in enumerate(block.inputs):
                side_vals[self.law.model.inputs[j].sym] = cand[:, c]
            agree = ok.copy()
            for fn, side in atoms:
                g = self._eval(fn, side_vals, n)
                agree &= (g >= 0) if side else (g < 0)
            take = agree & ~solved
            u[np.ix_(take, list(block.inputs))] = cand[take]
            solved |= take
        failed = ~solved
        start = failed & ~domain & singular
        for j in block.inputs:
            if self.iface.on_singular[j] is not None:
                u[start, j] = self.iface.on_singular[j]
        status[failed] |= BITS["FALLBACK"] | np.where(
            domain[failed], BITS["DOMAIN"], np.where(singular[failed], BITS["SINGULAR"], BITS["NO_BRANCH"]))
