"""Build and CLI: golden files, determinism, the JSON contract, help and version."""
from __future__ import annotations

import json

import pytest
from pathlib import Path

import synth
from synth.cli import main

from helpers import CYLINDER, ROOT

GOLDEN = Path("generated/hydraulic_cylinder")


def test_committed_reference_output_is_what_a_build_makes_now(tmp_path):
    assert main([str(CYLINDER), "-o", str(tmp_path)]) == 0
    made = sorted(p.name for p in tmp_path.iterdir())
    committed = sorted(p.name for p in GOLDEN.iterdir() if p.is_file())
    assert made == committed, "run `make regenerate` and commit generated/"
    for name in made:
        assert (tmp_path / name).read_bytes() == (GOLDEN / name).read_bytes(), \
            f"generated/hydraulic_cylinder/{name} is stale: run `make regenerate` and commit it"


def test_coupled_block_golden_c_is_unchanged():
    """A second golden file: the MIMO solve path with branches (tests/golden/, `make regenerate`)."""
    files = synth.build_files(synth.derive_law(synth.analyze(synth.load_model("tests/models/mimo_valves.yaml"))))
    for name in ("mimo_valves.c", "mimo_valves.h"):
        assert files[name] == Path(f"tests/golden/mimo_valves/{name}").read_text(), \
            f"tests/golden/mimo_valves/{name} is stale: run `make regenerate` after checking the change"


def test_two_builds_are_byte_identical_and_float32_differs(tmp_path):
    a = synth.build_files(synth.derive_law(synth.analyze(synth.load_model(CYLINDER))))
    b = synth.build_files(synth.derive_law(synth.analyze(synth.load_model(CYLINDER))))
    assert a == b
    f = synth.build_files(synth.derive_law(synth.analyze(synth.load_model(CYLINDER))), "float")
    assert "typedef float hydraulic_cylinder_real_t;" in f["hydraulic_cylinder.h"]
    assert json.loads(f["manifest.json"])["real"] == "float"


def test_analyze_json_is_exactly_one_object(capsys):
    assert main(["analyze", str(CYLINDER), "--json"]) == 0
    out = capsys.readouterr().out
    data = json.loads(out)
    for key in ("relative_degree", "disturbance_relative_degree", "difference_relative_degree",
                "max_difference_relative_degree", "disturbance_decouplable", "internal_dynamics_dim",
                "branches", "decoupling_matrix"):
        assert key in data


def test_manifest_contract():
    files = synth.build_files(synth.derive_law(synth.analyze(synth.load_model(CYLINDER))))
    m = json.loads(files["manifest.json"])
    assert m["name"] == "hydraulic_cylinder" and m["real"] == "double"
    assert m["x"] == ["x1", "x2", "x3", "x4"]
    # every slot with its unit (U's inferred: dimensionless)
    assert m["u"] == [{"name": "U", "min": -1.0, "max": 1.0, "fallback": 0.0, "unit": "1"}]
    assert m["ref"] == [{"signal": "y", "order": k, "unit": u} for k, u in enumerate(["m", "m/s", "m/s^2", "m/s^3"])]
    assert m["dist"] == [{"signal": "F_d", "order": 0, "unit": "N"}, {"signal": "F_d", "order": 1, "unit": "N/s"}]
    assert m["units"] == {"checked": True, "time": "s", "x": {"x1": "m", "x2": "m/s", "x3": "Pa", "x4": "Pa"},
                          "inferred": {"U": "1"}, "undetermined": [], "conversions": []}
    names = [p["name"] for p in m["params"]]
    gains = [p for p in m["params"] if p["role"] == "gain"]
    assert names[:3] == ["m_ta", "A_A", "phi"] and [g["name"] for g in gains] == ["c0_y", "c1_y", "c2_y"]
    assert gains[-1] == {"name": "c2_y", "value": 400.0, "role": "gain", "unit": "1/s", "output": "y", "order": 2}
    tuning = [p["name"] for p in m["params"] if p["role"] == "estimator"]
    assert tuning[0] == "T_s" and "q_F_d_1" in tuning and "r_F" in tuning
    unit = {p["name"]: p["unit"] for p in m["params"]}
    assert (unit["T_s"], unit["q_F_d_1"], unit["sigma0_F_d_1"], unit["r_F"], unit["m_ta"]) == \
        ("s", "N/s^(3/2)", "N/s", "N", "kg")
    step = m["step"]
    assert step["function"] == "hydraulic_cylinder_step" and step["init"] == "hydraulic_cylinder_init"
    assert step["meas"] == [{"name": "s", "expr": "x1", "unit": "m"}, {"name": "p_A", "expr": "x3", "unit": "Pa"},
                            {"name": "p_B", "expr": "x4", "unit": "Pa"}, {"name": "F", "expr": "F_d", "unit": "N"}]
    assert step["ref"] == m["ref"] and step["estimator"] == "ekf"
    assert step["estimated"] == ["x1", "x2", "x3", "x4", "F_d_0", "F_d_1", "E_oil", "m_ta", "F_c"]
    assert [s["member"] for s in step["state"]] == ["x", "dist", "ref", "u", "z", "P", "missing", "rejected",
                                                    "consistent", "run_innovation", "reach", "probation", "quiet"]
    assert step["status"] == {"MEAS_NONFINITE": 64, "ESTIMATOR": 128, "REJECTED": 256, "RESET": 512,
                              "UNREACHABLE": 1024}
    # every sensor of the cylinder measures an estimated quantity as it is: each has a reach, the
    # encoder's rate bounded by x2's declared range, the force sensor's by nothing but the estimate
    reach = {r["measurement"]: r for r in step["reach"]}
    assert reach["s"]["quantity"] == "x1" and reach["s"]["rate_bound"] == 1.0 and reach["s"]["cap_text"] == "0.9 m"
    assert reach["F"]["quantity"] == "F_d_0" and reach["F"]["rate_bound"] is None
    assert m["status"]["SATURATED"] == 1 and m["status"]["INPUT_NONFINITE"] == 2
    assert m["analysis"] == json.loads(json.dumps(synth.analysis_data(synth.analyze(synth.load_model(CYLINDER)))))
    header = files["hydraulic_cylinder.h"]
    struct = header.split("typedef struct {")[1].split("}")[0]
    fields = [line.split()[1].rstrip(";") for line in struct.strip().splitlines()
              if not line.strip().startswith("/*")]
    assert fields == names + [f"derived[{len(m['derived'])}]", "valid"]
    state = header.split("typedef struct {")[2].split("}")[0]
    members = [line.split()[1].rstrip(";") for line in state.strip().splitlines()]
    assert members == [f"{s['member']}[{s['size']}]" for s in step["state"]]
    assert m["params_update"] == "hydraulic_cylinder_params_update" and "1/m_ta" in m["derived"]


def test_casadi_file_loads(tmp_path):
    import casadi
    files = synth.build_files(synth.derive_law(synth.analyze(synth.load_model(CYLINDER))))
    path = tmp_path / "f.casadi"
    path.write_text(files["hydraulic_cylinder.casadi"])
    f = casadi.Function.load(str(path))
    assert f.name() == "hydraulic_cylinder_control"
    assert f.name_in() == ["x", "ref", "dist", "p"] and f.name_out() == ["u"]


def test_plant_function_matches_model():
    import casadi
    model = synth.load_model(CYLINDER)
    f = synth.plant_function(model)
    p = [q.value for q in model.parameters]
    xdot = casadi.DM(f([0.25, 0.0, 40e5, 30e5], [0.5], [100.0], p)).full().ravel()
    assert xdot[0] == 0.0 and xdot[1] == pytest.approx(((40e5 - 30e5 / 1.6754) * 3.1172e-3 - 500 - 100) / 100)
    assert xdot[2] > 0 and xdot[3] < 0  # U > 0 fills A, empties B
    xdot_neg = casadi.DM(f([0.25, 0.0, 40e5, 30e5], [-0.5], [0.0], p)).full().ravel()
    assert xdot_neg[2] < 0 and xdot_neg[3] > 0


def test_help_and_version(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"synth {synth.__version__}"
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "analyze" in out and "simulate" in out
    assert main(["analyze", "--help"]) == 0
    assert main([]) == 1


def test_text_summary(capsys):
    """analyze shows the poles a build ships (the recorded design's), says where they come from, and
    checks those: the ideal sampled loop of the recorded poles, the sampled loop as it runs."""
    from synth.model.numbers import pole_text
    from synth.design.record import design_path, read_record
    from synth.symbolic.gains import coefficients_from_poles, sampled_eigenvalue_magnitudes
    assert main(["analyze", str(CYLINDER)]) == 0
    out = capsys.readouterr().out
    assert "relative degree r             = 3" in out and "rho~ = 1" in out
    poles = read_record(design_path(str(CYLINDER))).poles["y"]
    mags = sampled_eigenvalue_magnitudes(coefficients_from_poles(poles), 0.004)
    assert ", ".join(f"{round(m, 3)}" for m in mags) in out
    record = read_record(design_path(str(CYLINDER)))

    def shown_of(ps):
        return ", ".join(pole_text(p).strip('"') for p in ps)       # e.g. -49.3, -75.6+228j, -75.6-228j
    shown = shown_of(poles)
    step = shown_of(record.step_poles["y"]) if record.step_poles else None
    if step is None:
        assert f"with the poles y: [{shown}] (recorded by `synth design` in" in out
    else:      # the design gave each configuration its own set
        assert (f"with the poles y: [{shown}] in _control (full state), y: [{step}] in _step (measurements) "
                "(recorded by `synth design` in") in out
    # the example's jump_side is said, in the summary and in the report with the definitions the law uses
    assert "x2: within |x2| < 0.005, the reference's derivative that x2 is (x2__side)" in out
    report = (ROOT / "generated" / "hydraulic_cylinder" / "report.md").read_text()
    assert "### Near a reversal (`controller.jump_side`)" in report and "x^{side}_{2}" in report
    # which gains each configuration of the firmware runs, and the scenarios each was verified on
    assert f"- `_control` on the full state: y: [{shown}] (`c0_y`, `c1_y`, `c2_y`); scenarios: bell, damped" in report
    if step is None:
        assert "Both configurations of the firmware run the same gains" in report
        assert (f"- `_step` on the measurements: y: [{shown}] (`c0_y`, `c1_y`, `c2_y`); scenarios: bell_measured, "
                "damped_measured, bell_no_force_sensor") in report
    else:
        assert "Each configuration of the firmware runs its own gains" in report
        assert (f"- `_step` on the measurements: y: [{step}] (`c0_y_step`, `c1_y_step`, `c2_y_step`); scenarios: "
                "bell_measured, damped_measured, bell_no_force_sensor") in report


def test_a_chain_warning_is_a_note_where_the_loop_as_it_runs_was_verified(tmp_path, capsys):
    """_step poles whose error ODE is unstable as a sampled integrator chain (|eigenvalues| 1.14) but
    whose loop as it runs is stable on every declared plant: the build verifies that loop and prints
    the chain's finding as a note; `synth analyze` (which verifies it too) says the same; without the
    verification (the analysis alone) it stays a warning."""
    text = CYLINDER.read_text().replace(
        '  poles: {y: [-300, "-50+50j", "-50-50j"]}',
        '  poles: {y: [-42.7, "-81+255j", "-81-255j"]}\n  step_poles: {y: [-68, "-39+265j", "-39-265j"]}')
    path = tmp_path / "soft.yaml"
    path.write_text(text)
    analysis = synth.analyze(synth.load_model(str(path)))
    finding = [w for w in analysis.chain_warnings if "of <name>_step (step_poles)" in w]
    assert len(finding) == 1 and any(w.startswith(finding[0]) for w in analysis.warnings)
    assert main([str(path), "-o", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    assert f"{path}: note: {finding[0]}; the sampled loop as it runs" in err and "warning: output 'y'" not in err, err
    assert main(["analyze", str(path)]) == 0
    out = capsys.readouterr().out
    assert f"note: {finding[0]}; the sampled loop as it runs" in out and "warning: output 'y'" not in out
    # simulate runs the build's check of poles no design recorded: a note there too (it said "warning:
    # ... choose slower poles" for poles the loop as it runs was verified with); without the check, a warning
    assert main(["simulate", str(path), "--scenario", "bell", "-o", str(tmp_path / "sim")]) == 0
    err = capsys.readouterr().err
    assert f"{path}: note: {finding[0]}; the sampled loop as it runs" in err and "warning: output 'y'" not in err, err
    assert main(["simulate", str(path), "--scenario", "bell", "--no-robustness", "-o", str(tmp_path / "sim")]) == 0
    assert f"{path}: warning: {finding[0]}" in capsys.readouterr().err


@pytest.mark.parametrize("spec, then", [("{after: 100 ms, then: hold}", "`hold`"),
                                        ("{after: 100 ms, then: close, sensors: [s]}", "`close`"),
                                        ("{after: 100 ms, then: rate, rate: 0.5}", "`rate` (0.5 1/s, `rate_fallback_U`)")])
def test_every_kind_of_input_fallback_builds_with_its_report_row(spec, then, tmp_path):
    """A fallback without a rate (hold, close) once stopped the report with an internal error (its
    template asked every fallback for its rate); each kind now builds and says what it does."""
    from helpers import with_fallback
    path = tmp_path / "hydraulic_cylinder.yaml"
    path.write_text(with_fallback(CYLINDER.read_text(), spec))
    law = synth.derive_law(synth.analyze(synth.load_model(str(path))))
    files = synth.build_files(law)
    row = next(line for line in files["report.md"].splitlines() if line.startswith("| `U` | `"))
    assert row.startswith(f"| `U` | {then} | 0.1 s (`t_fallback_U`) |"), row
    fallback = json.loads(files["manifest.json"])["step"]["fallback"][0]
    assert fallback["then"] == then.split("`")[1] and ("rate" in fallback) == ("rate" in then)
