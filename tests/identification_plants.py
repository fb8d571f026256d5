"""Random plants for the identification round trip (hypothesis), independent of the zoo.

A damped oscillator driven by its input and a random bounded nonlinearity of its state:
x1' = x2, x2' = -a x1 - b x2 + c tanh(T(x1, x2)) + k u, T a random expression tree over the whole
whitelist (tests/trees.py), the position measured with white noise.  The truth (a, b, c, k) is
random in its range, the model file's values are guesses 20-45 % off; the record is simulated here,
not by synth: the tree written out by SymPy and NumPy, RK4 with 40 substeps a sample, the input a
multi-sine held over each sample.  `case` gives the record and the model text, or None where the
tree makes the simulation leave the finite numbers."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import sympy
from hypothesis import strategies as st

from helpers import rk4
from trees import expressions

#: (name, lower bound, upper bound of the truth, declared min, declared max)
PARAMETERS = (("a", 1.0, 6.0, 0.1, 30.0), ("b", 0.5, 3.0, 0.05, 15.0), ("c", 0.5, 3.0, 0.0, 10.0),
              ("k", 0.5, 3.0, 0.05, 15.0))
NOISE = 1e-3
PERIOD = 0.02
SAMPLES = 750
SUBSTEPS = 40

MODEL = """name: random_oscillator
states:
  x1: {{min: -10, max: 10}}
  x2: {{min: -50, max: 50}}
inputs:
  u: {{min: -5, max: 5}}
outputs: {{y: x1}}
parameters:
{parameters}
definitions:
  T: "{tree}"
dynamics:
  x1: x2
  x2: -a*x1 - b*x2 + c*tanh(T) + k*u
measurements:
  pos: {{expr: x1, noise: {noise}}}
"""

#: (tree, truth fractions in [0, 1] per parameter, guess factors, noise seed, input phases)
cases = st.tuples(expressions(("x1", "x2"), max_leaves=6),
                  st.tuples(*[st.floats(0.0, 1.0)] * len(PARAMETERS)),
                  st.tuples(*[st.sampled_from((0.55, 0.7, 0.8, 1.2, 1.3, 1.45))] * len(PARAMETERS)),
                  st.integers(0, 2 ** 16), st.floats(0.0, 2 * math.pi))


def case(spec, directory: Path):
    """(model path, record path, truth) of one spec of `cases`, or None where the record is not finite."""
    tree, fractions, guesses, seed, phase = spec
    truth = {name: lo + f * (hi - lo) for (name, lo, hi, _, _), f in zip(PARAMETERS, fractions)}
    x1, x2 = sympy.symbols("x1 x2")
    try:
        shape = sympy.lambdify((x1, x2), sympy.tanh(sympy.sympify(tree, locals={"x1": x1, "x2": x2})), "numpy")
    except (sympy.SympifyError, TypeError, ValueError, ZeroDivisionError):
        return None
    t = np.arange(SAMPLES) * PERIOD
    u = np.sin(0.9 * t) + 0.8 * np.sin(2.7 * t + phase) + 0.6 * np.sin(6.1 * t + 2 * phase)

    def f(x, command):
        with np.errstate(all="ignore"):
            bend = np.asarray(shape(x[0], x[1]), dtype=float)
        return np.array([x[1], -truth["a"] * x[0] - truth["b"] * x[1] + truth["c"] * bend + truth["k"] * command])

    x = np.zeros(2)
    states = [x]
    h = PERIOD / SUBSTEPS
    for command in u[:-1]:
        x = rk4(lambda z, c=command: f(z, c), x, h, SUBSTEPS)
        states.append(x)
    positions = np.array([s[0] for s in states])
    if not np.isfinite(positions).all() or np.abs(positions).max() > 9.0:
        return None
    readings = positions + np.random.default_rng(seed).normal(0.0, NOISE, SAMPLES)
    record = directory / "record.csv"
    np.savetxt(record, np.column_stack([t, u, readings]), delimiter=",", header="t,u,pos", comments="",
               fmt="%.10g")
    lines = [f"  {name}: {{value: {truth[name] * g:.6g}, min: {lo}, max: {hi}}}"
             for (name, _, _, lo, hi), g in zip(PARAMETERS, guesses)]
    model = directory / "random_oscillator.yaml"
    model.write_text(MODEL.format(parameters="\n".join(lines), tree=tree.replace('"', "'"), noise=NOISE))
    return model, record, truth


def loaded(spec, directory: Path):
    """(the model loaded, its record read, truth) of one spec of `cases`, or None (see `case`;
    also where the loader refuses the tree, with its located line: an exponent over its limit)."""
    import synth
    from synth.errors import ModelError
    from synth.identification.data import read_record
    made = case(spec, directory)
    if made is None:
        return None
    model_path, record, truth = made
    try:
        model = synth.load_model(str(model_path))
    except ModelError as exc:
        assert str(exc).startswith(f"{model_path}:"), exc           # refused as a user's file is
        return None
    return model, read_record(model, record), truth
