"""`controller: model:`: the controller's model differs from the plant's, verified on the plant.

The file says where the model the law and the estimator are made from differs from the plant they
run on (a parameter's value, a definition's expression, a value `synth design` chooses in a
range).  Checked against an independent path: the same controller written as a model file of its
own, run on the plant file with `--plant` (`ScenarioRunner(..., plant=...)`), must give the same
run bit for bit; the sampled loop's Jacobian is the derivative of that simulated loop; the design
chooses a declared value inside its range and the record carries it to the build.
"""
from __future__ import annotations

import numpy as np
import pytest

import synth
from synth.design.record import read_record_text, record_text
from synth.design.search import design_record, robust_design
from synth.design.shipped import check_record, shipped_law
from synth.model.model import plant_of
from synth.sim.sampled_loop import LoopRuns
from synth.sim.simulate import ScenarioRunner
from synth.symbolic.interface import Interface

from synth.errors import ModelError

from helpers import simulated_sample

PLANT = """
name: fcart
states:
  x: {unit: m, min: -1, max: 1}
  v: {unit: m/s, min: -1, max: 1}
inputs:
  u: {unit: N, min: -50, max: 50}
outputs:
  y: x
parameters:
  m: {value: 2.0, unit: kg, min: 1.5, max: 2.5}
  F_c: {value: 5.0, unit: N}
  v_s: {value: 0.01, unit: m/s}
definitions:
  F_f: F_c*tanh(v/v_s)
dynamics:
  x: v
  v: (u - F_f)/m
controller:
  poles: {y: [-10, -12]}
  sample_time: 0.002
CONTROLLER_MODEL
scenarios:
  move:
    duration: 0.6
    sample_time: 0.002
    reference: {y: "0.2*sin(3*t)"}
    initial_state: {x: 0, v: 0.6}
"""


def model_text(controller_model: str = "") -> str:
    return PLANT.replace("CONTROLLER_MODEL", controller_model)


def load_error(text: str, name: str) -> ModelError:
    with pytest.raises(ModelError) as exc:
        synth.load_model_text(text, name)
    return exc.value


def load(text: str, name: str = "fcart.yaml"):
    return synth.load_model_text(text, name)


def law_of(model):
    return synth.derive_law(synth.analyze(model))


def test_a_parameter_of_the_controller_model_is_the_laws_and_the_plant_keeps_its_own():
    model = load(model_text('  model: {parameters: {v_s: "50 mm/s"}}'))
    assert {p.name: p.value for p in model.parameters}["v_s"] == 0.05
    assert {p.name: p.value for p in plant_of(model).parameters}["v_s"] == 0.01
    fields = {f[0]: f[1] for f in Interface.of(law_of(model)).params}
    assert fields["v_s"] == 0.05
    runner = ScenarioRunner(model, "move", law_of(model))
    assert runner.plant_values["v_s"] == 0.01


@pytest.mark.parametrize("controller_model, written_out", [
    ('  model: {parameters: {v_s: "50 mm/s"}}', {"v_s: {value: 0.01, unit: m/s}": "v_s: {value: 0.05, unit: m/s}"}),
    ('  model: {definitions: {F_f: "F_c*tanh(v/(5*v_s))"}}', {"F_f: F_c*tanh(v/v_s)": "F_f: F_c*tanh(v/(5*v_s))"}),
])
def test_the_run_is_the_controller_written_as_its_own_file_on_the_plant_file(controller_model, written_out):
    """The same controller, written as a model file of its own, run on the plant file: bit for bit."""
    model = load(model_text(controller_model))
    alone = PLANT.replace("CONTROLLER_MODEL", "")
    for old, new in written_out.items():
        assert old in alone
        alone = alone.replace(old, new)
    controller = load(alone, "controller.yaml")
    plant = load(PLANT.replace("CONTROLLER_MODEL", ""), "plant.yaml")
    ours = ScenarioRunner(model, "move", law_of(model)).run()
    theirs = ScenarioRunner(controller, "move", law_of(controller), plant=plant).run()
    np.testing.assert_array_equal(ours.u, theirs.u)
    np.testing.assert_array_equal(ours.x, theirs.x)
    # and the controller is not the plant: on its own model the run differs
    own = ScenarioRunner(controller, "move", law_of(controller)).run()
    assert not np.array_equal(own.x, ours.x)


def test_the_sampled_loop_is_the_derivative_of_the_simulated_loop_on_the_plant():
    """J of the loop as it runs (the plant's friction, the controller's smoothing) = central
    differences of one sample of the simulation (the compiled controller and plant)."""
    model = load(model_text('  model: {parameters: {v_s: "50 mm/s"}}'))
    runs = LoopRuns(law_of(model))
    _, runner, loop, traj = runs.runs[0]
    pp = np.ascontiguousarray(loop.plant_vector(runner.plant_values, {}))
    params = synth.emit.c.code.params_struct(runner.compiled.dll, runner.law)

    def step(x, k):
        return simulated_sample(runner, params, pp, x, k)
    for k in (5, 60, 200):
        jac = traj.jacobian(k, pp)
        x0 = traj.states[k]
        fd = np.zeros((2, 2))
        for j in range(2):
            e = np.zeros(2)
            e[j] = 1e-7
            fd[:, j] = (step(x0 + e, k) - step(x0 - e, k)) / 2e-7
        np.testing.assert_allclose(jac, fd, rtol=1e-4, atol=1e-6)


def test_a_choice_starts_in_the_middle_and_the_design_chooses_it_inside_its_range():
    text = model_text('  model: {parameters: {v_s: {min: "10 mm/s", max: "160 mm/s"}}}')
    model = load(text)
    assert {p.name: p.value for p in model.parameters}["v_s"] == pytest.approx(0.04)
    design = robust_design(law_of(model))
    if design.choices:
        assert 0.01 <= design.choices["v_s"] <= 0.16
    record = design_record(model, design, "test")
    again = read_record_text(record_text(record), "fcart.design.yaml")
    assert again == record
    check_record(again, model)
    shipped = shipped_law(model, record=again)
    value = {p.name: p.value for p in shipped.law.model.parameters}["v_s"]
    assert value == design.choices.get("v_s", 0.04)
    assert {p.name: p.value for p in plant_of(shipped.law.model).parameters}["v_s"] == 0.01


def test_a_record_whose_choice_is_outside_the_range_or_no_choice_is_refused():
    from synth.design.record import DesignError
    model = load(model_text('  model: {parameters: {v_s: {min: "10 mm/s", max: "160 mm/s"}}}'))
    design = robust_design(law_of(model))
    record = design_record(model, design, "test")
    text = record_text(record)
    for bad in ("controller_model: {v_s: 0.5}", "controller_model: {F_c: 1.0}"):
        lines = [line for line in text.splitlines() if not line.startswith("controller_model")]
        broken = read_record_text("\n".join(lines + [bad]) + "\n", "fcart.design.yaml")
        with pytest.raises(DesignError) as exc:
            check_record(broken, model)
        assert "controller_model" in str(exc.value)


@pytest.mark.parametrize("section, key, message", [
    ('  model: {parameters: {w: {unit: m}}}', "controller.model.parameters.w", "missing key 'value'"),
    ('  model: {parameters: {x: 0.1}}', "controller.model.parameters.x", "is not a parameter of the plant"),
    ('  model: {parameters: {v_s: {min: 0.02}}}', "controller.model.parameters.v_s", "give both min and max"),
    ('  model: {parameters: {v_s: {min: 0.2, max: 0.1}}}', "controller.model.parameters.v_s", "must be below max"),
    ('  model: {parameters: {v_s: {value: 0.5, min: 0.01, max: 0.1}}}', "controller.model.parameters.v_s",
     "outside"),
    ('  model: {parameters: {v_s: {value: 0.05, unit: m/s}}}', "controller.model.parameters.v_s.unit", "unknown key"),
    ('  model: {definitions: {G: "2*v"}}', "controller.model.definitions.G", "is not a definition of the plant"),
    ('  model: {definitions: {F_f: "F_c*tanh(v)"}}', "controller.model.definitions.F_f", "dimensionless"),
    ('  model: {shape: 1}', "controller.model.shape", "unknown key"),
    ('  model: {}', "controller.model", "must not be empty"),
])
def test_bad_controller_models_are_located(section, key, message):
    err = load_error(model_text(section), "fcart.yaml")
    assert err.key == key and message in err.message and err.line is not None


def test_a_parameter_of_the_controller_model_only_needs_a_value_and_may_have_a_unit():
    model = load(model_text('  model: {parameters: {k_s: {value: 5, unit: "-"}}, definitions: {F_f: "F_c*tanh(v/(k_s*v_s))"}}'))
    assert {p.name: p.value for p in model.parameters}["k_s"] == 5
    assert "k_s" not in {p.name for p in plant_of(model).parameters}
    ScenarioRunner(model, "move", law_of(model)).run()
