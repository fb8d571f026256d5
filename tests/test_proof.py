"""Frama-C's Eva on the generated C (`synth MODEL.yaml --prove`, synth/proof.py).

Every model with a law, in double and float32: `_control` and `_params_update` without an alarm
and with every contract valid, on the model's ranges with Eva's default float checks and on any
double input with NaN and Inf allowed in between. The cylinder's `_step`: each alarm named with
the guard that catches it. A broken clip must be caught, Frama-C missing must be said in one
located line with the build otherwise as without --prove."""
from __future__ import annotations

import contextlib
import io
import json
import os
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from synth.build import build_files
from synth.emit.proof.harness import emit_proof_harness
from synth.proof import STEP_ENTRY, frama_c, prove, proven
from synth.symbolic.domain import box
from synth.symbolic.estimator import estimator_of

from helpers import CYLINDER, LAW_MODELS, MODELS, fuzz_settings, law_of
from test_random_plants import laws_of, plant

ROOT = Path(__file__).resolve().parent.parent
needs_frama_c = pytest.mark.skipif(frama_c() is None, reason="frama-c not installed (Debian: frama-c-base; "
                                                              "`make tools` installs it)")


#: float32 on the shapes that differ from double in the C: a predicted valve block, a 2x2 block with
#: valves, a coupled arm, the subdivided nonlinear terms, the published law with an inexact limit
FLOAT_MODELS = [str(CYLINDER)] + [str(MODELS / f) for f in ("mimo_valves.yaml", "nonsmooth.yaml",
                                                             "published/two_link_arm.yaml", "published/tora.yaml")]


def law_of_text(text: str):
    import synth
    return synth.derive_law(synth.analyze(synth.load_model_text(text, "cylinder.yaml")))


@needs_frama_c
@pytest.mark.parametrize("real", ["double", "float"])
def test_every_law_proves_without_alarm_on_its_ranges_and_on_any_double(real):
    """Double: every model with a law; float32: FLOAT_MODELS (`make bench` proves them all)."""
    def one(path):
        law = law_of(path)
        return path, prove(build_files(law, real), law, real, step=False)

    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(one, LAW_MODELS if real == "double" else FLOAT_MODELS))
    failures = []
    for path, proof in results:
        entries = {e["entry"]: e for e in proof["entries"]}
        assert set(entries) == {"synth_eva_control", "synth_eva_control_any"}
        for entry in entries.values():
            name = law_of(path).model.name
            assert set(entry["ensures"]) == {f"{name}_control", f"{name}_params_update"}, path
            assert f"{name}_control" in entry["requires"], path
            if not proven(entry):
                failures.append((Path(path).name, entry["entry"], entry["alarms"][:3], entry["ensures"]))
    assert not failures


@needs_frama_c
@pytest.mark.parametrize("real", ["double", "float"])
@pytest.mark.parametrize("model", [str(CYLINDER), str(MODELS / "measured_cart.yaml"), str(MODELS / "scheduled_cart.yaml")])
def test_the_step_proves_without_alarm_in_the_declared_box(model, real):
    """_init and one _step from readings and references in their ranges, Eva's default float checks:
    no alarm (no operation of the step can give NaN or Inf there: the EKF's corrections, Jacobian and
    covariance factor are bounded in a form the analyser follows), and every contract valid."""
    law = law_of(model)
    name = law.model.name
    proof = prove(build_files(law, real), law, real, only=(STEP_ENTRY,))
    step = proof["entries"][0]
    assert step["entry"] == STEP_ENTRY
    assert step["alarms"] == [], step["alarms"][:5]
    assert proven(step), step["ensures"]
    promised = {"status_bits", "invariant"} | ({"z_finite", "P_finite"} if estimator_of(law).kind == "ekf" else set())
    assert promised <= set(step["ensures"][f"{name}_step"])


@needs_frama_c
@pytest.mark.parametrize("real", ["double", "float"])
@pytest.mark.parametrize("model", [str(CYLINDER), str(MODELS / "measured_cart.yaml"), str(MODELS / "scheduled_cart.yaml")])
def test_the_step_keeps_its_invariant_for_ever_on_any_double(model, real):
    """_init establishes <name>_invariant on any double parameters and readings, and one _step from
    any state satisfying it (any double parameters, readings and references) keeps it and its
    contract: 0 alarms, every ensures and the requires of each call valid. By induction: every step."""
    law = law_of(model)
    name = law.model.name
    proof = prove(build_files(law, real), law, real, only=("synth_eva_init_any", "synth_eva_step_any"))
    runs = {e["entry"]: e for e in proof["entries"]}
    assert set(runs) == {"synth_eva_init_any", "synth_eva_step_any"}
    init, step = runs["synth_eva_init_any"], runs["synth_eva_step_any"]
    for run in (init, step):
        assert proven(run), (run["entry"], run["alarms"][:3], run["ensures"])
    assert step["requires"][f"{name}_step"]["invariant"] == "valid"      # the harness's state satisfies it
    assert step["ensures"][f"{name}_step"]["invariant"] == "valid"
    assert init["ensures"][f"{name}_init"]["invariant"] == "valid"
    if estimator_of(law).kind == "ekf":
        assert {"z_finite", "P_finite"} <= set(step["ensures"][f"{name}_step"])


@needs_frama_c
def test_a_step_that_does_not_repair_its_state_is_caught():
    """The invariant's proof can fail: _keep that reports but does not restart leaves it unproven."""
    law = law_of(str(CYLINDER))
    files = build_files(law)
    code = files["hydraulic_cylinder.c"]
    repair = "return hydraulic_cylinder_restart(p, s, meas, good) | HYDRAULIC_CYLINDER_STATUS_ESTIMATOR;"
    assert code.count(repair) == 2
    files["hydraulic_cylinder.c"] = code.replace(repair, "return HYDRAULIC_CYLINDER_STATUS_ESTIMATOR;")
    step, = prove(files, law, only=("synth_eva_step_any",))["entries"]
    assert step["ensures"]["hydraulic_cylinder_step"]["invariant"] != "valid"


#: smooth terms for the coupled plants (no division, no overflow on [-2, 2]): the proof on the
#: declared ranges then has nothing to excuse, so any alarm is the elimination's
SMOOTH = ("x1", "x2*x3", "sin(x1)", "cos(x2 - x3)", "x1*x2", "tanh(x3)", "0.5*x2**2", "x3 - x1", "exp(0.3*x1)")


@needs_frama_c
@fuzz_settings(3)
@given(st.lists(st.tuples(st.sampled_from((3, 4)), st.lists(st.sampled_from(SMOOTH), min_size=9, max_size=9),
                          st.lists(st.booleans(), min_size=4, max_size=4)), min_size=2, max_size=2),
       st.sampled_from(["double", "float"]))
def test_coupled_blocks_of_three_and_four_inputs_prove_on_their_declared_ranges(specs, real):
    """The elimination of 3 and 4 coupled inputs (random couplings, limited or not): 0 alarms on the
    declared ranges with the default float checks, and the contract on any double."""
    from test_random_plants import coupled_plant_text
    import synth
    for k, (n, exprs, limited) in enumerate(specs):
        text = coupled_plant_text(k, n, exprs[:4], exprs[3:7], exprs[6:], limited[:n])
        law = synth.derive_law(synth.analyze(synth.load_model_text(text, f"coupled{k}.yaml")))
        assert [len(b.inputs) for b in law.blocks] == [n], text
        proof = prove(build_files(law, real), law, real, step=False)
        for entry in proof["entries"]:
            assert proven(entry), (text, real, entry["entry"], entry["alarms"][:3])


@needs_frama_c
def test_the_published_vessel_proves_and_a_failed_proof_names_what_eva_could_not_bound(tmp_path):
    """CyberShip II (3 coupled inputs, every state and input declared): --prove exits 0. A law that
    overflows in its box (exp(x1), x1 up to 1000) exits 1 naming the function and the operation,
    and whether the states had ranges (the sampling domain's box otherwise)."""
    proc = run_cli(str(MODELS / "published" / "cybership2.yaml"), "--prove", "-o", str(tmp_path / "vessel"))
    assert proc.returncode == 0, proc.stderr[-800:]
    assert proc.stderr.count("synth_eva_control: 0 alarms") == 1
    text = ("name: overflowing\nstates:\n  x1: {min: -1000.0, max: 1000.0}\ninputs:\n  u: {}\noutputs:\n"
            "  y: x1\ndynamics:\n  x1: exp(x1) + u\ncontroller:\n  poles: {y: [-2]}\n")
    for declared, says in ((True, "every state and disturbance has its declared range"),
                           (False, "these have no declared min/max (the sampling domain's box was used): x1")):
        model = tmp_path / f"overflowing_{declared}.yaml"
        model.write_text(text if declared else text.replace("{min: -1000.0, max: 1000.0}", "{}"))
        proc = run_cli(str(model), "--prove", "-o", str(tmp_path / f"out_{declared}"))
        errors = [ln for ln in proc.stderr.splitlines() if ": prove: " in ln]
        assert proc.returncode == 1 and len(errors) == 1, proc.stderr[-800:]
        assert "Eva could not bound 1 operation, in overflowing_control (precondition of exp" in errors[0]
        assert says in errors[0] and "Traceback" not in proc.stderr


@needs_frama_c
def test_the_step_with_an_input_fallback_proves_on_its_box_and_for_ever():
    """Issue 40 item 3: the cylinder with `U: {fallback: {after: 100 ms, then: rate, rate: 0.5}}` in
    float32 (the clip of the rate limit, the last command of a state of any bits): _step on the
    declared box, _init and _step for ever on any double, 0 alarms and every contract valid."""
    import synth
    from helpers import shipped_cylinder_text, with_fallback
    from synth.proof import STEP_ANY_ENTRIES
    text = with_fallback(shipped_cylinder_text(), "{after: 100 ms, then: rate, rate: 0.5}")
    law = synth.derive_law(synth.analyze(synth.load_model_text(text, "fallback.yaml")))
    assert "STATUS_TIMEOUT" in build_files(law, "float")["hydraulic_cylinder.c"]
    proof = prove(build_files(law, "float"), law, "float", only=(STEP_ENTRY,) + tuple(e for e, _ in STEP_ANY_ENTRIES))
    assert len(proof["entries"]) == 1 + len(STEP_ANY_ENTRIES)
    for entry in proof["entries"]:
        assert entry["alarms"] == [] and proven(entry), (entry["entry"], entry["alarms"][:3], entry["ensures"])


@needs_frama_c
def test_a_broken_clip_is_caught():
    """The proof can fail: u written as twice its clipped value breaks the ensures."""
    law = law_of(str(MODELS / "first_order.yaml"))
    files = build_files(law)
    code = files["first_order.c"]
    assert "u[0] = FIRST_ORDER_MAX_u;" in code
    files["first_order.c"] = code.replace("u[0] = FIRST_ORDER_MAX_u;", "u[0] = 2.0 * FIRST_ORDER_MAX_u;")
    proof = prove(files, law, step=False)
    for entry in proof["entries"]:
        assert not proven(entry)
        assert entry["ensures"]["first_order_control"]["u_u"] != "valid"


def test_harness_puts_each_input_in_its_declared_range_or_sampling_domain():
    law = law_of(str(CYLINDER))
    harness = emit_proof_harness(law)["proof/hydraulic_cylinder_eva.c"]
    m = law.model
    for k, s in enumerate(m.states):
        lo, hi = box(m, s)
        assert f"x[{k}] = Frama_C_double_interval({lo!r}, {hi!r});" in harness
        if s.min is not None and s.max is not None:
            assert (lo, hi) == (s.min, s.max)
    assert "Frama_C_make_unknown((char *)x, sizeof x);" in harness
    assert "hydraulic_cylinder_step(&p, &s, meas, ref, u);" in harness
    float_harness = emit_proof_harness(law, "float")["proof/hydraulic_cylinder_eva.c"]
    assert "Frama_C_float_interval(0.0f, 0.5f)" in float_harness


def test_the_box_names_every_interval_the_model_does_not_declare():
    """The cylinder declares the ranges of its states, F_d and parameters: the harness takes what
    the model does not declare (dF_d/dt, the references' derivatives) from the sampling domain and
    says so (the report lists them, `box_not_declared`); a model without them gets the sampling
    domain's intervals, named as such."""
    from synth.emit.proof.harness import harness_box
    box = {f"{r['where']} {r['name']}": r for r in harness_box(law_of(str(CYLINDER)))}
    assert box["x x1"]["why"] == box["x x2"]["why"] == box["x x3"]["why"] == box["dist F_d"]["why"] == "declared"
    assert box["dist F_d^(1)"]["why"] == "the sampling domain's magnitude of a derivative"
    assert box["step meas s"]["why"] == "x1 over the boxes"
    bare = CYLINDER.read_text().replace(", min: -1.0, max: 1.0}", "}").replace(", unit: N, min: -30.0e3, max: 30.0e3}", ", unit: N}")
    box = {f"{r['where']} {r['name']}": r for r in harness_box(law_of_text(bare))}
    assert box["x x2"]["why"] == box["dist F_d"]["why"] == "the sampling domain"
    vessel = harness_box(law_of(str(MODELS / "published" / "cybership2.yaml")))
    assert all(r["why"] == "declared" for r in vessel if r["where"] == "x")
    assert {r["why"] for r in vessel if r["why"] != "declared"} <= {
        "the range of xn", "the range of ye", "the range of psi", "the sampling domain's magnitude of a free variable"}


def run_cli(*args) -> subprocess.CompletedProcess:
    """synth's main() in this process (the laws and imports are warm), as a completed process."""
    from synth.cli import main
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(args))
    return subprocess.CompletedProcess(list(args), code, out.getvalue(), err.getvalue())


@needs_frama_c
def test_prove_writes_the_proof_into_manifest_report_and_proof_folder(tmp_path):
    model = str(MODELS / "pendulum.yaml")
    outs = []
    for n in range(2):
        out = tmp_path / f"out{n}"
        proc = run_cli(model, "--prove", "-o", str(out))
        assert proc.returncode == 0, proc.stderr
        assert proc.stderr.count("note: proof: ") == 2
        outs.append({p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()})
    assert outs[0] == outs[1], "the proof output is deterministic"
    out = tmp_path / "out0"
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["proof"]["tool"].startswith("Frama-C ")
    assert [e["entry"] for e in manifest["proof"]["entries"]] == ["synth_eva_control", "synth_eva_control_any"]
    assert all(proven(e) for e in manifest["proof"]["entries"])
    assert (out / "proof" / "pendulum_eva.c").exists() and (out / "proof" / "eva_prelude.h").exists()
    report = (out / "report.md").read_text()
    elsewhere = manifest["proof"]["box_not_declared"]
    from synth.emit.proof.harness import harness_box
    assert [r["from"] for r in elsewhere] == [r["why"] for r in harness_box(law_of(model)) if r["why"] != "declared"]
    for r in elsewhere:
        assert f"| `{r['input']}` | [{r['lo']}, {r['hi']}] | {r['from']} |" in report
    assert "## Proof (Frama-C Eva)" in report and "synth_eva_control_any" in report
    # the commands the report gives run as they stand, from proof/
    command = manifest["proof"]["entries"][0]["command"]
    proc = subprocess.run(["sh", "-c", command], cwd=out / "proof", capture_output=True, text=True,
                          env={**os.environ, "PWD": str(out / "proof")})
    assert proc.returncode == 0 and (out / "proof" / "synth_eva_control.csv").exists(), proc.stderr[-400:]
    # a build without --prove into the same folder removes the stale proof
    assert run_cli(model, "-o", str(out)).returncode == 0
    assert not (out / "proof").exists() and "proof" not in json.loads((out / "manifest.json").read_text())


def test_prove_without_frama_c_says_so_in_one_located_line_and_builds(tmp_path, monkeypatch):
    model = str(MODELS / "pendulum.yaml")
    out = tmp_path / "out"
    monkeypatch.setenv("FRAMA_C", "no-such-frama-c")
    proc = run_cli(model, "--prove", "-o", str(out))
    assert proc.returncode == 1
    errors = [ln for ln in proc.stderr.splitlines() if ": prove: " in ln]
    assert len(errors) == 1 and errors[0].startswith(f"{model}:1: prove: ") and "frama-c" in errors[0], proc.stderr
    assert "Traceback" not in proc.stderr
    assert (out / "pendulum.c").exists() and not (out / "proof").exists()
    assert "proof" not in json.loads((out / "manifest.json").read_text())


@needs_frama_c
@fuzz_settings(2)
@given(st.lists(plant, min_size=3, max_size=3))
def test_random_plants_keep_their_contract_on_any_double(specs):
    """Random plants (the expression trees of test_random_plants, every whitelisted function):
    whatever the law computes, Eva proves u finite and within its limits and the status bits the
    declared ones, on any double input; on the ranges, where the random law may well divide by
    zero inside the box, the contracts still hold (under that run's alarms)."""
    laws = laws_of(specs)
    assert laws, "no random plant was accepted"
    for text, law in laws:
        proof = prove(build_files(law), law, step=False)
        runs = {e["entry"]: e for e in proof["entries"]}
        assert proven(runs["synth_eva_control_any"]), (text, runs["synth_eva_control_any"]["alarms"][:3])
        assert all(s == "valid" for f in runs["synth_eva_control"]["ensures"].values() for s in f.values()), text


def test_a_reading_unbounded_over_the_boxes_is_any_large_number(monkeypatch):
    import sympy
    from synth.emit.proof import harness as proof_harness
    law = law_of(str(MODELS / "measured_cart.yaml"))
    monkeypatch.setattr(proof_harness, "interval_of", lambda expr, boxes: (-sympy.oo, sympy.Integer(3)))
    harness = emit_proof_harness(law)["proof/measured_cart_eva.c"]
    assert "meas[0] = Frama_C_double_interval(-1e+300, 3.0);" in harness and ", unbounded" in harness


@needs_frama_c
def test_jump_side_keeps_control_proven_in_float32():
    """`controller: jump_side`: each friction piece takes x2 clamped to its own side, so the branch the
    reference picks never extrapolates exp(-x2/c_s) past the jump (an overflow Eva found in float32)."""
    from test_law import _cylinder_with_jump_side
    law = law_of_text(_cylinder_with_jump_side())
    proof = prove(build_files(law, "float"), law, "float", step=False)
    for entry in proof["entries"]:
        assert proven(entry), (entry["entry"], entry["alarms"][:3])
