"""Every bad input exits 1 with one located message and no traceback, for analyze and build."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from synth.cli import main

BAD = Path("tests/models/bad")
#: file -> (key, line or None, message fragment)
CASES = {
    "yaml_syntax": (None, 13, "YAML syntax error"),
    "missing_dynamics": ("dynamics", 1, "missing section 'dynamics'"),
    "unknown_section": ("extras", 14, "unknown key 'extras'"),
    "unknown_key": ("states.x1.units", 3, "unknown key 'units'"),
    "state_without_dynamics": ("states.x2", 4, "state 'x2' has no dynamics entry"),
    "dynamics_without_state": ("dynamics.x3", 14, "dynamics entry 'x3' is not a declared state"),
    "unknown_symbol": ("dynamics.x2", 13, "unknown symbol 'aa' (did you mean 'a'?)"),
    "import": ("dynamics.x2", 13, "only plain function names may be called"),
    "attribute": ("dynamics.x2", 13, "attribute access"),
    "subscript": ("dynamics.x2", 13, "subscript"),
    "lambda": ("dynamics.x2", 13, "lambda"),
    "function_not_allowed": ("dynamics.x2", 13, "function 'open' is not allowed"),
    "xor_power": ("dynamics.x2", 13, "use ** for powers"),
    "cyclic": ("definitions.b", 12, "cyclic definitions: b -> c -> b"),
    "parameter_nan": ("parameters.a", 9, "not a finite number"),
    "parameter_text": ("parameters.a", 9, "is not a number"),
    "bad_name": ("states.x-1", 3, "not a valid name"),
    "name_clash": ("parameters.x1", 9, "declared twice"),
    "not_square": ("outputs", 8, "not square: 1 output(s) but 2 input(s)"),
    "not_affine": ("dynamics.x2", 13, "not input-affine"),
    "relative_degree_undefined": ("outputs.y", 9, "relative degree undefined: no input reaches output 'y'"),
    "relative_degree_per_branch": ("outputs.y", 8, "differs across branches"),
    "singular": ("outputs", 8, "singular identically"),
    "poles_count": ("controller.poles.y", 15, "give 2 poles, not 3"),
    "poles_not_conjugate": ("controller.poles.y", 15, "needs its conjugate"),
    "poles_unstable": ("controller.poles.y", 15, "pole 0.5 is not stable"),
    "controller_unknown_key": ("controller.gain", 16, "unknown key 'gain'"),
    "surrogate_escape": ("dynamics.x1", 8, "write \\U0001d431 or the character itself"),
    "potential_velocity": ("mechanics.potential", 12, "may not depend on the velocities"),
    "mass_matrix_asymmetric": ("mechanics.mass_matrix", 12, "the mass matrix is not symmetric: entry (1, 2)"),
    "coordinate_range_inverted": ("mechanics.coordinates.q1.min", 10, "min (1) must be below max (-1)"),
    "nested_functions": ("outputs.y2", 13, "cannot decide whether the coefficient of u1 in y2^(1) is identically zero"),
}


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("command", ["analyze", "build"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_model_is_reported_located(case, command, capsys, tmp_path, monkeypatch):
    key, line, fragment = CASES[case]
    path = BAD / f"{case}.yaml"
    argv = ["analyze", str(path)] if command == "analyze" else [str(path), "-o", str(tmp_path / "out")]
    monkeypatch.chdir(Path.cwd())
    code, out, err = run(capsys, *argv)
    assert code == 1, err
    assert "Traceback" not in err and out == ""
    assert err.count("\n") == 1, err
    where = f"{path}:{line}:" if line else f"{path}:"
    assert err.startswith(where), err
    if key:
        assert err.startswith(f"{where} {key}: "), err
    assert fragment in err
    assert "__" not in err, "a message names a generated symbol the user never wrote"
    assert not (tmp_path / "out").exists()


def test_a_file_name_that_is_not_utf8_still_prints(capsys, tmp_path):
    """Linux hands Python such a name as lone surrogates; the message must print, not exit 2."""
    import os
    name = os.fsdecode(b"\xffmodel.yaml")
    path = tmp_path / name
    path.write_text("name: [\n")
    code, _, err = run(capsys, "analyze", str(path))
    assert code == 1 and "YAML syntax error" in err and "internal error" not in err


@pytest.mark.parametrize("spec, fragment", [
    ("{min: -1, max: 1, on_singular: 2.0}", "on_singular (2) lies outside the input's limits"),
    ("{min: -1, max: 1, on_singular: fast}", "is not a number"),
    ("{min: -1, max: 1, on_singular: .nan}", "not a finite number"),
])
def test_bad_on_singular_is_located(spec, fragment, tmp_path, capsys):
    text = Path("tests/models/series_dc_start.yaml").read_text().replace(
        "V: {description: terminal voltage, unit: V, min: 0.0, max: 250.0, on_singular: 20.0}", f"V: {spec}")
    path = tmp_path / "m.yaml"
    path.write_text(text)
    code, _, err = run(capsys, "analyze", str(path))
    line = text.splitlines().index(f"  V: {spec}") + 1
    assert code == 1 and err.startswith(f"{path}:{line}: inputs.V.on_singular: ") and fragment in err, err


@pytest.mark.parametrize("spec, key, fragment", [
    ("{after: 0.1, then: close}", None, None),                          # accepted
    ("3", "fallback", "a fallback is a mapping"),
    ("{then: close}", "fallback", "needs its time-out `after`"),
    ("{after: -0.1, then: close}", "fallback.after", "must be positive"),
    ("{after: 5 kg, then: close}", "fallback.after", "kg"),
    ("{after: 0.1, then: open}", "fallback.then", "then must be one of hold, close, rate"),
    ("{after: 0.1}", "fallback", "then must be one of"),
    ("{after: 0.1, then: rate}", "fallback", "needs `rate`"),
    ("{after: 0.1, then: rate, rate: 0}", "fallback.rate", "must be positive"),
    ("{after: 0.1, then: hold, rate: 2}", "fallback.rate", "is the limit of then: rate"),
    ("{after: 0.1, then: close, sensors: [speed]}", "fallback.sensors", "no measurement 'speed'"),
    ("{after: 0.1, then: close, sensors: [F]}", "fallback.sensors", "'F' does not measure a state as it is"),
    ("{after: 0.1, then: close, sensors: [s, s]}", "fallback.sensors", "listed twice"),
    ("{after: 0.1, then: close, when: ever}", "fallback.when", "unknown key 'when'"),
])
def test_bad_fallback_is_located(spec, key, fragment, tmp_path, capsys):
    """Issue 40 item 3: an input's fallback, each mistake one located line (and the model without
    measurements, and one whose estimator is derivative filters)."""
    from helpers import CYLINDER, with_fallback
    text = with_fallback(CYLINDER.read_text(), spec)
    path = tmp_path / "m.yaml"
    path.write_text(text)
    code, _, err = run(capsys, "analyze", str(path), "--no-robustness")
    if key is None:
        assert code == 0, err
        return
    line = next(k for k, ln in enumerate(text.splitlines(), 1) if "fallback:" in ln)
    assert code == 1 and err.startswith(f"{path}:{line}: inputs.U.{key}: ") and fragment in err, err


def test_a_fallback_needs_what_it_watches(tmp_path, capsys):
    from helpers import MODELS
    for model, fragment in (("uncertain_double_integrator", "the model has none"),
                            ("measured_cart", "a fallback is run by the EKF's step")):
        text = (MODELS / f"{model}.yaml").read_text()
        name = next(ln.split(":")[0].strip() for ln in text.split("inputs:", 1)[1].splitlines()[1:] if ":" in ln)
        text = text.replace(f"  {name}: {{", f"  {name}: {{fallback: {{after: 0.1, then: hold}}, ", 1)
        assert "fallback:" in text
        path = tmp_path / f"{model}.yaml"
        path.write_text(text)
        code, _, err = run(capsys, str(path), "-o", str(tmp_path / "out"))
        assert code == 1 and f": inputs.{name}.fallback: " in err and fragment in err and err.count("\n") == 1, err


def test_nothing_in_an_expression_runs(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, _ = run(capsys, "analyze", str(Path(__file__).parent / "models/bad/import.yaml"))
    assert code == 1
    assert not (tmp_path / "synth_pwned").exists()


def test_missing_file_and_usage_errors(capsys):
    code, _, err = run(capsys, "analyze", "no/such/model.yaml")
    assert code == 1 and err.startswith("no/such/model.yaml:1: file: cannot read model file")
    code, _, err = run(capsys, "simulate", "examples/hydraulic_cylinder.yaml")
    assert code == 1 and "--scenario" in err


def test_build_without_controller_section(capsys, tmp_path):
    src = Path("tests/models/unreached.yaml").read_text()
    model = tmp_path / "noctl.yaml"
    model.write_text(src.split("controller:")[0])
    code, _, err = run(capsys, str(model), "-o", str(tmp_path / "o"))
    assert code == 1 and re.match(rf"{re.escape(str(model))}:1: controller: .*no 'controller' section", err)
    code, out, _ = run(capsys, "analyze", str(model))
    assert code == 0 and "relative degree r             = 2" in out


def test_internal_error_exits_2(capsys, monkeypatch):
    import synth.symbolic.analysis
    monkeypatch.setattr(synth.symbolic.analysis, "analyze", lambda m: 1 / 0)
    code, _, err = run(capsys, "analyze", "examples/hydraulic_cylinder.yaml")
    assert code == 2 and "internal error" in err and "Traceback" not in err


@pytest.mark.parametrize("text, fragment", [
    ("name: m\nstates: !!python/object/apply:os.system ['touch synth_pwned']\n", "is not allowed"),
    ("a: &a [1, 2]\nb: &b [*a, *a]\nc: [*b, *b]\n", "anchors and aliases are not supported"),
    ("- just\n- a list\n", "must be a mapping"),
    ("", "must be a mapping"),
    ("name: m\nname: n\n", "duplicate key"),
])
def test_hostile_yaml(text, fragment, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "m.yaml"
    path.write_text(text)
    code, _, err = run(capsys, "analyze", str(path))
    assert code == 1 and fragment in err and "Traceback" not in err
    assert not (tmp_path / "synth_pwned").exists()


def test_closed_pipe_is_not_an_internal_error(monkeypatch, capsys):
    """`synth analyze --json | head -1`: the reader leaves early; no exit 2, no traceback."""
    import os
    read, write = os.pipe()
    os.close(read)
    with os.fdopen(write, "w") as closed:
        monkeypatch.setattr("sys.stdout", closed)
        # the reader's early exit is what is tested, not the robustness figures (test_build has them)
        code = main(["analyze", "examples/hydraulic_cylinder.yaml", "--json", "--no-robustness"])
    assert code == 141
    assert "internal error" not in capsys.readouterr().err
