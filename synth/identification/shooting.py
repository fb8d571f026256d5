"""Multiple shooting: the model's parameters and its states at nodes fitted to the readings.

A record is cut into pieces of `segment` samples; each piece starts from a state of its own (a
node) and is integrated over the measured inputs (held over each sample, RK4 with `substeps` per
sample), its predicted readings compared with the measured ones (weighted by each sensor's noise),
and the end of each piece tied to the next node by a heavily weighted defect.  The drift that
makes a free simulation from the measured input fail on a plant with an integrator, with friction
that switches with the velocity or under a closed loop does not accumulate over more than one
piece, so the fit holds where output-error fits diverge; states no sensor reads come out of the
fit at every node (the initial state included).

A disturbance a sensor reads as it is (a load-force sensor) is fitted too, at every sample, with
its reading as a measurement of it (errors in variables): fed as an input, the sensor's noise would
act on the plant as a force.  The disturbances are interpolated linearly between samples, the
inputs held.  A model that jumps in a state is fitted through its jump: the first stages blend each
jump over a width, the last is the model itself (`smoothing`, STAGES).

Exact derivatives come from CasADi (one function per piece, mapped over the pieces on two
threads); the least-squares problem is solved by Levenberg-Marquardt on the sparse normal
equations (the nodes couple only their neighbours), with the parameters kept in their declared
ranges.  The covariance of the estimates is the fit's sandwich over the readings' residuals (the
soft defects between pieces are no noise of the plant; `parameter_covariance`); a parameter block
whose Hessian is near singular is named, with the combination it does determine.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from synth.emit.casadi.function import plant_function
from synth.identification.data import Record
from synth.identification.smoothing import SMOOTH_SUBSTEPS, smoothed_plant
from synth.model.model import Model
from synth.progress import QUIET
from synth.symbolic.casadi_bridge import Translator
from synth.symbolic.domain import _scale

#: the fit's stages: the defect's standard deviation, relative to each state's scale, loose first
#: (the pieces may disagree while the parameters move), then tight (a continuity constraint in all
#: but name); with it the width over which the model's jumps in a state are blended, relative to
#: each surface's scale (`smoothing`), narrowed to 0 (the model itself) in the last stage; and the
#: RK4 substeps a sample it integrates with at most (None: the fit's).  The widest blend is smooth
#: at SMOOTH_SUBSTEPS: the cylinder's first stage ends at the same cost to six digits at 10 as at
#: 40 substeps, in a quarter of the time (25,000 samples: 8 s against 34 s); the narrower is not:
#: its round trip's second stage at 10 ended at nine times the cost it reaches at 40, and the
#: last stage from there at 27 times
STAGES = ((1e-2, 1e-2, SMOOTH_SUBSTEPS), (1e-3, 1e-3, None), (1e-4, 0.0, None))
#: records of more samples times substeps than this have their pieces compiled (JIT)
JIT_WORK = 20000
#: Levenberg-Marquardt: iterations at most, the relative decrease of the cost that ends them
MAX_ITERATIONS = 60
COST_TOLERANCE = 1e-9
#: a stage also ends where the accepted step moved every estimated parameter by less than this
#: fraction of its standard deviation (from the damped normal equations the step solved: about three
#: times the sandwich's that `parameter_covariance` reports where the damping is small).  The earlier
#: stages only bring the last one a start.  In the last, on the cylinder's 25,000 samples, the fit
#: crawls at the friction's jump: the Gauss-Newton step keeps failing there, the damping climbs to
#: 1e5-1e7, and each accepted step lowers the cost by about 3e-6 of itself; since both the step and
#: that standard deviation shrink with the damping, this test is what ends the crawl.  At 0.03 it
#: ends 7 iterations before 0.003 did (13 against 20) and 15 before the cost tolerance alone, every
#: estimate the same to six digits as at 0.003 (m_ta 107.073, F_c 341.574; the round trip's five
#: the same to five digits, 7 iterations against 14), and within 0.05 reported std of where the cost
#: tolerance ended (m_ta 107.057, std 0.358)
STEP_TOLERANCE = {"smoothed": 0.1, "exact": 0.03}


@dataclass(frozen=True)
class Pieces:
    """A record cut into pieces: per piece its first sample and length; `chain_end[i]` is True where
    piece i ends a segment of the record (no defect ties it to the next)."""
    start: np.ndarray
    length: np.ndarray
    chain_end: np.ndarray


def cut(record: Record, segment: int) -> Pieces:
    starts, lengths, ends = [], [], []
    for a, b in record.segments:
        k = a
        while k < b - 1:
            n = min(segment, b - 1 - k)
            starts.append(k)
            lengths.append(n)
            k += n
            ends.append(k >= b - 1)
    return Pieces(np.array(starts, dtype=int), np.array(lengths, dtype=int), np.array(ends, dtype=bool))


def _compiled(name: str, inputs: list, outputs: list) -> ca.Function:
    """The function of `outputs` over `inputs` compiled with the system C compiler (CasADi's JIT) in a private temporary directory,
    removed once the library is loaded: nothing is written where the user runs synth (CasADi's
    default, the current directory, kept its source files there when a run was interrupted)."""
    import os
    import tempfile
    with tempfile.TemporaryDirectory(prefix="synth-jit-") as directory:
        return ca.Function(name, inputs, outputs,
                           {"jit": True, "compiler": "shell", "jit_cleanup": False,
                            "jit_options": {"flags": ["-O2"], "directory": directory + os.sep, "cleanup": False}})


class Problem:
    """The fit of `estimate` (parameter names) to `records`, by multiple shooting."""

    def __init__(self, model: Model, records: list[Record], estimate: list[str], segment: int = 25,
                 substeps: int = 4, threads: int = 2):
        self.model = model
        self.records = records
        self.estimate = list(estimate)
        self.segment = segment
        names = [p.name for p in model.parameters]
        self.index = [names.index(n) for n in estimate]
        self.p_nominal = np.array([p.value for p in model.parameters], dtype=float)
        self.nx, self.nu, self.nd = len(model.states), len(model.inputs), len(model.disturbances)
        self.ne = len(estimate)
        self.pieces = [cut(r, segment) for r in records]
        self.signals = records[0].signals
        for r in records[1:]:
            if r.signals != self.signals:
                raise ValueError("records with other sensors")      # data.check_records says which
        self.ny = len(self.signals)
        #: the disturbances a sensor reads as they are: unknown at every sample, their readings
        #: measurements of them (errors in variables: a force sensor's noise fed as an input would
        #: act on the plant as a force, and bias every parameter the force balance holds)
        self.free_d = tuple(i for i, k in enumerate(records[0].d_sensor) if k >= 0)
        for r in records[1:]:
            if r.d_sensor != records[0].d_sensor:
                raise ValueError("records with other disturbance sensors")
        self.nf = len(self.free_d)
        self.sample_offset = np.cumsum([0] + [len(r.t) for r in records])
        self._build(substeps, threads)
        self.x_scale = self._state_scale()
        self.theta_scale = np.array([self._parameter_scale(model.parameters[i]) for i in self.index])
        self.sigma = np.array([self._noise(s) for s in self.signals])
        #: per sensor: is its noise declared (else `sigma` is a guess from the readings' spread)
        self.declared_noise = np.array([kind == "meas" and bool(model.measurements[i].noise)
                                        for kind, i in self.signals], dtype=bool)
        self.d_sigma = np.array([self._noise(("meas", records[0].d_sensor[i]), i) for i in self.free_d])
        read = self.d_readings()
        self.d_scale = np.array([max(float(np.sqrt(np.nanmean(read[:, j] ** 2))), sig)
                                 if np.isfinite(read[:, j]).any() else sig for j, sig in enumerate(self.d_sigma)])

    # --- the CasADi functions
    def _build(self, substeps: int, threads: int) -> None:
        m = self.model
        plant = plant_function(m)
        blended = smoothed_plant(m)
        # the functions' disturbance arguments have one entry (unused) where the model has none:
        # CasADi's C for a mapped function with an empty argument does not compile cleanly
        # (an integer passed as a pointer: -Wint-conversion, an error with GCC 14)
        nd = max(self.nd, 1)

        def real(v):
            return v[:self.nd] if self.nd else ca.SX(0, 1)
        x, u, d = ca.SX.sym("x", self.nx), ca.SX.sym("u", self.nu), ca.SX.sym("d", nd)
        th, pf, dt = ca.SX.sym("th", self.ne), ca.SX.sym("pf", len(self.p_nominal)), ca.SX.sym("dt")
        width = ca.SX.sym("width")
        p = [pf[i] for i in range(len(self.p_nominal))]
        for k, i in enumerate(self.index):
            p[i] = th[k]
        p = ca.vertcat(*p)
        # one RK4 substep with the input held (the firmware holds it) and the disturbance at the
        # substep's start and end (interpolated linearly between the samples: a force is no
        # staircase; held, it lagged half a sample); the sample is `substeps` of them, a loop in
        # CasADi (its code and compile time do not grow with the substeps)
        da, db, h = ca.SX.sym("da", nd), ca.SX.sym("db", nd), ca.SX.sym("h")
        dm = (da + db) / 2
        k1 = blended(x, u, real(da), p, width)
        k2 = blended(x + h / 2 * k1, u, real(dm), p, width)
        k3 = blended(x + h / 2 * k2, u, real(dm), p, width)
        k4 = blended(x + h * k3, u, real(db), p, width)
        substep = ca.Function("substep", [x, u, da, db, h, th, pf, width], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
        env = dict(zip(m.state_syms, ca.vertsplit(x)))
        env.update(zip(m.disturbance_syms, ca.vertsplit(d)))
        env.update(zip([q.sym for q in m.parameters], ca.vertsplit(p)))
        tr = Translator(env)       # a measurement's expression has its definitions inlined
        readings = [tr(m.measurements[i].expr) if kind == "meas" else x[i] for kind, i in self.signals]
        read = ca.Function("read", [x, d, th, pf], [ca.vertcat(*readings)])
        given = [i for i in range(self.nd) if i not in self.free_d]
        #: per count of RK4 substeps a sample, the pieces' functions: (with their sensitivities, their
        #: values alone, one sample's step, one piece's values), for the fit's substeps and each stage's cap (STAGES)
        self.functions = {n: self._pieces(substep, read, nd, given, n, threads)
                          for n in sorted({substeps} | {min(substeps, cap) for *_, cap in STAGES if cap})}
        self.substeps = substeps
        #: one sample's step at the fit's substeps (the validation's free run, `_stepped`)
        self.step = self.functions[substeps][2]
        self.read = read
        #: `<name>_plant(x, u, dist, p) -> xdot` (emit.casadi.function)
        self.plant = plant

    def functions_at(self, cap: int | None) -> tuple[ca.Function, ...]:
        """The pieces' functions of a stage that integrates with at most `cap` substeps a sample
        (None: the fit's own; STAGES)."""
        return self.functions[self.substeps if cap is None else min(self.substeps, cap)]

    def _pieces(self, substep: ca.Function, read: ca.Function, nd: int, given: list[int], n: int,
                threads: int) -> tuple[ca.Function, ...]:
        """The pieces' functions at n RK4 substeps a sample: every piece with its sensitivities, every
        piece's values alone, one sample's step, one piece's values."""
        xm, um, dm0, dm1 = (ca.MX.sym(name, k) for name, k in (("x", self.nx), ("u", self.nu), ("d", nd),
                                                                ("d_next", nd)))
        dtm, thm, pfm, wm = ca.MX.sym("dt"), ca.MX.sym("th", self.ne), ca.MX.sym("pf", len(self.p_nominal)), ca.MX.sym("w")
        start = ca.DM(np.arange(n)[None, :] / n)
        xs = substep.mapaccum("substeps", n)(
            xm, ca.repmat(um, 1, n), ca.repmat(dm0, 1, n) + ca.mtimes(dm1 - dm0, start),
            ca.repmat(dm0, 1, n) + ca.mtimes(dm1 - dm0, start + 1.0 / n), ca.repmat(dtm / n, 1, n),
            ca.repmat(thm, 1, n), ca.repmat(pfm, 1, n), ca.repmat(wm, 1, n))[:, n - 1]
        step = ca.Function("step", [xm, um, dm0, dm1, dtm, thm, pfm, wm], [xs])
        work = sum(len(r.t) for r in self.records) * n
        compiled = work > JIT_WORK
        if not compiled:         # CasADi's virtual machine runs the substeps inlined faster
            step = step.expand()
        L = self.segment
        s = ca.MX.sym("s", self.nx)
        U, DT = ca.MX.sym("U", self.nu, L), ca.MX.sym("DT", 1, L)
        # the disturbances in two parts: given (fed as they are) and free (fitted at each sample)
        DG, DF = ca.MX.sym("DG", self.nd - self.nf, L + 1), ca.MX.sym("DF", self.nf, L + 1)
        D = ca.vertcat(*[DF[self.free_d.index(i), :] if i in self.free_d else DG[given.index(i), :]
                         for i in range(self.nd)]) if self.nd else ca.MX.zeros(1, L + 1)
        TH, PF = ca.MX.sym("TH", self.ne), ca.MX.sym("PF", len(self.p_nominal))
        W = ca.MX.sym("W")
        X = step.mapaccum("steps", L)(s, U, D[:, :L], D[:, 1:], DT, ca.repmat(TH, 1, L), ca.repmat(PF, 1, L),
                                      ca.repmat(W, 1, L))
        before = ca.horzcat(s, X[:, :L - 1])          # the state at each sample of the piece
        Y = read.map(L)(before, D[:, :L], ca.repmat(TH, 1, L), ca.repmat(PF, 1, L))
        out = ca.vertcat(ca.vec(Y), X[:, L - 1])
        args = [s, U, DG, DF, DT, TH, PF, W]
        # the pieces with each sample's own sensitivities (`_local`; the chain rule over the piece is
        # `Solver.evaluate`'s), and their values alone (a trial step the fit rejects needs no Jacobian)
        local = self._local(step, read, nd, given)
        XL, YL, JX, JY = local.mapaccum("sensitivities", L)(s, U, DG[:, :L], DG[:, 1:], DF[:, :L], DF[:, 1:], DT,
                                                            ca.repmat(TH, 1, L), ca.repmat(PF, 1, L), ca.repmat(W, 1, L))
        piece = ca.Function("piece", args, [ca.vertcat(ca.vec(YL), XL[:, L - 1]), JX, JY])
        value = ca.Function("piece_value", args, [out])
        if compiled:             # compiled with the system C compiler where one is there (3.5 s at -O2 for
            try:                 # the cylinder, then 8x faster); CasADi's virtual machine otherwise
                piece = _compiled("piece", args, [ca.vertcat(ca.vec(YL), XL[:, L - 1]), JX, JY])
                value = _compiled("piece_value", args, [out])
            except RuntimeError:
                pass
        count = max(1, sum(len(pc.start) for pc in self.pieces))
        # one sample's step is called sample by sample from Python: SX
        return (piece.map(count, "thread", threads), value.map(count, "thread", threads),
                step.expand() if compiled else step, value)

    def _local(self, step: ca.Function, read: ca.Function, nd: int, given: list[int]) -> ca.Function:
        """One sample of a piece with its own sensitivities: (x, u, the given disturbances at the
        sample and the next, the free ones at both, dt, theta, the parameters, the jump width) ->
        (the next state, the sample's readings, vec d(next state)/d(x, theta, free disturbances at
        the sample, at the next), vec d(readings)/d(x, theta, free disturbances at the sample)).
        Forward mode over nx + ne + 2 nf directions a sample, where the piece's whole Jacobian
        seeded every free disturbance of the piece (nx + ne + nf (L + 1)): on the cylinder's 25,000
        samples 10 directions instead of 19."""
        x, u, dt = ca.MX.sym("x", self.nx), ca.MX.sym("u", self.nu), ca.MX.sym("dt")
        g0, g1 = ca.MX.sym("g0", self.nd - self.nf), ca.MX.sym("g1", self.nd - self.nf)
        f0, f1 = ca.MX.sym("f0", self.nf), ca.MX.sym("f1", self.nf)
        th, pf, w = ca.MX.sym("th", self.ne), ca.MX.sym("pf", len(self.p_nominal)), ca.MX.sym("w")

        def disturbance(g, f):
            if not self.nd:
                return ca.MX.zeros(nd, 1)
            return ca.vertcat(*[f[self.free_d.index(i)] if i in self.free_d else g[given.index(i)]
                                for i in range(self.nd)])
        d0, d1 = disturbance(g0, f0), disturbance(g1, f1)
        x_next = step(x, u, d0, d1, dt, th, pf, w)
        y = read(x, d0, th, pf)
        jx = ca.jacobian(x_next, ca.vertcat(x, th, f0, f1))
        jy = ca.jacobian(y, ca.vertcat(x, th, f0))
        return ca.Function("local", [x, u, g0, g1, f0, f1, dt, th, pf, w], [x_next, y, ca.vec(jx), ca.vec(jy)])

    def _state_scale(self) -> np.ndarray:
        """Each state's typical magnitude (`symbolic.domain`'s rule: its bounds, its nominal value)."""
        return np.array([_scale(v, () if v.nominal is None else (v.nominal,)) for v in self.model.states])

    @staticmethod
    def _parameter_scale(p) -> float:
        return abs(p.value) if p.value else (p.max - p.min if p.min is not None and p.max is not None else 1.0)

    def dist(self, record: Record) -> np.ndarray:
        """The record's disturbances as the step and read functions take them (one column of 0
        where the model has none)."""
        return record.d if self.nd else np.zeros((len(record.t), 1))

    def d_readings(self) -> np.ndarray:
        """The free disturbances' readings over all records (samples x nf; NaN: missing)."""
        return np.concatenate([r.d_read[:, list(self.free_d)] for r in self.records]) if self.nf else \
            np.zeros((int(self.sample_offset[-1]), 0))

    def d_start(self) -> np.ndarray:
        """The free disturbances' first guess over all records: the smoothed readings."""
        return np.concatenate([r.d[:, list(self.free_d)] for r in self.records])

    def _noise(self, signal, disturbance: int | None = None) -> float:
        kind, i = signal
        if kind == "meas" and self.model.measurements[i].noise:
            return float(self.model.measurements[i].noise)
        column = (np.concatenate([r.d_read[:, disturbance] for r in self.records]) if disturbance is not None
                  else np.concatenate([r.y[:, self.signals.index(signal)] for r in self.records]))
        column = column[np.isfinite(column)]
        spread = float(np.std(column)) if column.size > 1 else 0.0
        return 1e-3 * spread if spread > 0 else 1e-6

    # --- evaluation
    def layout(self):
        """Per record, the first node's index among all nodes."""
        first, n = [], 0
        for pc in self.pieces:
            first.append(n)
            n += len(pc.start) + int(np.sum(pc.chain_end))     # a chain's end has a node of its own
        return first, n

    def arrays(self):
        """The mapped piece function's inputs U, D (the disturbances at each sample of the piece
        and at the sample after its last), DT (padded with dt = 0) and the readings Y (NaN where
        missing or padded), piece by piece over all records."""
        L = self.segment
        U, D, DT, Y = [], [], [], []
        for r, pc in zip(self.records, self.pieces):
            for a, n in zip(pc.start, pc.length):
                u = np.zeros((self.nu, L))
                d = np.zeros((self.nd, L + 1))
                dt = np.zeros((1, L))
                y = np.full((self.ny, L), np.nan)
                u[:, :n] = r.u[a:a + n].T
                d[:, :n + 1] = r.d[a:a + n + 1].T
                dt[0, :n] = np.diff(r.t[a:a + n + 1])
                y[:, :n] = r.y[a:a + n].T
                u[:, n:] = u[:, n - 1:n]
                d[:, n + 1:] = d[:, n:n + 1]
                U.append(u), D.append(d), DT.append(dt), Y.append(y)
        return np.hstack(U), np.hstack(D), np.hstack(DT), np.stack(Y)

    def piece_samples(self) -> tuple[np.ndarray, np.ndarray]:
        """(per piece and column of D its sample's index over all records, padded with the last;
        True where the column is the piece's own, not padding)."""
        L = self.segment
        index, own = [], []
        for r, pc, offset in zip(self.records, self.pieces, self.sample_offset):
            for a, n in zip(pc.start, pc.length):
                cols = np.minimum(np.arange(L + 1), n)
                index.append(offset + a + cols)
                own.append(np.arange(L + 1) <= n)
        return np.array(index, dtype=int), np.array(own, dtype=bool)

    def node_map(self):
        """(per piece: (its node, the node its end must meet), how many nodes)."""
        out = []
        node = 0
        for pc in self.pieces:
            for k in range(len(pc.start)):
                out.append((node, node + 1))
                node += 1
                if pc.chain_end[k]:
                    node += 1         # the chain's final node: the state after its last sample
        return out, node

    def initial_nodes(self, theta: np.ndarray) -> np.ndarray:
        """Node states from a sequential simulation over each record, the states the readings show
        directly (a state's column, or a sensor that reads one state as it is) put back at each node."""
        m = self.model
        direct = {}
        for j, (kind, i) in enumerate(self.signals):
            if kind == "state":
                direct[i] = j
            elif m.measurements[i].expr in m.state_syms:
                direct[m.state_syms.index(m.measurements[i].expr)] = j
        guess = []
        for v in m.states:
            lo, hi = v.min, v.max
            guess.append(v.nominal if v.nominal is not None else 0.5 * (lo + hi) if lo is not None and hi is not None
                         else 0.0)
        guess = np.array(guess, dtype=float)
        # each piece integrated in one call of its compiled function (on the cylinder's 25,000
        # samples 0.5 s against 12 s sample by sample); sample by sample where that ends non-finite
        piece_end = self.functions[self.substeps][3]
        U, D, DT, _ = self.arrays()
        DG = D[[i for i in range(self.nd) if i not in self.free_d]]
        DF = self.d_start()[self.piece_samples()[0].ravel()].T if self.nf else np.zeros((0, D.shape[1]))
        L, index = self.segment, 0
        nodes = []
        for r, pc in zip(self.records, self.pieces):
            x = guess.copy()
            for k, (a, n) in enumerate(zip(pc.start, pc.length)):
                for i, j in direct.items():
                    if np.isfinite(r.y[a, j]):
                        x[i] = r.y[a, j]
                nodes.append(x.copy())
                cu, cd = slice(index * L, (index + 1) * L), slice(index * (L + 1), (index + 1) * (L + 1))
                end = np.array(piece_end(x, U[:, cu], DG[:, cd], DF[:, cd], DT[:, cu], theta, self.p_nominal,
                                         0.0)).ravel()[self.ny * L:]
                x = end if np.all(np.isfinite(end)) else self._stepped(x, r, a, n, theta)
                index += 1
                if pc.chain_end[k]:
                    end = a + n
                    for i, j in direct.items():
                        if np.isfinite(r.y[end, j]):
                            x[i] = r.y[end, j]
                    nodes.append(x.copy())
        return np.array(nodes)

    def _stepped(self, x: np.ndarray, record: Record, a: int, n: int, theta: np.ndarray) -> np.ndarray:
        """The state after samples a .. a + n - 1 of `record` from x, sample by sample, a step that
        ends non-finite left out (the state kept)."""
        dist = self.dist(record)
        for q in range(a, a + n):
            nxt = np.array(self.step(x, record.u[q], dist[q], dist[q + 1], record.t[q + 1] - record.t[q], theta,
                                     self.p_nominal, 0.0)).ravel()
            x = nxt if np.all(np.isfinite(nxt)) else x
        return x


@dataclass
class Fit:
    """The solution of one start: parameters, nodes, the free disturbances, the residuals, the
    normal equations' parts."""
    theta: np.ndarray
    nodes: np.ndarray
    cost: float
    iterations: int
    residuals: np.ndarray            # weighted reading residuals, pieces x ny x L (NaN: none)
    #: the weighted Jacobian at the solution (scaled variables; rows piece by piece: readings,
    #: defect; then the free disturbances' readings)
    jacobian: sp.csr_matrix | None = None
    converged: bool = False
    message: str = ""
    free: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    #: the pieces that pass, at the solution, where the model has no finite derivative
    nondifferentiable: int = 0
    #: the free disturbances at every sample of the records (samples x nf) and their readings'
    #: weighted residuals (NaN: no reading)
    disturbances: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    disturbance_residuals: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    @property
    def hessian(self) -> sp.csc_matrix:
        """The Gauss-Newton Hessian J'J at the solution."""
        return (self.jacobian.T @ self.jacobian).tocsc()


class Solver:
    """Levenberg-Marquardt over (the estimated parameters, every node, the free disturbances at
    every sample) of one Problem."""

    def __init__(self, problem: Problem, fix_theta: bool = False, progress=QUIET):
        self.pr = problem
        #: told of each Levenberg-Marquardt iteration (synth.progress)
        self.progress = progress
        self.defect_std, self.width, self.cap = STAGES[-1]
        self.U, D, self.DT, self.Y = problem.arrays()
        self.DG = D[[i for i in range(problem.nd) if i not in problem.free_d]]
        self.samples, self.own = problem.piece_samples()
        self.links, self.n_nodes = problem.node_map()
        #: per piece its node and the next node, the one its end must meet
        self.first, self.next = np.array(self.links, dtype=np.int64).reshape(-1, 2).T
        self.fix_theta = fix_theta
        self.mask = np.isfinite(self.Y)
        self.Yz = np.where(self.mask, self.Y, 0.0)
        self.d_read = problem.d_readings()
        self.d_mask = np.isfinite(self.d_read)
        #: the first column of the free disturbances in the unknowns (after theta and the nodes)
        self.d_col = problem.ne + self.n_nodes * problem.nx
        self.order = self._time_order()

    def _time_order(self) -> np.ndarray:
        """The unknowns (of the full normal equations) in the order the factorization takes them:
        the nodes' and the free disturbances' in the order of their samples (a piece couples only its
        node, its samples and the next node: a band), the parameters last (they couple to all: the
        border of an arrow).  Eliminated in that order the band does not fill beyond itself, where a
        fill-reducing ordering of the whole found nothing as good on the cylinder's 25,000 samples."""
        pr = self.pr
        nx, ne, nf = pr.nx, pr.ne, pr.nf
        node_time = np.zeros(self.n_nodes)
        node_time[self.next] = self.samples[:, -1] - 0.5      # a chain's final node: after its last sample
        node_time[self.first] = self.samples[:, 0] - 0.5
        keys = [np.repeat(node_time, nx)]
        if nf:
            keys.append(np.repeat(np.arange(self.d_read.shape[0], dtype=float), nf))
        banded = np.argsort(np.concatenate(keys), kind="stable") + ne
        return np.concatenate([banded, np.arange(ne)])

    def evaluate(self, theta, nodes, dist, jacobian=True):
        pr = self.pr
        first = self.first
        S = nodes[first].T
        DF = dist[self.samples.ravel()].T if pr.nf else np.zeros((0, self.samples.size))
        args = (S, self.U, self.DG, DF, self.DT,
                np.tile(theta[:, None], (1, len(first))) if pr.ne else np.zeros((0, len(first))),
                np.tile(pr.p_nominal[:, None], (1, len(first))), np.full((1, len(first)), self.width))
        piece, piece_value, *_ = pr.functions_at(self.cap)
        if jacobian:
            out, jx, jy = piece(*args)
        else:
            out = piece_value(*args)
        out = np.array(out)
        L, ny, nx = pr.segment, pr.ny, pr.nx
        n_out = ny * L + nx
        out = out.reshape(n_out, len(first), order="F")
        Yhat = out[:ny * L].T.reshape(len(first), L, ny).transpose(0, 2, 1)
        xend = out[ny * L:].T
        sigma = pr.sigma[None, :, None]
        r_meas = np.where(self.mask, (Yhat - self.Yz) / sigma, 0.0)
        defect_scale = self.defect_std * pr.x_scale
        r_def = (xend - nodes[self.next]) / defect_scale
        r_dist = np.where(self.d_mask, (dist - np.where(self.d_mask, self.d_read, 0.0)) / pr.d_sigma[None, :], 0.0)
        if not jacobian:
            return r_meas, r_def, r_dist, None
        return r_meas, r_def, r_dist, self._chained(np.array(jx), np.array(jy), len(first))

    def _chained(self, jx: np.ndarray, jy: np.ndarray, pieces: int) -> np.ndarray:
        """Each piece's Jacobian (pieces x (ny L + nx) x (nx + ne + nf (L + 1)): its readings and end
        state by its node, theta and its free disturbances) from its samples' own (`_local`) by the
        chain rule: S_0 = [I 0 0], S_(j+1) = A_j S_j + the sample's direct terms, its readings C_j S_j
        + theirs."""
        pr = self.pr
        L, ny, nx, ne, nf = pr.segment, pr.ny, pr.nx, pr.ne, pr.nf
        nc, ncy = nx + ne + 2 * nf, nx + ne + nf
        jx = jx.reshape(nx, nc, L, pieces, order="F").transpose(3, 2, 0, 1)      # pieces, L, nx, nc
        jy = jy.reshape(ny, ncy, L, pieces, order="F").transpose(3, 2, 0, 1)     # pieces, L, ny, ncy
        n_cols = nx + ne + nf * (L + 1)
        S = np.zeros((pieces, nx, n_cols))
        S[:, :, :nx] = np.eye(nx)
        jac = np.empty((pieces, ny * L + nx, n_cols))
        for j in range(L):
            at = slice(nx + ne + j * nf, nx + ne + (j + 1) * nf)
            rows = jy[:, j, :, :nx] @ S
            rows[:, :, nx:nx + ne] += jy[:, j, :, nx:nx + ne]
            rows[:, :, at] += jy[:, j, :, nx + ne:]
            jac[:, j * ny:(j + 1) * ny] = rows
            nxt = jx[:, j, :, :nx] @ S
            nxt[:, :, nx:nx + ne] += jx[:, j, :, nx:nx + ne]
            nxt[:, :, at] += jx[:, j, :, nx + ne:nx + ne + nf]
            nxt[:, :, nx + ne + (j + 1) * nf:nx + ne + (j + 2) * nf] += jx[:, j, :, nx + ne + nf:]
            S = nxt
        jac[:, ny * L:] = S
        return jac

    def residual(self, theta, nodes, dist) -> np.ndarray:
        """The residual vector of `_system` without the Jacobian."""
        r_meas, r_def, r_dist, _ = self.evaluate(theta, nodes, dist, jacobian=False)
        return self._stacked(r_meas, r_def, r_dist)

    def _stacked(self, r_meas, r_def, r_dist) -> np.ndarray:
        """The residual vector: piece by piece its readings (sample-major) and its defect, then the
        free disturbances' readings (the rows of `_system`'s Jacobian)."""
        res = [np.concatenate([r_meas[k].T.ravel(), r_def[k]]) for k in range(len(self.links))]
        if self.pr.nf:
            q, j = np.nonzero(self.d_mask)
            res.append(r_dist[q, j])
        return np.concatenate(res)

    def _system(self, theta, nodes, dist):
        """(the residual vector, its sparse Jacobian in scaled variables z = (theta / theta_scale,
        nodes / x_scale, free disturbances / d_scale) with rows piece by piece (readings, then the
        defect) and then the free disturbances' readings, the readings' residuals, the
        disturbances' residuals, how many pieces had no finite derivative: their sensitivities
        count 0)."""
        pr = self.pr
        r_meas, r_def, r_dist, jac = self.evaluate(theta, nodes, dist)
        L, ny, nx, ne, nf = pr.segment, pr.ny, pr.nx, pr.ne, pr.nf
        P, n_out = len(self.links), ny * L + nx
        # every piece's block at once: the readings weighted (a missing one 0), the defect scaled
        mask = self.mask.transpose(0, 2, 1).reshape(P, ny * L)       # L x ny -> sample-major like vec(Y)
        block = np.concatenate([jac[:, :ny * L] / np.tile(pr.sigma, L)[None, :, None] * mask[:, :, None],
                                jac[:, ny * L:] / (self.defect_std * pr.x_scale)[None, :, None]], axis=1)
        finite = np.isfinite(block).reshape(P, -1).all(axis=1)
        # a piece that passes where the model has no finite derivative (a quotient through its pole, a
        # kink evaluated at it): there its sensitivities count 0, and the fit says so
        kinks = int(np.sum(~finite))
        if kinks:
            block = np.where(np.isfinite(block), block, 0.0)
        # per piece and column: the unknown it is (its node, the parameters, its free disturbances) and
        # the scale of it (0: not an unknown, a held theta or a padded column, the last sample again)
        column = np.empty((P, jac.shape[2]), dtype=np.int64)
        scale = np.empty((P, jac.shape[2]))
        column[:, :nx] = ne + self.first[:, None] * nx + np.arange(nx)[None, :]
        scale[:, :nx] = pr.x_scale[None, :]
        column[:, nx:nx + ne] = np.arange(ne)[None, :]
        scale[:, nx:nx + ne] = 0.0 if self.fix_theta else pr.theta_scale[None, :]
        if nf:
            cc = np.arange(nf * (L + 1))
            column[:, nx + ne:] = self.d_col + self.samples[:, cc // nf] * nf + (cc % nf)[None, :]
            scale[:, nx + ne:] = np.where(np.repeat(self.own, nf, axis=1), np.tile(pr.d_scale, L + 1)[None, :], 0.0)
        values = block * scale[:, None, :]
        k, r, c = np.nonzero(values)
        rows, cols, vals = [k * n_out + r], [column[k, c]], [values[k, r, c]]
        # the defect's -I on the next node
        rows.append((np.arange(P)[:, None] * n_out + ny * L + np.arange(nx)[None, :]).ravel())
        cols.append((ne + self.next[:, None] * nx + np.arange(nx)[None, :]).ravel())
        vals.append(np.tile(-pr.x_scale / (self.defect_std * pr.x_scale), P))
        offset = P * n_out
        if nf:
            q, j = np.nonzero(self.d_mask)
            rows.append(offset + np.arange(len(q))), cols.append(self.d_col + q * nf + j)
            vals.append(pr.d_scale[j] / pr.d_sigma[j])
            offset += len(q)
        n_cols = self.d_col + self.d_read.shape[0] * nf
        J = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(offset, n_cols))
        return self._stacked(r_meas, r_def, r_dist), J, r_meas, r_dist, kinks

    def reading_rows(self, fit: Fit) -> sp.csr_matrix:
        """The rows of the weighted readings in the fit's Jacobian (the defects' rows left out; the
        free disturbances' readings kept)."""
        L, ny, nx = self.pr.segment, self.pr.ny, self.pr.nx
        piece = np.concatenate([np.ones(ny * L, dtype=bool), np.zeros(nx, dtype=bool)])
        keep = np.concatenate([np.tile(piece, len(self.links)), np.ones(int(np.sum(self.d_mask)), dtype=bool)])
        return fit.jacobian[np.flatnonzero(keep)]

    def _fit(self, theta, nodes, dist, cost, iterations, J, r_meas, r_dist, converged, message, free, kinks) -> Fit:
        return Fit(theta, nodes, cost, iterations, np.where(self.mask, r_meas, np.nan), J, converged, message, free,
                   kinks, dist, np.where(self.d_mask, r_dist, np.nan))

    def refresh(self, fit: Fit) -> Fit:
        """The fit's residuals and Hessian again at its solution (after the weights changed)."""
        r, J, r_meas, r_dist, kinks = self._system(fit.theta, fit.nodes, fit.disturbances)
        return self._fit(fit.theta, fit.nodes, fit.disturbances, 0.5 * float(r @ r), fit.iterations, J, r_meas,
                         r_dist, fit.converged, fit.message, fit.free, kinks)

    def solve(self, theta0, nodes0, bounds, dist0=None) -> Fit:
        """The fit from (theta0, nodes0, dist0: the free disturbances, by default their smoothed
        readings), through the STAGES of defect weight and jump width."""
        fit = None
        iterations = 0
        dist0 = self.pr.d_start() if dist0 is None else dist0
        for std, width, cap in STAGES:
            self.defect_std, self.width, self.cap = std, width, cap
            fit = self._solve(theta0, nodes0, dist0, bounds, STEP_TOLERANCE["exact" if width == 0 else "smoothed"])
            theta0, nodes0, dist0 = fit.theta, fit.nodes, fit.disturbances
            iterations += fit.iterations
        fit.iterations = iterations
        return fit

    def _solve(self, theta0, nodes0, dist0, bounds, step_tolerance: float = 0.0) -> Fit:
        pr = self.pr
        nx, ne, nf = pr.nx, pr.ne, pr.nf
        theta, nodes, dist = theta0.astype(float).copy(), nodes0.astype(float).copy(), dist0.astype(float).copy()
        lo = np.array([b[0] if b[0] is not None else -np.inf for b in bounds])
        hi = np.array([b[1] if b[1] is not None else np.inf for b in bounds])
        r, J, r_meas, r_dist, kinks = self._system(theta, nodes, dist)
        cost = 0.5 * float(r @ r)
        lam = 1e-3
        it = 0
        converged = False
        message = "the iteration limit was reached"
        n_cols = J.shape[1]
        for it in range(1, MAX_ITERATIONS + 1):
            self.progress.expect(1)
            self.progress.advance()
            H = (J.T @ J).tocsc()
            g = J.T @ r
            if self.fix_theta and ne:
                H = H[ne:, ne:]
                g = g[ne:]
            diag = H.diagonal().copy()
            diag[diag <= 0] = 1.0
            improved = False
            for _ in range(12):
                A = H + sp.diags(lam * diag)
                try:
                    factor = self._factor(A)
                    step = -factor.solve(g)
                except RuntimeError:
                    lam *= 10.0
                    continue
                full = np.zeros(n_cols)
                if self.fix_theta and ne:
                    full[ne:] = step
                else:
                    full = step
                new_theta = np.clip(theta + full[:ne] * pr.theta_scale, lo, hi) if ne else theta
                new_nodes = nodes + (full[ne:self.d_col].reshape(-1, nx) * pr.x_scale[None, :])
                new_dist = dist + (full[self.d_col:].reshape(-1, nf) * pr.d_scale[None, :]) if nf else dist
                r_new = self.residual(new_theta, new_nodes, new_dist)
                new_cost = 0.5 * float(r_new @ r_new)
                if np.isfinite(new_cost) and new_cost < cost:
                    improved = True
                    r_new, J_new, rm_new, rd_new, kinks_new = self._system(new_theta, new_nodes, new_dist)
                    break
                lam *= 10.0
            if not improved:
                converged = True
                message = "no step lowers the cost further"
                break
            decrease = (cost - new_cost) / max(cost, 1e-300)
            theta, nodes, dist, r, J, r_meas, r_dist, cost, kinks = (new_theta, new_nodes, new_dist, r_new, J_new,
                                                                    rm_new, rd_new, new_cost, kinks_new)
            lam = max(lam / 10.0, 1e-12)
            if decrease < COST_TOLERANCE:
                converged = True
                message = "the cost no longer decreases"
                break
            if step_tolerance and ne and not self.fix_theta and self._settled(factor, full[:ne], cost, J.shape,
                                                                                step_tolerance):
                converged = True
                message = f"every parameter's step below {step_tolerance:g} of its standard deviation"
                break
        free = np.ones(ne, dtype=bool)
        if ne:
            span = np.maximum(np.abs(theta), 1e-300)
            free = ~((np.isfinite(lo) & (theta - lo <= 1e-9 * span)) | (np.isfinite(hi) & (hi - theta <= 1e-9 * span)))
        return self._fit(theta, nodes, dist, cost, it, J, r_meas, r_dist, converged, message, free, kinks)


    def _factor(self, A) -> "_Ordered":
        """The LU factors of the damped normal equations A (symmetric positive definite: no pivoting)
        in `order` (with theta held, the order without the parameters)."""
        order = self.order
        if A.shape[0] != len(order):            # theta held: its rows and columns are not in A
            ne = self.pr.ne
            order = order[order >= ne] - ne
        A = A.tocsr()[order][:, order].tocsc()
        return _Ordered(spla.splu(A, permc_spec="NATURAL", diag_pivot_thresh=0.0, options={"SymmetricMode": True}),
                        order)

    @staticmethod
    def _settled(factor, step: np.ndarray, cost: float, shape: tuple[int, int], tolerance: float) -> bool:
        """Did the step move every parameter (the first len(step) unknowns, scaled) by less than
        `tolerance` of its standard deviation?  The variances are the diagonal of the damped normal
        equations' inverse (`factor`, its LU) times the residual variance (2 cost per degree of
        freedom): those of the step's own damping (see STEP_TOLERANCE for what that means where the
        damping is large)."""
        ne = len(step)
        unit = np.zeros((shape[1], ne))
        unit[np.arange(ne), np.arange(ne)] = 1.0
        variance = np.diag(factor.solve(unit))[:ne] * 2.0 * cost / max(shape[0] - shape[1], 1)
        return bool(np.all(np.abs(step) < tolerance * np.sqrt(np.maximum(variance, 0.0))))


class _Ordered:
    """An LU factorization of a matrix taken in the order `order`, solving in the original one."""

    def __init__(self, lu, order: np.ndarray):
        self.lu, self.order = lu, order

    def solve(self, b: np.ndarray) -> np.ndarray:
        x = np.empty_like(b, dtype=float)
        x[self.order] = self.lu.solve(np.ascontiguousarray(b[self.order]))
        return x


def parameter_covariance(problem: Problem, fit: Fit, dof: int, readings: sp.csr_matrix) -> tuple[np.ndarray, float, np.ndarray]:
    """(the covariance of the estimated parameters in their units, the residual variance factor s^2,
    the parameters' information with the nodes eliminated, scaled: the Schur complement S of the
    nodes' block of the Gauss-Newton Hessian H, which `identifiability` reads).  The covariance is
    the fit's own sandwich, s^2 E' J_m' J_m E with E the parameters' columns of H^-1 (from the block
    inverse: S^-1 over -C^-1 B' S^-1, C the nodes' block, B the parameters' coupling to it) and J_m
    the readings' rows (`readings`, `Solver.reading_rows`): the defects, soft in the fit, are no noise
    of the plant, so the readings alone carry the scatter (the plain S^-1 counted them as if they
    were, and its intervals were about three times too wide on random plants;
    bench_identify_coverage)."""
    ne = problem.ne
    H = fit.hessian
    r2 = np.nansum(fit.residuals ** 2) + np.nansum(fit.disturbance_residuals ** 2)
    s2 = float(r2 / max(dof, 1))
    if ne == 0:
        return np.zeros((0, 0)), s2, np.zeros((0, 0))
    A = H[:ne, :ne].toarray()
    B = H[:ne, ne:].toarray()
    C = H[ne:, ne:].tocsc()
    try:
        lu = spla.splu(C)
    except RuntimeError:
        # a node the records do not determine: a ridge of 1e-12 of the largest curvature (the
        # parameters' covariance then holds what the records determine; identifiability names what
        # they do not)
        ridge = 1e-12 * max(float(np.max(np.abs(H.diagonal()))), 1e-300)
        lu = spla.splu((C + ridge * sp.identity(C.shape[0], format="csc")).tocsc())
    coupled = lu.solve(B.T)                          # C^-1 B'
    schur = A - B @ coupled
    schur = 0.5 * (schur + schur.T)
    try:
        inv = np.linalg.inv(schur)
    except np.linalg.LinAlgError:
        inv = np.linalg.pinv(schur)
    spread = readings @ np.vstack([inv, -coupled @ inv])
    sandwich = spread.T @ spread
    cov = s2 * 0.5 * (sandwich + sandwich.T) * np.outer(problem.theta_scale, problem.theta_scale)
    return cov, s2, schur


def identifiability(names: list[str], schur: np.ndarray, theta: np.ndarray, scale: np.ndarray,
                    limit: float = 1e10) -> tuple[list[str], set[str]]:
    """(messages naming the parameters these records cannot tell apart, their names): the directions
    (in relative terms) of the parameter block of the Hessian whose curvature is below 1/limit of the
    largest, with the combination that is determined."""
    if len(names) == 0:
        return [], set()
    rel = np.abs(theta) / scale
    rel[rel == 0] = 1.0
    H = schur * np.outer(rel, rel)             # curvature per relative change of each parameter
    w, v = np.linalg.eigh(0.5 * (H + H.T))
    top = max(float(w[-1]), 1e-300)
    out, undetermined = [], set()
    for k in range(len(w)):
        if w[k] > top / limit:
            continue
        involved = [names[i] for i in range(len(names)) if abs(v[i, k]) > 0.1]
        undetermined.update(involved)
        if len(involved) == 1:
            out.append(f"{involved[0]} is not determined by these records (its relative curvature is "
                       f"{w[k] / top:.1e} of the best-determined direction): excite it or do not estimate it")
            continue
        # the determined combination: the direction orthogonal to the null one within the involved set
        sub = [i for i in range(len(names)) if names[i] in involved]
        null = v[sub, k]
        determined = " + ".join(f"{-c if c < 0 else c:.2g} ln {names[i]}" if c > 0 else f"(-{-c:.2g}) ln {names[i]}"
                                for i, c in zip(sub, _orthogonal(null)))
        out.append(f"{', '.join(involved)} cannot be told apart by these records (condition "
                   f"{top / max(w[k], 1e-300):.1e}): they determine {determined}, not each")
    return out, undetermined


def _orthogonal(null: np.ndarray) -> np.ndarray:
    """A unit vector orthogonal to `null` in its span's plane of largest weight (for two: the
    rotation by 90 degrees; for more: the projection of the all-ones direction)."""
    if len(null) == 2:
        out = np.array([null[1], -null[0]])
        return out if out[0] >= 0 else -out
    ones = np.ones(len(null))
    out = ones - null * (null @ ones) / (null @ null)
    norm = np.linalg.norm(out)
    return out / norm if norm > 0 else ones / math.sqrt(len(null))
