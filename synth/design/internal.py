"""Internal dynamics that exact tracking leaves to the plant, said as they are where they decide.

Where n - sum(r) > 0 the law fixes the outputs and their derivatives and leaves the rest of the
state to the zero dynamics.  Poles, the sample time and the estimator's tuning shape the loop they
set (the tracking error, the estimator, the actuators: `sampled_loop`'s rho on the quotient by the
internal directions); they do not touch the internal dynamics.  Where those are unstable -- at a
scenario's equilibrium (the analysis' eigenvalues) or along its run (`LoopCase.internal`) --
no design can help, and the build, `synth design` and `synth analyze` say so: which states, the
eigenvalues or the growth, and what can help instead: another output (for a single output, the
states that as the output leave no internal dynamics at all), or the user's acceptance,
`controller: {internal_dynamics: accepted}`, with which the law ships and every build says where its
loop is unstable.

Example:
    >>> from synth import analyze, derive_law, load_model
    >>> law = derive_law(analyze(load_model("tests/models/published/pvtol.yaml")))
    >>> "zero dynamics" in zero_dynamics_cause(law)
    True
"""
from __future__ import annotations

from dataclasses import replace

from synth.errors import BuildError, SynthError

#: models with more states are not searched for other outputs (an analysis per state)
MAX_STATES_SEARCHED = 8


def growing(cases) -> list:
    """The declared plants on which the internal dynamics grow along some scenario's run."""
    return [c for c in cases if c.internal_growing]


def zero_dynamics_cause(law, cases=()) -> str | None:
    """What the zero dynamics do where they decide (None where they do not): unstable at the
    equilibrium of a scenario, or growing along a run on a declared plant."""
    zd = law.analysis.zero_dynamics
    if zd is None or zd.dimension == 0:
        return None
    states = ", ".join(zd.coordinates) or f"{zd.dimension} internal state(s)"
    parts = []
    for eq in zd.unstable_equilibria:
        worst = max(eq.eigenvalues, key=lambda z: z.real)
        at = f"scenario '{eq.scenario}'" if eq.scenario else "the sampled operating point"
        parts.append(f"unstable at the equilibrium of {at} (eigenvalue {worst.real:.4g}{worst.imag:+.4g}j)")
    rising = growing(cases)
    if rising:
        worst = max(rising, key=lambda c: max(c.internal[n] for n in c.internal_growing))
        name = max(worst.internal_growing, key=worst.internal.get)
        scenarios = sorted({n for c in rising for n in c.internal_growing})
        parts.append(f"growing along the runs of {', '.join(scenarios)} on {len(rising)} of {len(cases)} declared "
                     f"plants (worst {worst.label}: rho {worst.internal[name]:.4f} per sample in {name})")
    if not parts:
        return None
    return (f"the zero dynamics ({states}) are {'; '.join(parts)}: exact tracking of the outputs leaves them to the "
            "plant, so no poles, sample time or observer tuning can change them")


def remedies(model) -> str:
    """What can help where the zero dynamics decide: other outputs, or the acceptance."""
    candidates = other_outputs(model)
    if candidates:
        other = (f"another output: as the output, {', '.join(candidates)} leave{'s' if len(candidates) == 1 else ''} "
                 "no internal dynamics (full relative degree)")
    elif len(model.outputs) == 1 and len(model.states) <= MAX_STATES_SEARCHED:
        other = ("another output (no state alone has full relative degree here; a combination of states may: a "
                 "flat output of the plant, where one is known)")
    else:
        other = "another choice of outputs"
    return (f"what can: {other}, or declare `controller: {{internal_dynamics: accepted}}` to ship the law with "
            "its internal dynamics unstable (every build then says where)")


def other_outputs(model) -> tuple[str, ...]:
    """For a model with one output: the states that, as the output, have relative degree n (no
    internal dynamics at all), each found by an analysis of the model with that output alone."""
    from synth.model.model import Named
    from synth.symbolic.analysis import analyze
    if len(model.outputs) != 1 or len(model.states) > MAX_STATES_SEARCHED:
        return ()
    out = []
    for s in model.states:
        trial = replace(model, outputs=(Named(model.outputs[0].name, s.sym),), controller=None, scenarios=(),
                        measurements=(), estimator=None, reference_filter=None, plant=None, digest="")
        try:
            if analyze(trial).internal_dynamics_dim == 0:
                out.append(s.name)
        except SynthError:
            continue
    return tuple(out)


def check_internal(law, cases, where: dict) -> list[str]:
    """Refuse (BuildError at `where`) a law whose zero dynamics decide, unless the model accepts them;
    where it does, the lines that say where its loop is unstable."""
    cause = zero_dynamics_cause(law, cases)
    if cause is None:
        return []
    if not law.model.internal_dynamics_accepted:
        raise BuildError(f"{cause}; {remedies(law.model)}", **where)
    return [f"{cause}: accepted (controller.internal_dynamics), the law ships with them"]
