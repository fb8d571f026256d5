"""The controller FMU (FMI 2.0 co-simulation), checked with FMPy as the independent client."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
from fmpy.fmi2 import FMU2Slave  # noqa: E402
from fmpy.model_description import read_model_description  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

import synth  # noqa: E402
from synth.build import package_fmu  # noqa: E402
from synth.cli import main  # noqa: E402
from synth.emit.fmu.export import controller_identifier, emit_controller_fmu  # noqa: E402
from synth.sim import simulate  # noqa: E402

from helpers import CYLINDER, LAW_MODELS, CController, law_of, random_inputs  # noqa: E402


def _write_fmu(members, ident: str, directory: Path) -> Path:
    directory.mkdir(parents=True, exist_ok=True)
    data, built = package_fmu(members, ident)
    assert built
    path = directory / f"{ident}.fmu"
    path.write_bytes(data)
    return path


def build_fmu(law, directory: Path) -> Path:
    return _write_fmu(emit_controller_fmu(law), controller_identifier(law), directory)


class Controller:
    """The FMU through FMPy: set the inputs of a point, read u and status, step."""

    def __init__(self, path: Path, tmp: Path):
        self.md = read_model_description(str(path))
        unzipped = fmpy.extract(str(path), unzipdir=str(tmp / "unzipped"))
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=unzipped,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="ctl")
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def names(self, causality, prefix=""):
        return [v.name for v in self.md.modelVariables if v.causality == causality and v.name.startswith(prefix)]

    def __call__(self, t, h, inputs: dict[str, float], outputs: list[str]):
        self.fmu.setReal([self.vr[n] for n in inputs], list(inputs.values()))
        u = self.fmu.getReal([self.vr[n] for n in outputs])
        status = self.fmu.getInteger([self.vr["status"]])[0]
        self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        return u, status

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


@pytest.mark.parametrize("path", LAW_MODELS, ids=lambda p: Path(p).stem)
def test_fmu_validates(path, tmp_path):
    fmu = build_fmu(law_of(path), tmp_path)
    assert validate_fmu(str(fmu)) == []


def test_fmu_replays_the_simulation_exactly(tmp_path):
    """FMPy drives the FMU with the states, references and disturbances of `synth simulate`'s
    bell run: u and status equal the simulation's at every sample."""
    model = synth.load_model(CYLINDER)
    law = law_of(str(CYLINDER))
    result = simulate.run_scenario(model, "bell", law=law)
    times = result.t
    ref, dist = simulate._signals(result.scenario, law, times)
    ctl = Controller(build_fmu(law, tmp_path), tmp_path)
    xs, refs, dists = ctl.names("input", "x."), ctl.names("input", "ref."), ctl.names("input", "dist.")
    outputs = ctl.names("output", "u.")
    h = result.scenario.sample_time
    for k in range(len(times)):
        inputs = dict(zip(xs, result.x[k])) | dict(zip(refs, ref[k])) | dict(zip(dists, dist[k]))
        u, status = ctl(times[k], h, inputs, outputs)
        np.testing.assert_allclose(u, result.u[k], rtol=1e-12, atol=0)
        assert status == result.status[k]
    ctl.close()


def test_a_gain_set_in_the_fmu_acts_like_the_params_struct(tmp_path):
    law = law_of(str(CYLINDER))
    c = CController(law, "double", tmp_path)
    x, ref, dist = random_inputs(law, 50, seed=21)
    values = c.param_values.copy()
    names = [p[0] for p in synth.emit.c.code.Interface.of(law).params]
    values[names.index("c1_y")] *= 2.0
    values[names.index("m_ta")] *= 1.2      # a physical parameter: params_update inside the FMU
    u_c, st_c = c(x, ref, dist, values)
    ctl = Controller(build_fmu(law, tmp_path), tmp_path)
    ctl.fmu.setReal([ctl.vr["c1_y"], ctl.vr["m_ta"]], [values[names.index("c1_y")], values[names.index("m_ta")]])
    xs, refs, dists = ctl.names("input", "x."), ctl.names("input", "ref."), ctl.names("input", "dist.")
    for k in range(len(x)):
        inputs = dict(zip(xs, x[k])) | dict(zip(refs, ref[k])) | dict(zip(dists, dist[k]))
        u, status = ctl(0.004 * k, 0.004, inputs, ctl.names("output", "u."))
        np.testing.assert_allclose(u, u_c[k], rtol=1e-12, atol=0)
        assert status == st_c[k]
    ctl.close()


def test_cli_writes_the_fmu_and_the_manifest_maps_it(tmp_path, capsys):
    out = tmp_path / "hc"
    assert main([str(CYLINDER), "-o", str(out), "--fmu"]) == 0
    fmu = out / "hydraulic_cylinder_controller.fmu"
    assert fmu.exists() and validate_fmu(str(fmu)) == []
    manifest = json.loads((out / "manifest.json").read_text())
    md = read_model_description(str(fmu))
    by_name = {v.name: v for v in md.modelVariables}
    for v in manifest["fmu"]["variables"]:
        assert by_name[v["name"]].valueReference == v["value_reference"]
        assert by_name[v["name"]].causality == v["causality"]
    assert {"name": "x.x3", "causality": "input", "array": "x", "index": 2} == \
        {k: next(w for w in manifest["fmu"]["variables"] if w["name"] == "x.x3")[k]
         for k in ("name", "causality", "array", "index")}
    first = fmu.read_bytes()
    assert main([str(CYLINDER), "-o", str(out), "--fmu"]) == 0
    assert fmu.read_bytes() == first, "the FMU must be byte-identical across builds"
    # a later build without --fmu is allowed (the directory's replacement is under test, not the
    # loop's verification, which the two builds above ran)
    assert main([str(CYLINDER), "-o", str(out), "--no-compile-check"]) == 0


def test_fmu_without_fmpy_is_a_located_error(tmp_path, capsys, monkeypatch):
    import importlib.util
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "fmpy" else real(name, *a))
    code = main([str(CYLINDER), "-o", str(tmp_path / "o"), "--fmu"])
    err = capsys.readouterr().err
    assert code == 1 and err.startswith(f"{CYLINDER}:1: output: --fmu needs FMPy") and err.count("\n") == 1
    assert not (tmp_path / "o").exists()


def build_plant_fmu(model, directory: Path) -> Path:
    from synth.emit.fmu.export import emit_plant_fmu, plant_identifier
    return _write_fmu(emit_plant_fmu(model), plant_identifier(model), directory)


class PlantSlave:
    """The plant FMU of `model` through FMPy, one RK4 step per communication step, so that it
    communicates at each of simulate's RK4 steps inside a sample, with the scenario's disturbances
    and their derivatives (orders 1-5, FMI input derivatives)."""

    def __init__(self, model, scenario, tmp: Path):
        from synth.emit.fmu.export import PLANT_INPUT_ORDER
        from synth.sim.signals import derivative_functions
        md = read_model_description(str(build_plant_fmu(model, tmp / "p")))
        unzipped = fmpy.extract(str(tmp / "p" / f"{model.name}_plant.fmu"), unzipdir=str(tmp / "pu"))
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName="plant")
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.model = model
        self.dfuns = {d.name: derivative_functions(scenario.disturbance.get(d.name, 0), PLANT_INPUT_ORDER)
                      for d in model.disturbances}
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.setInteger([0], [1])          # one RK4 step per plant communication step
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def states(self) -> list[float]:
        return self.fmu.getReal([self.vr[f"x.{s.name}"] for s in self.model.states])

    def sample(self, t0: float, h: float, u) -> None:
        """Hold u over one controller sample of length h, communicating at every RK4 step."""
        from synth.emit.fmu.export import PLANT_INPUT_ORDER, PLANT_SUBSTEPS
        self.fmu.setReal([self.vr[f"u.{u_.name}"] for u_ in self.model.inputs], list(u))
        for j in range(PLANT_SUBSTEPS):
            t = t0 + j * (h / PLANT_SUBSTEPS)
            for d, funs in self.dfuns.items():
                values = [float(f(np.array([t]))[0]) for f in funs]
                self.fmu.setReal([self.vr[f"d.{d}"]], [values[0]])
                self.fmu.setRealInputDerivatives([self.vr[f"d.{d}"]] * PLANT_INPUT_ORDER,
                                                 list(range(1, PLANT_INPUT_ORDER + 1)), values[1:])
            self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h / PLANT_SUBSTEPS)

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


@pytest.mark.parametrize("path", LAW_MODELS, ids=lambda p: Path(p).stem)
def test_plant_fmu_validates(path, tmp_path):
    assert validate_fmu(str(build_plant_fmu(synth.load_model(path), tmp_path))) == []


def test_controller_and_plant_fmus_reproduce_the_bell_run(tmp_path):
    """A co-simulation loop written with FMPy's API: the plant FMU's states go to the controller
    FMU (once per sample), its u back to the plant, which communicates at each of simulate's 40
    RK4 steps per sample with the disturbance and its derivatives (orders 1-5, FMI input
    derivatives). The states follow `synth simulate`'s bell trajectory to 1e-9 until the velocity
    first slows into the Stribeck region, where the loop becomes sensitive to rounding (below)."""
    model = synth.load_model(CYLINDER)
    law = law_of(str(CYLINDER))
    result = simulate.run_scenario(model, "bell", law=law)
    scenario, times, h = result.scenario, result.t, result.scenario.sample_time
    ref, dist = simulate._signals(scenario, law, times)
    ctl = Controller(build_fmu(law, tmp_path / "c"), tmp_path / "c")
    plant = PlantSlave(model, scenario, tmp_path)
    xs, refs, dists = ctl.names("input", "x."), ctl.names("input", "ref."), ctl.names("input", "dist.")
    outputs = ctl.names("output", "u.")
    trajectory = []
    for k in range(len(times)):
        x = plant.states()
        trajectory.append(x)
        u, status = ctl(times[k], h, dict(zip(xs, x)) | dict(zip(refs, ref[k])) | dict(zip(dists, dist[k])),
                        outputs)
        assert status == result.status[k]
        plant.sample(times[k], h, u)
    trajectory = np.array(trajectory)
    scale = np.max(np.abs(result.x), axis=0)
    err = np.max(np.abs(trajectory - result.x[:len(times)]) / scale, axis=1)
    # Until the velocity first enters the Stribeck region (|x2| < c_s) the two runs agree to 1e-9. After it, the friction law's
    # jump at x2 = 0 (F_s/c_s = 20 kN s/m) makes the loop itself sensitive to rounding: scaling
    # simulate's own disturbance by 1 + 1e-12 separates its trajectory the same way (measured:
    # above 1e-9 from t = 1.088 s on). The FMUs cannot do better than that; past it the loop
    # must still track as well.
    c_s = model.parameter_values[next(p.sym for p in model.parameters if p.name == "c_s")]
    slow = int(np.argmax(np.abs(result.x[:, 1]) < float(c_s)))   # the Stribeck region begins
    assert slow > 100
    assert err[:slow].max() < 1e-9, err[:slow].max()
    tracking = np.abs(trajectory[:, 0] - ref[:, 0])
    assert tracking.max() < 2 * result.metrics["max_abs_error"]["y"]
    ctl.close()
    plant.close()


def test_fmu_without_a_compiler_holds_the_sources_and_says_so(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("CC", "no-such-compiler-synth")
    out = tmp_path / "o"
    code = main([str(CYLINDER), "-o", str(out), "--fmu", "--no-compile-check"])
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1 and "the FMU holds the sources only" in err
    import zipfile
    names = zipfile.ZipFile(out / "hydraulic_cylinder_controller.fmu").namelist()
    assert "sources/fmu_wrapper.c" in names and not any(n.startswith("binaries/") for n in names)


def test_firmware_fmu_on_the_plant_fmu_reproduces_the_measured_run(tmp_path):
    """<name>_firmware.fmu (the step: EKF, law) on the plant FMU, fed the plant's states and the
    disturbance as ideal sensors would, follows `synth simulate`'s run of the same scenario to 1e-9
    until the Stribeck region (as the controller FMU above); reading the outputs twice at a point
    never steps twice; the estimates it outputs are the ones simulate records."""
    from synth.emit.fmu.export import emit_firmware_fmu, firmware_identifier
    text = CYLINDER.read_text()
    block = text[text.index("  bell_measured:"):text.index("  damped_measured:")]
    ideal = block[:block.index("    sensors:")] + "    sensors:\n      s: {resolution: 0}\n"
    model = synth.load_model_text(text.replace(block, ideal), str(CYLINDER))
    law = synth.derive_law(synth.analyze(model))
    runner = simulate.ScenarioRunner(model, "bell_measured", law)
    result = runner.run()
    times, h = result.t, result.scenario.sample_time
    path = _write_fmu(emit_firmware_fmu(law), firmware_identifier(law), tmp_path / "f")
    assert validate_fmu(str(path)) == []
    fw = Controller(path, tmp_path / "f")
    plant = PlantSlave(model, result.scenario, tmp_path)
    force = plant.dfuns["F_d"][0]
    refs = fw.names("input", "ref.")
    outputs = fw.names("output", "u.") + fw.names("output", "est.")
    trajectory, estimates = [], []
    for k in range(len(times)):
        x = plant.states()
        trajectory.append(x)
        meas = {"meas.s": x[0], "meas.p_A": x[2], "meas.p_B": x[3], "meas.F": float(force(np.array([times[k]]))[0])}
        fw.fmu.setReal([fw.vr[n] for n in meas], list(meas.values()))
        fw.fmu.setReal([fw.vr[n] for n in refs], list(result.ref[k]))
        first = fw.fmu.getReal([fw.vr[n] for n in outputs])
        again = fw.fmu.getReal([fw.vr[n] for n in outputs])
        assert first == again
        assert fw.fmu.getInteger([fw.vr["status"]])[0] == result.status[k]
        estimates.append(first[1:])
        fw.fmu.doStep(currentCommunicationPoint=times[k], communicationStepSize=h)
        plant.sample(times[k], h, first[:1])
    trajectory, estimates = np.array(trajectory), np.array(estimates)
    scale = np.max(np.abs(result.x), axis=0)
    err = np.max(np.abs(trajectory - result.x) / scale, axis=1)
    slow = int(np.argmax(np.abs(result.x[:, 1]) < 0.01))    # the Stribeck region begins (|x2| < c_s)
    assert slow > 100 and err[:slow].max() < 1e-9, err[:slow].max()
    est_scale = np.maximum(np.max(np.abs(result.estimates["x2"][0])), 1e-9)
    assert np.max(np.abs(estimates[:slow, 1] - result.estimates["x2"][0][:slow])) < 1e-9 * est_scale
    for name in ("E_oil", "m_ta", "F_c"):      # the parameters estimated online, as simulate records them
        column = outputs[1:].index(f"est.{name}")
        recorded = result.estimates[name][0]
        assert np.max(np.abs(estimates[:slow, column] - recorded[:slow])) < 1e-9 * np.max(np.abs(recorded))
    assert np.abs(trajectory[:, 0] - result.ref[:, 0]).max() < 2 * result.metrics["max_abs_error"]["y"]
    fw.close()
    plant.close()
