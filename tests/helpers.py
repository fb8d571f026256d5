"""Shared test helpers: building laws, compiling generated C, calling it through ctypes."""
from __future__ import annotations

import ctypes
import functools
import importlib.util
import shutil
import subprocess
from pathlib import Path

import numpy as np

import synth
from synth.emit.c.code import emit_c, params_struct

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "tests" / "models"
CYLINDER = ROOT / "examples" / "hydraulic_cylinder.yaml"
STRICT = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-Wshadow", "-Wconversion",
          "-Wcast-qual", "-Wstrict-prototypes", "-Wmissing-prototypes"]
FLOAT_STRICT = ["-Wdouble-promotion", "-Wfloat-conversion"]
ZOO = ["first_order", "pendulum", "mimo", "decouplable", "unreached", "valves2", "mimo_valves",
       "nonsmooth", "signed_input", "pow_minus_one", "hidden_zero", "hidden_zero_numbers", "late_definition",
       "switched_definition", "hidden_disturbance", "measured_cart", "series_dc_start", "scheduled_cart"]
PUBLISHED = MODELS / "published"


def rk4(deriv, z, h: float, substeps: int):
    """z after `substeps` classic RK4 steps of h on z' = deriv(z): the tests' own integrator of a
    plant, independent of synth's."""
    for _ in range(substeps):
        k1 = deriv(z)
        k2 = deriv(z + h / 2 * k1)
        k3 = deriv(z + h / 2 * k2)
        k4 = deriv(z + h * k3)
        z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return z


def published_models() -> list[tuple[Path, list[int] | None]]:
    """Every published plant with the relative degree its source gives (None: no vector relative degree)."""
    out = []
    for path in sorted(PUBLISHED.glob("*.yaml")):
        line = next(ln for ln in path.read_text().splitlines() if ln.startswith("# published_relative_degree:"))
        value = line.split(":", 1)[1].strip()
        out.append((path, None if value.startswith("none") else [int(v) for v in value.strip("[]").split(",")]))
    return out


#: every model with a law: the cylinder, the zoo and the published plants that have one
LAW_MODELS = [str(CYLINDER)] + [str(MODELS / f"{z}.yaml") for z in ZOO] + [
    str(p) for p, r in published_models() if r is not None and "controller:" in p.read_text()]


@functools.lru_cache(maxsize=None)
def law_of(path: str):
    return synth.derive_law(synth.analyze(synth.load_model(path)))


def analyze_error(text: str, tmp_path: Path, capsys) -> tuple[Path, str]:
    """`synth analyze` on a model file of `text`: it must exit 1 with one line on standard error;
    (the file's path, that line)."""
    from synth.cli import main
    path = tmp_path / "m.yaml"
    path.write_text(text)
    assert main(["analyze", str(path)]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return path, err


#: the example's `controller: jump_side` line (docs/guides/design.md, "Sticking at a reversal")
JUMP_SIDE_LINE = "  jump_side: {x2: 0.005}\n"


def cylinder_text(jump_side_line: str = JUMP_SIDE_LINE) -> str:
    """The example's text with its jump_side line replaced by `jump_side_line`; "" gives the paper's
    model (the friction's side from x2 everywhere: eq. 19 as printed)."""
    text = CYLINDER.read_text()
    assert text.count(JUMP_SIDE_LINE) == 1
    return text.replace(JUMP_SIDE_LINE, jump_side_line)


@functools.lru_cache(maxsize=None)
def paper_model():
    """The example without jump_side (the paper's law, its own poles: no design file beside it)."""
    return synth.load_model_text(cylinder_text(""), "paper_cylinder.yaml")


@functools.lru_cache(maxsize=None)
def paper_law():
    return synth.derive_law(synth.analyze(paper_model()))


def chain_module():
    spec = importlib.util.spec_from_file_location("chain", ROOT / "bench" / "chain.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def fuzz_settings(examples: int):
    """Hypothesis settings of the property tests: `examples` derandomized examples in `make test`;
    with SYNTH_FUZZ_SCALE=k (`make fuzz`) k times as many, from a fresh random seed each run."""
    import os
    from hypothesis import HealthCheck, Phase, settings
    scale = int(os.environ.get("SYNTH_FUZZ_SCALE", "0"))
    return settings(max_examples=examples * max(scale, 1), deadline=None, derandomize=scale == 0,
                    database=None, phases=[Phase.generate], print_blob=scale > 0,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def have(tool: str) -> bool:
    return shutil.which(tool) is not None


def write_sources(law, real: str, directory: Path) -> tuple[Path, Path]:
    """The C of `law` as plain files in `directory` (next to objects and libraries of the tests)."""
    name = law.model.name
    directory.mkdir(parents=True, exist_ok=True)
    for rel, text in emit_c(law, real).items():
        (directory / rel).write_text(text, encoding="utf-8")
    return directory / f"{name}.c", directory / f"{name}.h"


def compile_object(source: Path, real: str, compiler: str = "gcc", extra=()) -> subprocess.CompletedProcess:
    flags = STRICT + (FLOAT_STRICT if real == "float" else []) + list(extra)
    return subprocess.run([compiler, *flags, "-O2", "-c", str(source), "-o", str(source.with_suffix(".o"))],
                          capture_output=True, text=True)


class CController:
    """The generated controller compiled as a shared library and called via ctypes."""

    def __init__(self, law, real: str, directory: Path):
        source, _ = write_sources(law, real, directory)
        lib = directory / f"lib{law.model.name}_{real}.so"
        subprocess.run(["gcc", "-std=c99", "-O2", "-shared", "-fPIC", str(source), "-o", str(lib), "-lm"],
                       check=True, capture_output=True)
        self.dll = ctypes.CDLL(str(lib))
        self.ctype = ctypes.c_double if real == "double" else ctypes.c_float
        self.np_type = np.float64 if real == "double" else np.float32
        self.fn = getattr(self.dll, f"{law.model.name}_control")
        ptr = ctypes.POINTER(self.ctype)
        self.fn.argtypes = [ptr, ptr, ptr, ptr, ptr]
        self.fn.restype = ctypes.c_int
        self.law = law
        #: the params fields (model parameters, then gains), as the CasADi function takes them
        self.param_values = np.array([v for _, v, *_ in synth.emit.c.code.Interface.of(law).params])
        self.default_params = params_struct(self.dll, law, dtype=self.np_type)
        self.nu = len(law.model.inputs)

    def _ptr(self, array):
        return array.ctypes.data_as(ctypes.POINTER(self.ctype))

    def __call__(self, x, ref, dist, params=None):
        with np.errstate(over="ignore"):  # 1e300 becomes Inf in float32, on purpose
            x, ref, dist = (np.atleast_2d(np.asarray(a, dtype=self.np_type)) for a in (x, ref, dist))
        # values for the fields; derived[] from the library's own <name>_params_update
        p = self.default_params if params is None else params_struct(self.dll, self.law, params, self.np_type)
        u = np.zeros((x.shape[0], self.nu), dtype=self.np_type)
        status = np.zeros(x.shape[0], dtype=int)
        empty = np.zeros(1, dtype=self.np_type)
        for k in range(x.shape[0]):
            xk = np.ascontiguousarray(x[k])
            rk = np.ascontiguousarray(ref[k]) if ref.shape[1] else empty
            dk = np.ascontiguousarray(dist[k]) if dist.shape[1] else empty
            uk = np.zeros(self.nu, dtype=self.np_type)
            status[k] = self.fn(self._ptr(p), self._ptr(xk), self._ptr(rk), self._ptr(dk), self._ptr(uk))
            u[k] = uk
        return u.astype(float), status


def random_inputs(law, n: int, seed: int = 0):
    """Random states where the plant lives (its sampling domain; pressures in [pt, p0] for the cylinder)."""
    from synth.symbolic.domain import sample
    rng = np.random.default_rng(seed)
    m = law.model
    if m.name == "hydraulic_cylinder":
        ranges = {"x1": (0.0, 0.5), "x2": (-0.2, 0.2), "x3": (1.5e5, 79e5), "x4": (1.5e5, 79e5)}
        x = np.stack([rng.uniform(*ranges[s.name], n) for s in m.states], axis=1)
    else:
        points = sample(m, count=n, seed=seed)
        x = np.stack([points[s.sym] for s in m.states], axis=1)
        n = len(x)
    ref = np.stack([rng.normal(0, 0.3 if sig.order == 0 else 0.5 * 10 ** sig.order, n) +
                    (0.25 if sig.order == 0 else 0) for sig in law.references], axis=1) \
        if law.references else np.zeros((n, 0))
    scale = 1e4 if m.name == "hydraulic_cylinder" else 1.0
    dist = np.stack([rng.normal(0, scale, n) for _ in law.disturbances], axis=1) \
        if law.disturbances else np.zeros((n, 0))
    return x, ref, dist


GIVEN_POLES = 'poles: {y: [-300, "-50+50j", "-50-50j"]}'


@functools.lru_cache(maxsize=None)
def shipped_cylinder_text() -> str:
    """The example's text with the poles its recorded design ships in place of its own: a copy of
    the example, changed and written elsewhere, builds as the example does (its poles stable on
    every declared plant) without the design file, whose digest the copy would not match."""
    from synth.model.numbers import pole_text
    from synth.design.record import design_path, read_record
    text = CYLINDER.read_text()
    record = read_record(design_path(str(CYLINDER)))
    assert text.count(GIVEN_POLES) == 1
    return text.replace(GIVEN_POLES, f"poles: {{y: [{', '.join(pole_text(p) for p in record.poles['y'])}]}}")


#: the example's valve input as written, where a test adds its fallback
CYLINDER_U_END = "      lag: {max: 0.005}}"


def with_fallback(text: str, spec: str) -> str:
    """The cylinder's `text` (the example's or a copy) with `inputs.U.fallback: spec`."""
    assert text.count(CYLINDER_U_END) == 1
    return text.replace(CYLINDER_U_END, f"      lag: {{max: 0.005}}, fallback: {spec}}}")


def simulated_sample(runner, params, plant_vector, x, k: int) -> np.ndarray:
    """One sample of the simulated loop from state `x` at sample `k`: the compiled controller's
    command (no disturbance fed), then the compiled plant's RK4 with it held (no declared lag).
    `runner` is a ScenarioRunner, `params` its controller's params struct, `plant_vector` the
    plant's parameters in model order; the state after the sample."""
    compiled = runner.compiled
    x = np.ascontiguousarray(x, dtype=float)
    nu = len(runner.law.model.inputs)
    u, dist = np.zeros(nu), np.zeros(max(1, len(runner.law.disturbances)))
    ref = np.ascontiguousarray(runner.ref[k])
    compiled.control(params.ctypes.data, x.ctypes.data, ref.ctypes.data, dist.ctypes.data, u.ctypes.data)
    out, lo, hi = np.zeros(len(x)), np.zeros(len(x)), np.zeros(len(x))
    grid = np.ascontiguousarray(runner.dgrid[k])
    lag, lag_out = np.zeros(2 * nu), np.zeros(nu)
    pp = np.ascontiguousarray(plant_vector, dtype=float)
    h = runner.scenario.sample_time / runner.substeps
    compiled.advance(pp.ctypes.data, x.ctypes.data, out.ctypes.data, u.ctypes.data, lag.ctypes.data,
                     lag_out.ctypes.data, grid.ctypes.data, runner.substeps, h, lo.ctypes.data, hi.ctypes.data)
    return out


#: the noise of the random axis's position sensor (`random_axis_text`), as the model file writes it
RANDOM_AXIS_NOISE_TEXT = "1.0e-4"
RANDOM_AXIS_NOISE = float(RANDOM_AXIS_NOISE_TEXT)


def random_axis_text(name: str, f: str, g: str, *, x1_range: float, inputs: str, duration: float, reference: str,
                     sample_time: float, scenario_extra: str = "") -> str:
    """An axis x1' = x2, x2' = F + k (2 + sin(G)) u with random expression trees F and G (tests/trees.py),
    its position read by one sensor (noise RANDOM_AXIS_NOISE) and an EKF step: the random-plant tests of the
    firmware on sensors (test_random_fallback, test_random_refusals).  `inputs` is u's entry (its
    limits, a fallback), `scenario_extra` lines added to the scenario `track` (indented by four)."""
    return f"""name: {name}
states: {{x1: {{min: {-x1_range}, max: {x1_range}}}, x2: {{min: -4, max: 4}}}}
inputs: {{u: {inputs}}}
parameters:
  k: {{value: 1.0}}
outputs: {{y: x1}}
definitions:
  F: "{f}"
  G: "{g}"
dynamics:
  x1: x2
  x2: F + k*(2 + sin(G))*u
controller:
  poles: {{y: [-20, -25]}}
  sample_time: {sample_time}
measurements:
  pos: {{expr: x1, noise: {RANDOM_AXIS_NOISE_TEXT}}}
estimator: {{type: ekf}}
scenarios:
  track:
    duration: {duration}
    sample_time: {sample_time}
    reference: {{y: "{reference}"}}
    initial_state: {{x1: 0.0, x2: 0.0}}
{scenario_extra}"""


def simulated_columns(csv: Path) -> dict[str, np.ndarray]:
    """The columns of a run `synth simulate` wrote, by name (a unit in brackets dropped)."""
    header = [h.split(" [")[0] for h in csv.read_text().splitlines()[0].split(",")]
    rows = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
    return {name: rows[:, k] for k, name in enumerate(header)}
