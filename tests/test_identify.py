"""`synth identify` (synth/identification/): records read against the model, multiple shooting, intervals.

Round trips that would catch a wrong fit: a position axis (an integrator, viscous and Coulomb
friction) run in closed loop by synth's own firmware on a plant with other parameters, its
simulated sensor readings written by `synth simulate` and identified back from guesses 37-44 %
off; a pair of parameters that only their product determines is named, not estimated; every bad
data file is one located line and exit 1; and a real record recorded by others (the EMPS benchmark's
positioning axis, tests/records/emps/) gives the published values.  (The cylinder's round trip, 27 s,
and the whole EMPS records are in `make bench`.)
"""
from __future__ import annotations

import contextlib
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given

import synth
from synth.cli import main
from synth.identification.data import DataError, read_record
from synth.identification.fit import identify

import identification_plants
from helpers import fuzz_settings

AXIS = """
name: axis
states:
  x: {description: position, unit: m, min: -1.0, max: 1.0}
  v: {description: velocity, unit: m/s, min: -2.0, max: 2.0}
inputs:
  F: {description: drive force, unit: N, min: -300.0, max: 300.0}
disturbances:
  d: {description: load force, unit: N}
outputs:
  y: x
parameters:
  m:   {value: 5.0, min: 2.0, max: 12.0, unit: kg, description: moving mass}
  b:   {value: 20.0, min: 5.0, max: 60.0, unit: N s/m, description: viscous friction}
  F_c: {value: 10.0, min: 2.0, max: 30.0, unit: N, description: Coulomb friction}
  v_s: {value: 0.005, unit: m/s, description: friction smoothing}
dynamics:
  x: v
  v: (F - b*v - F_c*tanh(v/v_s) + d)/m
controller:
  poles: {y: [-20, -25]}
  sample_time: 0.002
measurements:
  pos: {expr: x, unit: m, noise: 1.0e-6}
estimator: {type: ekf}
scenarios:
  run:
    duration: 4.0
    sample_time: 0.002
    reference: {y: "0.2*sin(2*t) + 0.05*sin(7.3*t)"}
    disturbance: {d: "0"}
    initial_state: {x: 0.0, v: 0.0}
    sensors:
      pos: {noise: 1.0e-6}
    plant:
      parameters: {m: 8.0, b: 35.0, F_c: 18.0}
"""
TRUTH = {"m": 8.0, "b": 35.0, "F_c": 18.0}


def tank_levels(u: np.ndarray, k: float, substep: float = 0.0025, substeps: int = 20) -> np.ndarray:
    """The level of first_order.yaml's tank (A 0.5 m^2, pump 0.1 m^3/s at full command, outflow
    coefficient k) from 0.5 m, sampled every substep * substeps s with the command u held: explicit
    Euler substeps, independent of synth's integrators."""
    h = [0.5]
    for command in u[:-1]:
        x = h[-1]
        for _ in range(substeps):
            x += substep * (0.1 * command - k * np.sqrt(x)) / 0.5
        h.append(x)
    return np.array(h)


@pytest.fixture(scope="module")
def axis_record(tmp_path_factory):
    """The axis in closed loop on the plant of TRUTH, as `synth simulate` writes it."""
    tmp = tmp_path_factory.mktemp("axis")
    model_path = tmp / "axis.yaml"
    model_path.write_text(AXIS)
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        assert main(["simulate", str(model_path), "--scenario", "run", "-o", str(tmp / "sim")]) == 0
    return model_path, tmp / "sim" / "run.csv"


def test_simulate_writes_the_readings_the_firmware_got(axis_record):
    _, csv = axis_record
    header = csv.read_text().splitlines()[0].split(",")
    assert "pos [m]" in header and "d_fed [N]" in header and "x [m]" in header
    model = synth.load_model(str(axis_record[0]))
    record = read_record(model, csv)
    assert record.names == ("pos",)                       # the sensor, not the true state
    assert ("x", "the record holds the model's sensors; a state's column is used only without them") in record.ignored
    assert record.unmeasured_disturbances == ("d",)


def test_a_closed_loop_axis_with_friction_is_identified_back(axis_record, tmp_path):
    model_path, csv = axis_record
    out = tmp_path / "axis.identification.yaml"
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(io.StringIO()):
        assert main(["identify", str(model_path), "--data", str(csv), "--estimate", "m,b,F_c", "--json",
                     "-o", str(out)]) == 0
    data = json.loads(stdout.getvalue())
    assert set(data) >= {"parameters", "correlation", "method", "fit", "validation"}
    for name, truth in TRUTH.items():
        p = data["parameters"][name]
        assert abs(p["value"] - truth) <= 0.03 * truth, (name, p)
        assert p["std"] > 0 and p["interval"][0] < p["value"] < p["interval"][1]
        assert p["unit"]
    fit = data["fit"][str(csv)]["pos"]
    assert fit["rms"] < 3e-6 and fit["fit_percent"] > 99.0
    assert out.with_suffix(".png").stat().st_size > 10000          # measured vs predicted, residuals, estimates
    record = out.read_text()
    assert "model_digest:" in record and "digest: \"sha256:" in record and "interval: [" in record


def test_the_truth_is_inside_most_intervals_over_noise_seeds(tmp_path):
    """The tank of first_order.yaml: k identified from records of ten noise seeds; the 95 % interval
    must hold the truth in at least 8 of 10 (the coverage is measured here, not assumed)."""
    model = synth.load_model("tests/models/first_order.yaml")
    t = np.arange(0.0, 30.0, 0.05)
    u = 0.5 + 0.4 * np.sin(0.3 * t)
    h = tank_levels(u, k=0.03)
    inside = 0
    for seed in range(10):
        noisy = np.array(h) + np.random.default_rng(seed).normal(0.0, 2e-3, len(t))
        path = tmp_path / f"tank{seed}.csv"
        np.savetxt(path, np.column_stack([t * 1e3, u, noisy * 1e3]), delimiter=",", header="t [ms],u,h [mm]",
                   comments="")
        k = identify(model, [path], ["k"]).estimates[0]
        inside += k.interval[0] <= 0.03 <= k.interval[1]
    assert inside >= 8, inside


def test_a_pair_that_only_its_product_determines_is_named(tmp_path):
    text = open("tests/models/first_order.yaml").read().replace(
        "  q: {value: 0.1, unit: m^3/s, description: pump flow at full command}",
        "  q: {value: 0.1, unit: m^3/s, description: pump flow at full command}\n"
        "  g: {value: 1.0, min: 0.5, max: 2.0, description: a gain only q*g is seen through}").replace(
        "(q*u - k*sqrt", "(q*g*u - k*sqrt")
    model = synth.load_model_text(text, str(tmp_path / "tank.yaml"))
    t = np.arange(0.0, 20.0, 0.05)
    u = 0.5 + 0.4 * np.sin(0.3 * t)
    h = tank_levels(u, k=0.02, substep=0.05, substeps=1)     # q*g = 0.1: the file's values
    path = tmp_path / "tank.csv"
    np.savetxt(path, np.column_stack([t, u, h]), delimiter=",", header="t,u,h", comments="")
    result = identify(model, [path], ["q", "g"])
    assert len(result.unidentifiable) == 1
    assert "q, g cannot be told apart" in result.unidentifiable[0] and "ln q" in result.unidentifiable[0]
    # neither is given a std the records did not show: infinite, the interval g's declared range (q
    # declares none: unbounded), null in the JSON
    found = {e.name: e for e in result.estimates}
    assert found["g"].std == float("inf") and found["g"].interval == (0.5, 2.0)
    assert found["q"].interval == (-float("inf"), float("inf"))
    from synth.identification.fit import identification_data
    assert identification_data(result)["parameters"]["q"]["std"] is None


BAD = [
    ("u,h\n0.1,0\n", "t", "needs a time column 't'"),
    ("t,u,h\n0,0.1,0\n0,0.1,0\n", "t", "does not increase"),
    ("t,u,h,w\n0,0.1,0,1\n", "w", "does not know"),
    ("t,u,h [bar]\n0,0.1,0\n", "h", "not a unit of h"),
    ("t,u,h\n0,1.5,0\n", "u", "outside the input's limits"),
    ("t,u,h\n0,0.1,abc\n", "h", "is not a number"),
    ("t,h\n0,0\n", "u", "no column for the input"),
    ("t,u,t\n0,0.1,0\n", "t", "there twice"),
    ("t,u,h\n0,0.1,0\n0.1,0.1,0\n", "t", "too few"),
]


@pytest.mark.parametrize("text,key,message", BAD, ids=[b[2][:20] for b in BAD])
def test_bad_data_is_one_located_line(text, key, message, tmp_path):
    path = tmp_path / "run.csv"
    path.write_text(text)
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["identify", "tests/models/first_order.yaml", "--data", str(path), "--estimate", "k",
                     "-o", str(tmp_path / "r.yaml")])
    line = err.getvalue().strip()
    assert code == 1 and len(line.splitlines()) == 1, line
    assert line.startswith(f"{path}:") and f": {key}: " in line and message in line, line
    assert not (tmp_path / "r.yaml").exists()


def test_an_unknown_parameter_is_refused(tmp_path):
    path = tmp_path / "run.csv"
    path.write_text("t,u,h\n" + "".join(f"{k * 0.1},0.1,0.5\n" for k in range(30)))
    with pytest.raises(synth.errors.SynthError, match="'kk' is not a parameter"):
        identify(synth.load_model("tests/models/first_order.yaml"), [path], ["kk"])


def test_a_missing_reading_and_a_gap_are_handled(tmp_path):
    model = synth.load_model("tests/models/first_order.yaml")
    path = tmp_path / "run.csv"
    rows = [f"{k * 0.1},0.1,{'' if k == 3 else 0.5}" for k in range(10)] + \
           [f"{5 + k * 0.1},0.1,0.5" for k in range(10)]
    path.write_text("t,u,h\n" + "\n".join(rows) + "\n")
    record = read_record(model, path)
    assert record.missing == 1 and record.segments == ((0, 10), (10, 20))
    with pytest.raises(DataError):
        read_record(model, tmp_path / "absent.csv")


def test_the_record_reads_back_as_numbers_in_yaml(axis_record, tmp_path):
    import yaml
    model_path, csv = axis_record
    result = identify(synth.load_model(str(model_path)), [csv], ["m", "b", "F_c"])
    from synth.identification.fit import record_text
    data = yaml.safe_load(record_text(result, "0"))
    p = data["parameters"]["m"]
    assert all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (p["value"], p["std"]))
    assert p["value"] == result.estimates[0].value
    assert p["interval"][0] < p["value"] < p["interval"][1]
    assert data["data"][0]["digest"].startswith("sha256:")
    assert data["method"]["disturbances_fitted"] == [] and data["method"]["substeps"] == 10


def test_update_writes_the_estimates_and_ranges_into_the_model_keeping_its_text(axis_record, tmp_path):
    model_path, csv = axis_record
    path = tmp_path / "axis.yaml"
    path.write_text("# my axis, by hand\n" + model_path.read_text().replace(
        "  b:   {value: 20.0, min: 5.0, max: 60.0, unit: N s/m, description: viscous friction}",
        "  b:   {value: 20.0, min: 5.0, max: 60.0, unit: N s/m, description: viscous friction}   # guessed"))
    before = synth.load_model(str(path))
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        assert main(["identify", str(path), "--data", str(csv), "--estimate", "m,b,F_c", "--ranges", "2",
                     "-o", str(tmp_path / "r.yaml")]) == 0
    after = synth.load_model(str(path))
    values = {p.name: p for p in after.parameters}
    for name, truth in TRUTH.items():
        p = values[name]
        assert abs(p.value - truth) <= 0.03 * truth and p.min < p.value < p.max, (name, p)
        assert p.max - p.min < 0.2 * truth
    text = path.read_text()
    assert text.startswith("# my axis, by hand\n") and "viscous friction}   # guessed" in text
    untouched = [ln for ln in model_path.read_text().splitlines() if not ln.lstrip().startswith(("m:", "b:", "F_c:"))]
    assert all(ln in text.splitlines() for ln in untouched)
    assert after.digest != before.digest           # a design recorded for the old values is now stale


def test_update_refuses_what_the_records_cannot_tell_apart(tmp_path):
    text = open("tests/models/first_order.yaml").read().replace(
        "  q: {value: 0.1, unit: m^3/s, description: pump flow at full command}",
        "  q: {value: 0.1, unit: m^3/s, description: pump flow at full command}\n  g: {value: 1.0}").replace(
        "(q*u - k*sqrt", "(q*g*u - k*sqrt")
    model_path = tmp_path / "tank.yaml"
    model_path.write_text(text)
    t = np.arange(0.0, 10.0, 0.05)
    path = tmp_path / "tank.csv"
    np.savetxt(path, np.column_stack([t, 0.5 + 0.4 * np.sin(t), 0.5 + 0.01 * np.sin(t)]), delimiter=",",
               header="t,u,h", comments="")
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        assert main(["identify", str(model_path), "--data", str(path), "--estimate", "q,g", "--update"]) == 1
    assert "not written into the model" in err.getvalue() and model_path.read_text() == text


def test_a_time_in_ms_converts_on_a_model_without_units(tmp_path):
    model = synth.load_model_text("name: bare\nstates: {x: {}}\ninputs: {u: {min: -1, max: 1}}\noutputs: {y: x}\n"
                                  "parameters: {a: {value: 1.0}}\ndynamics: {x: -a*x + u}\n", str(tmp_path / "b.yaml"))
    path = tmp_path / "run.csv"
    path.write_text("t [ms],u,x\n0,0.5,0\n10,0.5,0.005\n20,0.5,0.01\n")
    assert read_record(model, path).t.tolist() == [0.0, 0.01, 0.02]


def test_an_output_that_cannot_be_written_is_one_located_line(axis_record, tmp_path):
    model_path, csv = axis_record
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["identify", str(model_path), "--data", str(csv), "--estimate", "m",
                     "-o", str(tmp_path / "missing" / "r.yaml")])
    line = err.getvalue().strip().splitlines()[-1]
    assert code == 1 and ": output: cannot write" in line, err.getvalue()
    assert list(tmp_path.iterdir()) == []


def test_validation_is_a_free_run_on_a_stable_plant_and_a_prediction_on_an_integrator(axis_record, tmp_path):
    model = synth.load_model("tests/models/first_order.yaml")
    t = np.arange(0.0, 30.0, 0.05)
    records = []
    for k, freq in enumerate((0.3, 0.5)):
        u = 0.5 + 0.4 * np.sin(freq * t)
        h = tank_levels(u, k=0.03)
        noisy = np.array(h) + np.random.default_rng(k).normal(0.0, 1e-3, len(t))
        path = tmp_path / f"tank{k}.csv"
        np.savetxt(path, np.column_stack([t, u, noisy]), delimiter=",", header="t,u,h", comments="")
        records.append(path)
    result = identify(model, [records[0]], ["k"], validate=[records[1]])
    val = result.validation[str(records[1])]
    assert val["kind"].startswith("free run") and val["sensors"]["h"]["fit_percent"] > 95.0, val
    model_path, csv = axis_record
    axis = identify(synth.load_model(str(model_path)), [csv], ["m", "b", "F_c"], validate=[csv])
    assert axis.validation[str(csv)]["kind"].startswith("10-sample prediction"), axis.validation


EMPS = Path(__file__).parent / "records" / "emps"
#: Janot, Gautier, Brunot (2019), the EMPS benchmark's IDIM-LS values; the goals of issue 37
EMPS_PUBLISHED = {"M": (95.1089, 0.03), "F_v": (203.5034, 0.05), "F_c": (20.3935, 0.10)}


def test_a_real_closed_loop_record_gives_the_published_values(tmp_path):
    """The EMPS benchmark's estimation record (a real positioning axis under its own controller,
    recorded by others), its first 12 s, identified from first guesses 40-60 % off: mass within 3 %,
    viscous friction 5 %, Coulomb friction 10 % of the published values, the offset's sign and size;
    validated on the first 6 s of the other record (with its measured force pulses).  The whole
    records, and the time, are in `make bench`."""
    part, check = tmp_path / "estimation.csv", tmp_path / "validation.csv"
    part.write_text("\n".join((EMPS / "estimation.csv").read_text().splitlines()[:2401]) + "\n")
    check.write_text("\n".join((EMPS / "validation.csv").read_text().splitlines()[:1201]) + "\n")
    model = synth.load_model(str(EMPS / "emps.yaml"))
    result = identify(model, [part], ["M", "F_v", "F_c", "OF"], validate=[check])
    found = {e.name: e for e in result.estimates}
    for name, (published, within) in EMPS_PUBLISHED.items():
        assert abs(found[name].value / published - 1) <= within, (name, found[name].value, published)
        assert abs(found[name].initial / published - 1) >= 0.4          # the guesses were far
        assert found[name].std > 0
    assert -4.0 < found["OF"].value < -2.5                             # published -3.1648 N
    pulses = read_record(model, check)
    assert pulses.names == ("pos",) and pulses.unmeasured_disturbances == ()     # F_d measured
    val = result.validation[str(check)]
    assert val["kind"].startswith("10-sample prediction") and val["sensors"]["pos"]["fit_percent"] > 99.0, val


@fuzz_settings(3)
@given(identification_plants.cases)
def test_random_plants_are_identified_back_within_their_intervals(spec):
    """Random oscillators with a random bounded nonlinearity (tests/identification_plants.py),
    simulated by NumPy, not synth, identified back from guesses 20-45 % off: every parameter the
    records determine within 5 of its reported stds of the truth (the 95 % interval's coverage over
    many such plants is measured in `make bench`: it is reported, not assumed), every other one named."""
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        made = identification_plants.case(spec, Path(tmp))
        if made is None:
            return                          # the tree takes the plant out of the finite numbers
        model_path, record, truth = made
        result = identify(synth.load_model(str(model_path)), [record], list(truth))
    named = " ".join(result.unidentifiable)
    for e in result.estimates:
        if math.isinf(e.std):
            assert e.name in named, (e.name, result.unidentifiable)
            continue
        assert abs(e.value - truth[e.name]) <= 5 * e.std, (e.name, e.value, truth[e.name], e.std, spec[0])


def test_a_friction_that_jumps_is_identified_through_its_jump(tmp_path):
    """The axis with a Coulomb friction that jumps (F_c sign(v), no smoothing) in closed loop: the
    fit goes through the jump (started on the model with the jump blended, ended on the model
    itself, at simulate's 40 substeps) and the truth is inside each 95 % interval.  Fitted on the
    model alone (no blending) b and F_c were 3.8 and 4.1 standard deviations off; at 10 substeps
    12.6 and 15."""
    model_path = tmp_path / "axis.yaml"
    model_path.write_text(AXIS.replace("F_c*tanh(v/v_s)", "F_c*sign(v)"))
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        assert main(["simulate", str(model_path), "--scenario", "run", "-o", str(tmp_path / "sim")]) == 0
    result = identify(synth.load_model(str(model_path)), [tmp_path / "sim" / "run.csv"], list(TRUTH))
    assert result.method["substeps"] == 40
    for e in result.estimates:
        assert e.interval[0] <= TRUTH[e.name] <= e.interval[1], e


def test_the_blended_model_is_the_model_at_width_zero_and_only_its_jumps_are_blended():
    """smoothing.smoothed_plant against the plant function at random states: bit for bit at width
    0; at a width, the model itself (bit for bit) beyond 20 widths from the jump surface, and the
    kinks that do not jump (the valve's sign(p0 - x3) sqrt(|p0 - x3|)) stay exact."""
    from synth.emit.casadi.function import plant_function
    from synth.identification.smoothing import fit_substeps, smoothed_plant, surface_scales
    m = synth.load_model("examples/hydraulic_cylinder.yaml")
    assert [str(g) for g in surface_scales(m)] == ["x2"]
    assert fit_substeps(m) == 40 and fit_substeps(synth.load_model("tests/models/first_order.yaml")) == 10
    blended, exact = smoothed_plant(m), plant_function(m)
    p = [q.value for q in m.parameters]
    scale = surface_scales(m)[next(iter(surface_scales(m)))]
    rng = np.random.default_rng(3)
    for _ in range(200):
        x = [rng.uniform(0, 0.5), rng.choice([-1, 1]) * 10 ** rng.uniform(-6, 0), rng.uniform(0, 25e6),
             rng.uniform(0, 25e6)]
        u, d = [rng.uniform(-1, 1)], [rng.uniform(-3e4, 3e4)]
        plain = np.array(exact(x, u, d, p)).ravel()
        assert np.array_equal(np.array(blended(x, u, d, p, 0.0)).ravel(), plain)
        smooth = np.array(blended(x, u, d, p, 1e-3)).ravel()
        assert np.array_equal(smooth[[0, 2, 3]], plain[[0, 2, 3]])        # the pressures' kinks: exact
        if abs(x[1]) > 20 * 1e-3 * scale:
            assert smooth[1] == plain[1]
        elif abs(x[1]) < 1e-3 * 1e-3 * scale:
            assert abs(smooth[1] - plain[1]) > 1.0            # at rest: nearly the whole 500 N jump blended


def test_the_compiled_fit_of_a_model_without_disturbances_compiles_cleanly(tmp_path, monkeypatch, capfd):
    """CasADi's C for a mapped function with an empty argument passes an integer as a pointer
    (-Wint-conversion: 12 warnings on the random plants of `make bench`, an error with GCC 14, where
    the fit would fall back to CasADi's virtual machine); the fit's functions take one unused
    disturbance entry instead.  A first-order lag (no disturbances) fitted with its pieces compiled,
    which writes nothing where it runs (CasADi's default wrote its C into the current directory)."""
    import shutil
    import synth.identification.shooting as shooting
    if shutil.which("gcc") is None:
        pytest.skip("no C compiler: the fit runs in CasADi's virtual machine")
    monkeypatch.setattr(shooting, "JIT_WORK", 0)
    model = synth.load_model_text("name: lag1\nstates: {x: {min: -10, max: 10}}\ninputs: {u: {min: -5, max: 5}}\n"
                                  "outputs: {y: x}\nparameters: {a: {value: 1.0, min: 0.2, max: 5.0}}\n"
                                  "dynamics: {x: -a*x + u}\n", str(tmp_path / "lag1.yaml"))
    assert not model.disturbances
    t = np.arange(0.0, 20.0, 0.05)
    u = np.sign(np.sin(0.7 * t))
    x = [0.0]
    for k in range(len(t) - 1):                      # exact for u held: a = 1.6
        x.append(x[-1] * math.exp(-1.6 * 0.05) + u[k] / 1.6 * (1 - math.exp(-1.6 * 0.05)))
    x = np.array(x) + np.random.default_rng(0).normal(0.0, 1e-3, len(t))
    path = tmp_path / "lag1.csv"
    np.savetxt(path, np.column_stack([t, u, x]), delimiter=",", header="t,u,x", comments="")
    monkeypatch.chdir(tmp_path)
    a = identify(model, [path], ["a"]).estimates[0]
    assert a.interval[0] < 1.6 < a.interval[1], a
    assert "warning" not in capfd.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lag1.csv"]      # its C compiled elsewhere


def test_a_disturbance_a_sensor_reads_is_fitted_at_every_sample_with_its_reading_as_a_measurement(tmp_path):
    """The cylinder's load force read by its force sensor (noise 20 N): unknown at every sample of the
    fit, its reading a measurement of it weighted by the sensor's noise, started from the smoothed
    reading; the other sensors are the fit's readings."""
    from synth.identification.shooting import Problem, Solver
    model = synth.load_model("examples/hydraulic_cylinder.yaml")
    t = np.arange(40) * 0.004
    force = 1000.0 + 50.0 * np.sin(20 * t)
    rows = np.column_stack([t, np.full(40, 0.1), 0.25 + 0.01 * t, np.full(40, 30e5), np.full(40, 40e5), force])
    path = tmp_path / "run.csv"
    np.savetxt(path, rows, delimiter=",", header="t,U,s,p_A,p_B,F", comments="")
    record = read_record(model, path)
    assert record.names == ("s", "p_A", "p_B") and record.d_sensor == (3,)
    np.testing.assert_array_equal(record.d_read[:, 0], force)
    problem = Problem(model, [record], ["m_ta"], 10, 4)
    assert problem.free_d == (0,) and problem.d_sigma.tolist() == [20.0]
    solver = Solver(problem)
    theta = np.array([100.0])
    r, J, _, r_dist, _ = solver._system(theta, problem.initial_nodes(theta), problem.d_start())
    assert J.shape[1] == 1 + solver.n_nodes * 4 + 40          # theta, the nodes, the force at each sample
    np.testing.assert_allclose(r_dist[:, 0], (problem.d_start()[:, 0] - force) / 20.0)
    assert np.all(np.isfinite(r))
    # the residual alone (what a trial step of the fit evaluates) is the system's, entry for entry,
    # here and away from the start
    np.testing.assert_array_equal(solver.residual(theta, problem.initial_nodes(theta), problem.d_start()), r)
    rng = np.random.default_rng(5)
    nodes = problem.initial_nodes(theta) * (1 + 1e-3 * rng.standard_normal((solver.n_nodes, 4)))
    dist = problem.d_start() + rng.standard_normal(problem.d_start().shape)
    np.testing.assert_array_equal(solver.residual(theta * 1.1, nodes, dist), solver._system(theta * 1.1, nodes, dist)[0])


@pytest.mark.parametrize("substeps", ["0", "-3", "401"])
def test_substeps_out_of_range_are_one_located_line(substeps, tmp_path):
    path = tmp_path / "run.csv"
    path.write_text("t,u,h\n" + "".join(f"{k * 0.1},0.5,{0.5 + 0.001 * k}\n" for k in range(40)))
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["identify", "tests/models/first_order.yaml", "--data", str(path), "--estimate", "k",
                     "--substeps", substeps, "-o", str(tmp_path / "r.yaml")])
    line = err.getvalue().strip()
    assert code == 1 and len(line.splitlines()) == 1 and "Traceback" not in line, line
    assert line.startswith("tests/models/first_order.yaml:1: substeps: ") and "from 1 to 400" in line, line
    assert not (tmp_path / "r.yaml").exists()


def test_records_with_and_without_the_force_sensor_are_one_located_line(tmp_path):
    """Two records of the cylinder, one with its force sensor's column and one without: the force is
    fitted per sample in one and fed as 0 in the other, which one fit cannot be (it was an internal
    error); one located line at the second record."""
    t = np.arange(40) * 0.004
    base = np.column_stack([t, np.full(40, 0.1), 0.25 + 0.01 * t, np.full(40, 30e5), np.full(40, 40e5)])
    with_force, without = tmp_path / "a.csv", tmp_path / "b.csv"
    np.savetxt(with_force, np.column_stack([base, np.full(40, 1000.0)]), delimiter=",", header="t,U,s,p_A,p_B,F",
               comments="")
    np.savetxt(without, base, delimiter=",", header="t,U,s,p_A,p_B", comments="")
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["identify", "examples/hydraulic_cylinder.yaml", "--data", str(with_force), "--data",
                     str(without), "--estimate", "m_ta", "-o", str(tmp_path / "r.yaml")])
    line = err.getvalue().strip()
    assert code == 1 and len(line.splitlines()) == 1, line
    assert line.startswith(f"{without}:1: header: ") and "disturbance sensors none, the first one F" in line, line


def _whole_piece_jacobians(problem, solver, theta, nodes, dist) -> np.ndarray:
    """Each piece's Jacobian (readings and end state by its node, theta and its free disturbances) as
    CasADi's own derivative of the whole piece: the piece integrated sample by sample from the
    problem's `step` and read by its `read`, differentiated by AD through all of it (what the fit
    computed before its per-sample sensitivities were chained)."""
    import casadi as ca
    pr, L = problem, problem.segment
    nd = max(pr.nd, 1)
    given = [i for i in range(pr.nd) if i not in pr.free_d]
    s, U, DT = ca.MX.sym("s", pr.nx), ca.MX.sym("U", pr.nu, L), ca.MX.sym("DT", 1, L)
    DG, DF = ca.MX.sym("DG", pr.nd - pr.nf, L + 1), ca.MX.sym("DF", pr.nf, L + 1)
    TH, PF, W = ca.MX.sym("TH", pr.ne), ca.MX.sym("PF", len(pr.p_nominal)), ca.MX.sym("W")
    D = ca.vertcat(*[DF[pr.free_d.index(i), :] if i in pr.free_d else DG[given.index(i), :]
                     for i in range(pr.nd)]) if pr.nd else ca.MX.zeros(nd, L + 1)
    x, readings = s, []
    for j in range(L):
        readings.append(pr.read(x, D[:, j], TH, PF))
        x = pr.step(x, U[:, j], D[:, j], D[:, j + 1], DT[0, j], TH, PF, W)
    out = ca.vertcat(*readings, x)
    wrt = ca.vertcat(s, TH, ca.vec(DF)) if pr.nf else ca.vertcat(s, TH)
    whole = ca.Function("whole", [s, U, DG, DF, DT, TH, PF, W], [ca.jacobian(out, wrt)])
    DFv = dist[solver.samples.ravel()].T if pr.nf else np.zeros((0, solver.samples.size))
    jacobians = []
    for k, (a, _) in enumerate(solver.links):
        cols, cols1 = slice(k * L, (k + 1) * L), slice(k * (L + 1), (k + 1) * (L + 1))
        jacobians.append(np.array(whole(nodes[a], solver.U[:, cols], solver.DG[:, cols1], DFv[:, cols1],
                                        solver.DT[:, cols], theta, pr.p_nominal, solver.width)))
    return np.array(jacobians)


def _check_chained_jacobian(problem, theta, seed: int) -> None:
    from synth.identification.shooting import Solver
    solver = Solver(problem)
    rng = np.random.default_rng(seed)
    nodes = problem.initial_nodes(theta)
    nodes = nodes * (1 + 1e-2 * rng.standard_normal(nodes.shape))
    dist = problem.d_start()
    dist = dist + 1e-2 * np.abs(dist).max(initial=1.0) * rng.standard_normal(dist.shape)
    chained = solver.evaluate(theta, nodes, dist)[3]
    whole = _whole_piece_jacobians(problem, solver, theta, nodes, dist)
    assert chained.shape == whole.shape
    finite = np.isfinite(whole)
    np.testing.assert_array_equal(np.isfinite(chained), finite)
    scale = np.max(np.abs(np.where(finite, whole, 0.0)), axis=(0, 1), keepdims=True) + 1e-300
    np.testing.assert_allclose(np.where(finite, chained, 0.0) / scale, np.where(finite, whole, 0.0) / scale,
                               rtol=0, atol=1e-10)


@fuzz_settings(4)
@given(identification_plants.cases)
def test_the_chained_sensitivities_are_the_whole_pieces_derivative_on_random_plants(spec):
    """The fit's Jacobian, each piece's from its samples' own sensitivities by the chain rule
    (`Solver._chained`), against CasADi's AD through the whole piece, on random oscillators with a
    random nonlinearity (tests/identification_plants.py, beyond the zoo), away from the start."""
    import tempfile
    from synth.identification.shooting import Problem
    with tempfile.TemporaryDirectory() as tmp:
        made = identification_plants.loaded(spec, Path(tmp))
        if made is None:
            return
        model, record, truth = made
        problem = Problem(model, [record], list(truth), 10, 4)
    _check_chained_jacobian(problem, np.array([truth[n] for n in problem.estimate]) * 1.1, spec[3])


def _cylinder_run(tmp_path, samples: int):
    """The example and a short made-up record of it at 4 ms (the valve and the pressures moving, the
    force sensor read), for the solver's parts."""
    model = synth.load_model("examples/hydraulic_cylinder.yaml")
    t = np.arange(samples) * 0.004
    rows = np.column_stack([t, 0.1 * np.sin(30 * t), 0.25 + 0.01 * t, 30e5 + 1e5 * np.sin(40 * t),
                            np.full(samples, 40e5), 1000.0 + 50.0 * np.sin(20 * t)])
    path = tmp_path / "run.csv"
    np.savetxt(path, rows, delimiter=",", header="t,U,s,p_A,p_B,F", comments="")
    return model, read_record(model, path)


def test_the_chained_sensitivities_hold_with_a_disturbance_fitted_at_every_sample(tmp_path):
    """The same on the cylinder with its force sensor (a free disturbance at every sample: its two
    columns per sample chained into the piece's) and a record that ends within a piece (padding)."""
    from synth.identification.shooting import Problem
    model, record = _cylinder_run(tmp_path, 37)
    problem = Problem(model, [record], ["m_ta", "E_oil"], 10, 4)
    assert problem.nf == 1
    _check_chained_jacobian(problem, np.array([110.0, 1.3e9]), 3)


def _nodes_sample_by_sample(problem, theta):
    """`Problem.initial_nodes` as it was written before it integrated a piece per call: each
    sample's step from Python, the directly read states put back at each node."""
    direct = {j: j for j in range(problem.nx) if ("state", j) in problem.signals}
    m = problem.model
    for j, (kind, i) in enumerate(problem.signals):
        if kind == "meas" and m.measurements[i].expr in m.state_syms:
            direct[m.state_syms.index(m.measurements[i].expr)] = j
    nodes = []
    for r, pc in zip(problem.records, problem.pieces):
        x = np.array([v.nominal if v.nominal is not None else 0.5 * (v.min + v.max)
                      if v.min is not None and v.max is not None else 0.0 for v in m.states], dtype=float)
        for k, (a, n) in enumerate(zip(pc.start, pc.length)):
            for i, j in direct.items():
                if np.isfinite(r.y[a, j]):
                    x[i] = r.y[a, j]
            nodes.append(x.copy())
            x = problem._stepped(x, r, a, n, theta)
            if pc.chain_end[k]:
                for i, j in direct.items():
                    if np.isfinite(r.y[a + n, j]):
                        x[i] = r.y[a + n, j]
                nodes.append(x.copy())
    return np.array(nodes)


def test_the_initial_nodes_a_piece_per_call_are_the_sample_by_sample_integration(tmp_path):
    """The nodes' first states, each piece integrated in one call of its function, against each
    sample stepped from Python (the cylinder: a free disturbance, a record that ends within a piece,
    a reading missing at a node; and at 40 substeps with its first stage's function at 10)."""
    from synth.identification.shooting import Problem
    from synth.identification.smoothing import SMOOTH_SUBSTEPS
    model, record = _cylinder_run(tmp_path, 37)
    record.y[20, 0] = np.nan
    theta = np.array([110.0, 1.3e9])
    for substeps in (4, 40):
        problem = Problem(model, [record], ["m_ta", "E_oil"], 10, substeps)
        assert sorted(problem.functions) == sorted({substeps, min(substeps, SMOOTH_SUBSTEPS)})
        nodes = problem.initial_nodes(theta)
        expected = _nodes_sample_by_sample(problem, theta)
        assert nodes.shape == expected.shape == (5, problem.nx)
        np.testing.assert_allclose(nodes, expected, rtol=1e-12, atol=0)


def test_the_time_ordered_factorization_solves_the_normal_equations(tmp_path):
    """`Solver._factor` (the band in time order, the parameters last, no pivoting) against SciPy's
    general sparse solve on the damped normal equations of a fit, also with theta held."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla
    from synth.identification.shooting import Problem, Solver
    model, record = _cylinder_run(tmp_path, 45)
    problem = Problem(model, [record], ["m_ta", "F_c"], 10, 4)
    for fix in (False, True):
        solver = Solver(problem, fix_theta=fix)
        theta = np.array([100.0, 300.0])
        r, J, *_ = solver._system(theta, problem.initial_nodes(theta), problem.d_start())
        H, g = (J.T @ J).tocsc(), J.T @ r
        if fix:
            H, g = H[2:, 2:], g[2:]
        A = (H + sp.diags(1e-3 * H.diagonal())).tocsc()
        assert sorted(solver.order.tolist()) == list(range(J.shape[1]))
        x = solver._factor(A).solve(g)
        np.testing.assert_allclose(x, spla.spsolve(A, g), rtol=1e-8, atol=1e-12 * np.abs(x).max())


# --- inverse dynamics (synth/identification/inverse.py, --method inverse-dynamics)

def test_inverse_dynamics_gives_the_published_values_of_a_real_record(tmp_path):
    """The EMPS estimation record, whole, by inverse dynamics (the published values are the
    benchmark's own IDIM-LS): the goals of issue 37 (mass 3 %, viscous 5 %, Coulomb 10 %), every
    published value inside its 95 % interval, the offset's sign and size; no start, no iteration;
    the record says the method and its filter; validated on the first 6 s of the other record."""
    from synth.identification.fit import INVERSE, identification_data, record_text
    check = tmp_path / "validation.csv"
    check.write_text("\n".join((EMPS / "validation.csv").read_text().splitlines()[:1201]) + "\n")
    model = synth.load_model(str(EMPS / "emps.yaml"))
    result = identify(model, [EMPS / "estimation.csv"], ["M", "F_v", "F_c", "OF"], validate=[check],
                      method=INVERSE)
    found = {e.name: e for e in result.estimates}
    for name, (published, within) in EMPS_PUBLISHED.items():
        assert abs(found[name].value / published - 1) <= within, (name, found[name].value, published)
        assert found[name].interval[0] <= published <= found[name].interval[1], (name, found[name])
    assert found["OF"].interval[0] <= -3.1648 <= found["OF"].interval[1]
    assert result.method["name"] == "inverse dynamics" and result.method["equations"]["v"]["equation"] == \
        "M*dv/dt = -F_c*tanh(v/v_s) + F_d - F_v*v - OF + U*gtau"
    assert result.method["rows_left_out_near_jumps"] == 0          # a tanh does not jump
    import yaml
    written = yaml.safe_load(record_text(result, "test"))["method"]
    assert written["name"] == "inverse dynamics" and written["cutoff_hz"] == result.method["cutoff_hz"] > 0
    assert json.dumps(identification_data(result), allow_nan=False)
    val = result.validation[str(check)]
    assert val["sensors"]["pos"]["fit_percent"] > 99.0, val


@fuzz_settings(5)
@given(identification_plants.cases)
def test_random_plants_are_identified_back_by_inverse_dynamics(spec):
    """The random oscillators of the shooting's round trip (simulated by NumPy, not synth; each
    linear in a, b, c, k, some with a jump or a pole in their nonlinearity) identified back by
    the inverse model: every parameter within 5 of its reported stds of the truth.  Before the
    rows near a jump were left out, a pole met along the record put c 83 stds off."""
    import tempfile
    from synth.identification import inverse
    with tempfile.TemporaryDirectory() as tmp:
        made = identification_plants.loaded(spec, Path(tmp))
        if made is None:
            return
        model, record, truth = made
        result = inverse.fit(model, [record], list(truth))
    std = np.sqrt(np.diag(result.covariance))
    for name, value, s in zip(truth, result.theta, std):
        if math.isinf(s):            # a nonlinearity that is constant along the record: c not determined
            assert np.linalg.matrix_rank(result.information, tol=1e-10 * np.abs(result.information).max()) < len(truth)
            continue
        assert 0 < s and abs(value - truth[name]) <= 5 * s, (name, value, truth[name], s, spec[0])


def test_inverse_dynamics_on_a_closed_loop_record(axis_record):
    """The axis under synth's own firmware (an integrator, Coulomb friction, the readings as the
    firmware got them), by the inverse model: the goals of issue 37 for a closed-loop record (mass
    3 %, viscous 5 %, Coulomb 10 %; measured +0.5, +1.8, -1.8 % at the default cutoff of 39.5 Hz),
    the fit per sensor reported as the shooting's is (10-sample predictions with the estimates
    fixed).  Its intervals do not cover the filter's bias where the friction reverses within a
    sample or two (the truth 2.4-2.8 stds off; the shooting's intervals hold it): the guide says so."""
    model_path, csv = axis_record
    result = identify(synth.load_model(str(model_path)), [csv], list(TRUTH), method="inverse-dynamics")
    within = {"m": 0.03, "b": 0.05, "F_c": 0.10}
    for e in result.estimates:
        assert abs(e.value / TRUTH[e.name] - 1) <= within[e.name] and 0 < e.std < math.inf, e
    assert result.fit[str(csv)]["pos"]["fit_percent"] > 99.0


def _emps_part(tmp_path, lines: int, edit=None) -> Path:
    rows = (EMPS / "estimation.csv").read_text().splitlines()[:lines]
    if edit:
        rows = edit(rows)
    path = tmp_path / "part.csv"
    path.write_text("\n".join(rows) + "\n")
    return path


def _slower_sample(rows):
    rows[101] = "0.5004," + rows[101].split(",", 1)[1]
    return rows


@pytest.mark.parametrize("estimate, lines, edit, model_text, where, message", [
    (["M", "v_s"], 801, None, None, ":27: dynamics.v:", "not linear in v_s"),
    (["M", "F_v", "F_c", "OF", "gtau"], 801, None, None, ": parameters:", "scale is not determined"),
    (["M", "F_v"], 801, _slower_sample, None, "part.csv:102: t:", "needs a uniform sampling"),
    (["M", "F_v"], 30, None, None, "part.csv:1: t:", "too few"),
    (["M", "F_v"], 801, None, ("  q: v\n", "  q: v*(1 + F_v*v/F_c)\n"), ":26: dynamics.q:", "uses v"),
])
def test_inverse_dynamics_refuses_what_it_cannot_take(tmp_path, capsys, estimate, lines, edit, model_text,
                                                      where, message):
    """Each model or record the inverse model cannot take is one located line, exit 1, naming
    what the other method does: a parameter that enters nonlinearly, a scale no term fixes (the
    drive gain with every other force term estimated and no force pulse), a sample that breaks
    the uniform sampling, too few rows, a state neither read nor the derivative of one that is
    (the position's rate made to depend on the viscous friction)."""
    model_path = EMPS / "emps.yaml"
    if model_text:
        model_path = tmp_path / "emps.yaml"
        model_path.write_text((EMPS / "emps.yaml").read_text().replace(*model_text))
    data = _emps_part(tmp_path, lines, edit)
    code = main(["identify", str(model_path), "--data", str(data), "--estimate", ",".join(estimate),
                 "--method", "inverse-dynamics", "-o", str(tmp_path / "r.yaml")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1 and where in err[0] and message in err[0], err
    assert not (tmp_path / "r.yaml").exists()


@pytest.mark.parametrize("reading, where, message", [
    ("x2", "dynamics.x2", "uses x1, which the records neither read"),
    ("x1 + x2", "dynamics.x2", "needs dx2/dt, and x2 is neither read"),
])
def test_inverse_dynamics_names_the_state_it_lacks(tmp_path, reading, where, message):
    """The random oscillator read through its velocity (its position then has no source: x1' = x2
    gives x2 from x1, not x1 from x2) or through a sum of its states (neither is read)."""
    from synth.identification.inverse import InverseDynamicsError
    lines = [f"  {n}: {{value: 1.0, min: {lo}, max: {hi}}}" for n, _, _, lo, hi in identification_plants.PARAMETERS]
    model_path = tmp_path / "oscillator.yaml"
    model_path.write_text(identification_plants.MODEL.format(parameters="\n".join(lines), tree="x1",
                                                               noise=1e-3).replace("expr: x1,", f"expr: {reading},"))
    t = np.arange(200) * 0.01
    record = tmp_path / "run.csv"
    np.savetxt(record, np.column_stack([t, np.sin(t), np.cos(t)]), delimiter=",", header="t,u,pos", comments="")
    with pytest.raises(InverseDynamicsError) as err:
        identify(synth.load_model(str(model_path)), [record], ["a", "b"], method="inverse-dynamics")
    assert err.value.key == where and message in err.value.message, str(err.value)


def test_cutoff_and_method_outside_what_they_take_are_refused(tmp_path):
    from synth.identification.fit import IdentifyError
    model = synth.load_model(str(EMPS / "emps.yaml"))
    data = _emps_part(tmp_path, 801)
    for kwargs in ({"cutoff": 10.0}, {"method": "idim"}, {"method": "inverse-dynamics", "cutoff": -1.0}):
        with pytest.raises(IdentifyError):
            identify(model, [data], ["M"], **kwargs)
    from synth.identification.inverse import InverseDynamicsError
    with pytest.raises(InverseDynamicsError, match="not below this record's Nyquist frequency") as err:
        identify(model, [data], ["M"], method="inverse-dynamics", cutoff=100.0)       # a sample every 5 ms
    assert err.value.file == str(data) and err.value.line == 2


def test_a_given_cutoff_is_used_and_recorded(tmp_path):
    from synth.identification import inverse
    model = synth.load_model(str(EMPS / "emps.yaml"))
    record = read_record(model, _emps_part(tmp_path, 2401))
    low, default = inverse.fit(model, [record], ["M", "F_v"], 6.0), inverse.fit(model, [record], ["M", "F_v"])
    assert low.cutoff == 6.0 and default.cutoff == inverse.default_cutoff(model, [record], inverse.structure(
        model, ["M", "F_v"], record.signals)) and low.cutoff != default.cutoff
    assert not np.allclose(low.theta, default.theta)


def test_identifiability_does_not_depend_on_the_variables_scale():
    """`identifiability` takes the curvature in theta / scale; what it finds must not depend on the
    scale chosen (it judges relative changes).  Before, it divided by (theta / scale)^2 where it
    must multiply: with theta 100 times its scale, a determined pair was called undetermined."""
    from synth.identification.shooting import identifiability
    theta = np.array([200.0, 3.0])
    h = np.array([[1.0, 0.0], [0.0, 1.0]]) / np.outer(theta, theta)     # curvature per relative change: 1
    for scale in (theta, np.ones(2), np.array([2.0, 0.03])):
        messages, undetermined = identifiability(["a", "b"], h * np.outer(scale, scale), theta, scale, limit=1e3)
        assert messages == [] and undetermined == set(), (scale, messages)
    h_null = np.array([[1.0, 1.0], [1.0, 1.0]]) / np.outer(theta, theta)
    for scale in (theta, np.ones(2)):
        _, undetermined = identifiability(["a", "b"], h_null * np.outer(scale, scale), theta, scale)
        assert undetermined == {"a", "b"}
