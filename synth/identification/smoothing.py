"""The model's jumps in a state, smoothed over a width: the fit's continuation through them.

A plant whose equations jump across a surface g(x) = 0 (a Coulomb friction's sign at v = 0)
has a fit cost that jumps too: where a node's state or a parameter moves a reading across the
surface, the cost changes by a step the Gauss-Newton model does not see, and Levenberg-Marquardt
stalls with its steps rejected one after another (the cylinder's round trip stopped at 1,089
where the truth costs 212).  The fit therefore starts on the model with each jump blended over a
width, narrows it, and ends on the model itself:

    Piecewise((a, g >= 0), (b, True))  ->  a (1 + tanh(g / w)) / 2 + b (1 - tanh(g / w)) / 2
    sign(g)                            ->  tanh(g / w)

with w = `width` times g's typical magnitude (its root mean square over the analysis' sampling
domain).  Only the surfaces `symbolic.jumps.jump_surfaces` finds are blended (where the pieces
differ on the surface: a kink such as sign(p0 - x3) sqrt(|p0 - x3|) stays as it is); the inputs'
branches stay exact (the input is held over a sample).  At `width` 0 the function is the
model's, bit for bit: the blend is behind an `if_else` on the width.

Example:
    >>> from synth import load_model
    >>> m = load_model("examples/hydraulic_cylinder.yaml")
    >>> f, p = smoothed_plant(m), [q.value for q in m.parameters]
    >>> x = [0.25, 1e-4, 30e5, 40e5]         # at 0.1 mm/s the friction is F_c + F_s, 498 N
    >>> exact, blended = (float(f(x, [0.1], [0.0], p, w)[1]) for w in (0.0, 0.01))
    >>> exact == float(plant_function(m)(x, [0.1], [0.0], p)[1])
    True
    >>> round((blended - exact) * 100.0)     # blended over 5.8 mm/s: nearly none of it (x2' in m/s^2 * m_ta)
    492
"""
from __future__ import annotations

import casadi as ca
import numpy as np
import sympy

from synth.emit.casadi.function import plant_function  # noqa: F401 (the example)
from synth.model.model import Model
from synth.symbolic.casadi_bridge import Translator
from synth.symbolic.domain import sample
from synth.symbolic.jumps import _margin, jump_surfaces


#: RK4 substeps per sample of the fit: a smooth model's error is far below any sensor's noise at 10;
#: across a jump RK4 is only first-order accurate (a reversal under Coulomb friction chatters by a
#: step's worth of velocity), so a model with a jump in a state is integrated as finely as `synth
#: simulate` integrates its plant (the cylinder's round trip at 10: F_s +7.3 %, f_vi +2.7 %; at 40
#: +2.7 % and +1.9 %, the rest of the bias the force sensor's noise, `shooting.Problem.free_d`)
SMOOTH_SUBSTEPS = 10
JUMP_SUBSTEPS = 40


def fit_substeps(model: Model) -> int:
    """The RK4 substeps per sample the fit integrates `model` with (see JUMP_SUBSTEPS)."""
    return JUMP_SUBSTEPS if surface_scales(model) else SMOOTH_SUBSTEPS


class _Blending(Translator):
    """Translator that blends the given jump surfaces over `width` times their scale."""

    def __init__(self, env, surfaces: dict, width: ca.SX, states, inputs):
        super().__init__(env)
        self.surfaces = surfaces
        self.width = width
        self.states, self.inputs = states, inputs

    def _blend(self, g: sympy.Expr, exact, smooth_of):
        w = self.width * self.surfaces[g]
        z = self(g) / ca.if_else(w > 0, w, 1.0)
        return ca.if_else(self.width > 0, smooth_of(ca.tanh(z)), exact)

    def _convert(self, e: sympy.Basic):
        if isinstance(e, sympy.Piecewise):
            *pieces, (last, _) = e.args
            out = self(last)
            for value, cond in reversed(pieces):
                g = _margin(cond, self.states, self.inputs)
                high, exact = self(value), ca.if_else(self(cond), self(value), out)
                if g in self.surfaces:
                    out = self._blend(g, exact, lambda t, hi=high, lo=out: _mixed(hi, lo, t))
                else:
                    out = exact
            return out
        if isinstance(e, sympy.sign) and e.args[0] in self.surfaces:
            return self._blend(e.args[0], ca.sign(self(e.args[0])), lambda t: t)
        return super()._convert(e)


def _mixed(high, low, t):
    """high (1 + t) / 2 + low (1 - t) / 2, and exactly one piece where the other's weight is 0 (the
    other piece may be huge there: a Stribeck exp(|v| / c_s) on the wrong side of v = 0)."""
    w_high, w_low = (1 + t) / 2, (1 - t) / 2
    return ca.if_else(w_low == 0, high, ca.if_else(w_high == 0, low, high * w_high + low * w_low))


def surface_scales(model: Model) -> dict[sympy.Expr, float]:
    """Each jump surface g of the model with its typical magnitude (root mean square over the
    analysis' sampling domain; 1 where that is 0 or not finite)."""
    points = sample(model, count=8)
    known = dict(points)
    known.update(model.parameter_values)
    scales = {}
    for g in jump_surfaces(model, points):
        free = sorted(g.free_symbols, key=str)
        try:
            values = np.asarray(sympy.lambdify(free, g, modules="numpy")(*[known[s] for s in free]), dtype=float)
            rms = float(np.sqrt(np.mean(values ** 2)))
        except (KeyError, TypeError, ValueError):
            rms = 0.0
        scales[g] = rms if np.isfinite(rms) and rms > 0 else 1.0
    return scales


def smoothed_plant(model: Model) -> ca.Function:
    """`plant(x, u, dist, p, width) -> xdot`: the model's state equations with every jump in a
    state blended over `width` times its surface's scale (0: the model itself)."""
    x = ca.SX.sym("x", len(model.states))
    u = ca.SX.sym("u", len(model.inputs))
    d = ca.SX.sym("dist", len(model.disturbances))
    p = ca.SX.sym("p", len(model.parameters))
    width = ca.SX.sym("width")
    env = dict(zip(model.state_syms, ca.vertsplit(x)))
    env.update(zip(model.input_syms, ca.vertsplit(u)))
    env.update(zip(model.disturbance_syms, ca.vertsplit(d)))
    env.update(zip([q.sym for q in model.parameters], ca.vertsplit(p)))
    tr = _Blending(env, surface_scales(model), width, {s.sym: s.name for s in model.states},
                   set(model.input_syms))
    tr.bind([(dd.sym, dd.expr) for dd in model.definitions])
    xdot = ca.vertcat(*[tr(f) for f in model.dynamics])
    return ca.Function(f"{model.name}_smoothed_plant", [x, u, d, p, width], [xdot])
