"""Analysis: the reference plant's facts and the model zoo."""
from __future__ import annotations

import json
import math

import pytest
import sympy

import synth
from synth.model.expressions import symbol
from synth.emit.analysis.summary import analysis_data

from helpers import CYLINDER, MODELS, chain_module


def data_of(path):
    return analysis_data(synth.analyze(synth.load_model(path)))


def test_cylinder_reference_results():
    d = data_of(CYLINDER)
    assert d["relative_degree"] == [3]
    assert d["disturbance_relative_degree"] == [2]
    assert d["difference_relative_degree"] == [1]
    assert d["max_difference_relative_degree"] == 1
    assert d["disturbance_decouplable"] is False
    assert d["internal_dynamics_dim"] == 1
    assert d["branches"] == ["U >= 0", "U < 0"]
    assert d["decoupling_matrix"]["nonsingular"] is True
    branch = d["decoupling_matrix"]["blocks"][0]["branches"][0]
    assert branch["singular_where"] == "V_A*a2 + V_B*a1*phi = 0"
    c = d["controller"]
    assert c["coefficients"]["y"] == pytest.approx([1.5e6, 35000.0, 400.0])
    assert [round(m, 2) for m in c["discrete_eigenvalue_magnitudes"]["y"]] == [0.82, 0.82, 0.50]
    assert c["sampled_loop_stable"] is True
    json.dumps(d)


def test_friction_derivative_is_taken_almost_everywhere():
    a = synth.analyze(synth.load_model(CYLINDER))
    defs = dict(a.definitions)
    dff = defs[symbol("dF_f__dx2")]
    x2, f_vi, F_s, c_s = (symbol(n) for n in ("x2", "f_vi", "F_s", "c_s"))
    paper = f_vi - F_s / c_s * sympy.exp(-abs(x2) / c_s)
    for value in (0.003, 0.5, -0.003, -0.5):
        got = dff.subs(x2, value)
        want = paper.subs(x2, value)
        assert sympy.simplify(got - want) == 0
    everything = [e for _, e in a.definitions] + list(a.outputs[0].derivatives)
    everything += [e for b in a.blocks for br in b.branches for e in list(br.matrix) + list(br.drift)]
    assert not any(e.has(sympy.DiracDelta, sympy.Heaviside, sympy.Derivative) for e in everything)


@pytest.mark.parametrize("name, r, rd, rho_max, decouplable, internal, blocks", [
    ("first_order", [1], [1], 0, True, 0, [["u"]]),
    ("pendulum", [2], [2], 0, True, 0, [["tau"]]),
    ("mimo", [2, 2], [2, 3], 0, True, 0, [["u1", "u2"]]),
    ("decouplable", [2], [3], 0, True, 1, [["u"]]),
    ("unreached", [2], [None], 0, True, 1, [["u"]]),
    ("valves2", [1, 1], [1, 2], 0, True, 0, [["v1"], ["v2"]]),
    ("mimo_valves", [1, 1], [None, None], 0, True, 0, [["v1", "v2"]]),
    ("nonsmooth", [2], [None], 0, True, 0, [["u"]]),
    ("signed_input", [1], [1], 0, True, 0, [["q"]]),
    ("pow_minus_one", [1], [None], 0, True, 0, [["u"]]),
    ("hidden_zero", [2], [None], 0, True, 0, [["u"]]),
    ("hidden_zero_numbers", [2], [None], 0, True, 0, [["u"]]),
    ("late_definition", [3], [None], 0, True, 0, [["u"]]),
    ("cstr_unbounded", [2], [None], 0, True, 0, [["Tc"]]),
])
def test_zoo(name, r, rd, rho_max, decouplable, internal, blocks):
    d = data_of(MODELS / f"{name}.yaml")
    assert d["relative_degree"] == r
    assert d["disturbance_relative_degree"] == rd
    assert d["difference_relative_degree"] == [None if b is None else a - b for a, b in zip(r, rd)]
    assert d["max_difference_relative_degree"] == rho_max
    assert d["disturbance_decouplable"] is decouplable
    assert d["internal_dynamics_dim"] == internal
    assert [b["inputs"] for b in d["decoupling_matrix"]["blocks"]] == blocks


def test_mimo_decoupling_matrix_is_coupled():
    d = data_of(MODELS / "mimo.yaml")
    matrix = d["decoupling_matrix"]["blocks"][0]["branches"][0]["matrix"]
    assert matrix == [["1", "k*s"], ["c*cos(x1)", "1"]]


def test_valve_branches_stay_per_block():
    d = data_of(MODELS / "valves2.yaml")
    assert d["branches"] == ["v1 >= 0", "v1 < 0", "v2 >= 0", "v2 < 0"]


def test_chain_blocks_grow_linearly():
    chain = chain_module()
    for n in (1, 3):
        a = synth.analyze(synth.load_model_text(chain.chain_yaml(n), f"chain{n}.yaml"))
        assert len(a.blocks) == n and all(len(b.branches) == 2 for b in a.blocks)
        assert a.relative_degrees == (3,) * n
        assert [o.disturbance_relative_degree for o in a.outputs] == [2 * (n - i) + 2 for i in range(1, n + 1)]


def test_sampled_loop_warning():
    text = (MODELS / "pendulum.yaml").read_text().replace("sample_time: 0.001", "sample_time: 0.5")
    a = synth.analyze(synth.load_model_text(text, "p.yaml"))
    assert a.warnings and "not stable" in a.warnings[0]
    assert max(a.gains.sampled_magnitudes[0]) > 1


def test_model_built_in_python_matches_yaml():
    x, v, u, d = (symbol(n) for n in ("x", "v", "u", "d"))
    k = symbol("k")
    model = synth.Model.build("cart", states={"x": v, "v": -k * v + u + d}, inputs=["u"],
                              disturbances=["d"], outputs={"y": x}, parameters={"k": 0.5},
                              controller={"poles": {"y": [-2, -3]}})
    a = synth.analyze(model)
    assert a.relative_degrees == (2,) and a.outputs[0].disturbance_relative_degree == 2
    law = synth.derive_law(a)
    assert law.gains[0].value == pytest.approx(6.0) and law.gains[1].value == pytest.approx(5.0)
    assert math.isclose(float(law.blocks[0].branches[0].solution[0].subs(
        {s.sym: 0 for s in law.references + law.disturbances} | {x: 0, v: 0})), 0.0)


def test_several_disturbances_take_the_smallest_degree():
    x, v, w, u, d1, d2 = (symbol(n) for n in ("x", "v", "w", "u", "d1", "d2"))
    model = synth.Model.build("two", states={"x": v, "v": w + d2, "w": u + d1}, inputs=["u"],
                              disturbances=["d1", "d2"], outputs={"y": x},
                              controller={"poles": {"y": [-1, -2, -3]}})
    d = analysis_data(synth.analyze(model))
    assert d["relative_degree"] == [3]
    assert d["disturbance_relative_degree_by_disturbance"] == {"d1": [3], "d2": [2]}
    assert d["disturbance_relative_degree"] == [2] and d["max_difference_relative_degree"] == 1
    law = synth.derive_law(synth.analyze(model))
    assert [(s.signal, s.order) for s in law.disturbances] == [("d1", 0), ("d1", 1), ("d2", 0), ("d2", 1)]
    solution = law.blocks[0].branches[0].solution[0]
    assert symbol("d2__1") in solution.free_symbols and symbol("d1") in solution.free_symbols


def test_cancellations_hidden_in_coefficients_and_definitions():
    """Issue 7 defects 2 and 3: r is decided on the coefficient's value, not on the spelling."""
    for name, r in (("hidden_zero", 2), ("hidden_zero_numbers", 2), ("late_definition", 3)):
        a = synth.analyze(synth.load_model(MODELS / f"{name}.yaml"))
        assert a.relative_degrees == (r,), name
    # with the definition written out by hand the answer is the same
    p, v, w, u, a_ = (symbol(n) for n in ("p", "v", "w", "u", "a"))
    inlined = synth.Model.build("inlined", states={"p": v, "v": (-p - u) / a_, "w": u}, inputs=["u"],
                                outputs={"y": a_ * v + w}, parameters={"a": 2.0})
    assert synth.analyze(inlined).relative_degrees == (3,)


def test_structure_that_holds_only_at_the_parameter_values_is_refused():
    x, u, a = symbol("x"), symbol("u"), symbol("a")
    model = synth.Model.build("tuned", states={"x": (a - 2) * u + x}, inputs=["u"], outputs={"y": x},
                              parameters={"a": 2.0})
    with pytest.raises(synth.errors.AnalysisError) as info:
        synth.analyze(model)
    assert "vanishes at the given parameter values but not identically" in str(info.value)


def test_numerically_zero_but_not_provably_is_refused():
    """atan(x) + atan(1/x) = pi/2 for x > 0 only: zero on the domain, not an identity SymPy shows."""
    x, z, u = symbol("x"), symbol("z"), symbol("u")
    model = synth.Model.build("undecided", states={"x": sympy.Integer(0), "z": u * (sympy.atan(x) + sympy.atan(1 / x)
                                                                                     - sympy.pi / 2)},
                              inputs=["u"], outputs={"y": z},
                              state_info={"x": synth.Variable("x", min=0.1, max=10.0)})
    with pytest.raises(synth.errors.AnalysisError) as info:
        synth.analyze(model)
    assert "cannot decide whether the coefficient of u in y^(1) is identically zero" in str(info.value)


def test_arrhenius_cstr_without_bounds_samples_where_exp_is_finite():
    """Issue 7 defect 4: with T sampled in [-1, 1], exp(-8750/T) under/overflowed: 'singular'."""
    a = synth.analyze(synth.load_model(MODELS / "cstr_unbounded.yaml"))
    assert a.relative_degrees == (2,)
    assert a.blocks[0].branches[0].singular_where == "CA = 0"


def test_sampling_domain_follows_bounds_nominal_and_scenarios():
    from synth.symbolic.domain import sample
    x, v, w, u = (symbol(n) for n in ("x", "v", "w", "u"))
    model = synth.Model.build("dom", states={"x": v, "v": w, "w": u}, inputs=[synth.Variable("u", min=-2, max=3)],
                              outputs={"y": x},
                              state_info={"x": synth.Variable("x", min=10.0, max=20.0),
                                          "v": synth.Variable("v", nominal=1e5),
                                          "w": synth.Variable("w", min=0.0)})
    pts = sample(model, count=8)
    assert ((pts[x] >= 10) & (pts[x] <= 20)).all()
    assert ((pts[v] >= 0.5e5) & (pts[v] <= 1.5e5)).all()
    assert (pts[w] > 0).all() and ((pts[u] >= -2) & (pts[u] <= 3)).all()


def test_singular_identically_names_only_what_the_user_wrote():
    text = """
name: twins
states: {x1: {}, x2: {}, x3: {}, x4: {}}
inputs: {u1: {}, u2: {}}
outputs: {y1: x1, y2: x2}
definitions: {F: sin(x3)**2, G: 1 - cos(x3)**2}
dynamics: {x1: F + x4, x2: G + x4, x3: u1, x4: u2}
"""
    with pytest.raises(synth.errors.AnalysisError) as info:
        synth.analyze(synth.load_model_text(text, "twins.yaml"))
    message = str(info.value)
    assert "singular identically" in message and "__" not in message


def test_cylinder_zero_dynamics_is_the_pressure_level():
    """n - r = 1: under perfect tracking x1, x2 and the force balance are fixed; x4 is left.

    At every operating point of the example U* = 0 and the pressure level has eigenvalue 0:
    a continuum of equilibria, neither attracting nor repelling.
    """
    d = data_of(CYLINDER)["zero_dynamics"]
    assert d["dimension"] == 1 and d["coordinates"] == ["x4"]
    assert d["equations"] == {"x4": "E_oil*(A_A*x2/phi - B_v*K_v*U*a2)/V_B"}
    assert d["constraints"][:2] == ["x1 = y_rt", "x2 = y_rt'"]
    assert [e["scenario"] for e in d["equilibria"]] == ["bell", "damped", "damped_physical", "bell_estimated",
                                                          "bell_measured", "damped_measured", "bell_no_force_sensor"]
    for e in d["equilibria"]:
        assert e["state"]["x1"] == pytest.approx(0.25) and e["state"]["x2"] == 0.0
        assert abs(e["input"]["U"]) < 1e-12
        force = (e["state"]["x3"] - e["state"]["x4"] / 1.6754) * 3.1172e-3 - 500.0
        assert force == pytest.approx({"bell": 2.468, "damped": 19999.9}[e["scenario"].split("_")[0]], abs=0.5)
        assert abs(e["eigenvalues"][0]["re"]) < 1e-6 and e["stable"] == "unknown"
    assert d["stable"] == "unknown" and "not isolated" in d["note"]


def test_zero_dynamics_text_names_the_law_and_the_stability_per_operating_point():
    from synth.emit.analysis.summary import analysis_text
    a = synth.analyze(synth.load_model(CYLINDER))
    text = analysis_text(a)
    assert "where U is the law at zero error" in text
    assert "stable (the worst case over the operating points above): unknown" in text
    d = analysis_data(a)["zero_dynamics"]
    assert d["inputs_in_equations"] == ["U"]
    assert set(d["stable_by_operating_point"]) == {e["scenario"] for e in d["equilibria"]}


def test_zero_dynamics_coordinates_come_from_the_manifold_without_an_equilibrium():
    """x1 and x3 are the output's derivatives: the coordinates are x2, x4 (not the last two
    states); x4' = c never vanishes, and the reason says so without a meaningless residual."""
    a = synth.analyze(synth.load_model(MODELS / "zd_no_equilibrium.yaml"))
    z = a.zero_dynamics
    assert z.coordinates == ("x2", "x4") and z.equations == (("x2", "x4"), ("x4", "c"))
    assert not z.equilibria and len(z.unresolved) == 1
    where, why = z.unresolved[0]
    assert where == "s" and "x4' = 1 there" in why and "does not depend on the states" in why
    assert "residual" not in why and "e+" not in why
    assert analysis_data(a)["zero_dynamics"]["stable_by_operating_point"] == {"s": "unknown"}


def test_a_start_on_the_singular_set_says_whether_the_state_can_leave():
    path = MODELS / "series_dc_start.yaml"
    declared = synth.analyze(synth.load_model(path)).warnings
    assert len(declared) == 1 and "the declared on_singular input (V = 20) until the state leaves" in declared[0]
    text = path.read_text().replace(", on_singular: 20.0", "")
    bare = synth.analyze(synth.load_model_text(text, "motor.yaml")).warnings
    assert len(bare) == 1 and "(V = 0) the initial state is an equilibrium" in bare[0]
    assert "declare inputs.V.on_singular" in bare[0]


@pytest.mark.parametrize("output, dynamics, fragment", [
    ("sin(" * 10 + "q1" + ")" * 10, None, "has grown to more than 20000 expression nodes"),
    ("sin(" * 10 + "a*q1 + q2" + ")" * 10, {"q1": "(-p - u)/a", "q2": "u"}, "has grown to"),
], ids=["nested chain", "cancelling input"])
def test_growing_derivatives_stop_with_a_located_message(output, dynamics, fragment, tmp_path):
    """Found by fuzzing: a nested output whose derivatives swell ran for minutes; now a budget
    (a hang detector here, not a speed goal: the subprocess is given two minutes)."""
    import subprocess
    import sys
    n = 7
    dyn = dynamics or {f"q{i}": (f"q{i + 1}" if i < n else "u") for i in range(1, n + 1)}
    states = {f"q{i}": "{min: -1.0, max: 1.0}" for i in range(1, n + 1)}
    lines = ["name: swell", "states:"] + [f"  {k}: {v}" for k, v in states.items()] + \
        ["inputs:", "  u: {min: -1.0, max: 1.0}", "outputs:", f"  y: {output}", "parameters: {a: 2.0, p: 0.5}",
         "dynamics:"] + [f"  {k}: {dyn.get(k, '-' + k)}" for k in states] + \
        ["controller:", "  poles: {y: [-1, -2]}"]
    path = tmp_path / "swell.yaml"
    path.write_text("\n".join(lines) + "\n")
    cli = "import sys; from synth.cli import main; sys.exit(main())"
    done = subprocess.run([sys.executable, "-c", cli, "analyze", "--no-robustness", str(path)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 1, done.stderr
    line = lines.index(f"  y: {output}") + 1
    assert done.stderr.startswith(f"{path}:{line}: outputs.y: ") and fragment in done.stderr, done.stderr


def test_zero_dynamics_of_a_minimum_phase_model():
    d = data_of(MODELS / "decouplable.yaml")["zero_dynamics"]
    assert d["coordinates"] == ["x3"] and d["stable"] is True
    assert d["equilibria"][0]["eigenvalues"] == [{"re": pytest.approx(-1.0), "im": 0.0}]


def test_reference_through_the_singular_set_warns():
    text = """
name: rod
states: {th: {min: -3, max: 3}, w: {min: -5, max: 5}}
inputs: {u: {}}
outputs: {y: th}
parameters: {k: 2.0}
dynamics: {th: w, w: -k*sin(th) + cos(th)*u}
controller: {poles: {y: [-2, -3]}}
scenarios:
  swing: {duration: 4.0, sample_time: 0.01, reference: {y: "1.0*t"}, initial_state: {th: 0.0, w: 0.0}}
  small: {duration: 4.0, sample_time: 0.01, reference: {y: "0.5*sin(t)"}, initial_state: {th: 0.0, w: 0.0}}
"""
    warnings = synth.analyze(synth.load_model_text(text, "rod.yaml")).warnings
    assert len(warnings) == 1 and "scenario 'swing'" in warnings[0] and "t = 1.57 s" in warnings[0]


def _full_search_disturbance_degrees(model, monkeypatch):
    """r_d with the structural search replaced by the full Lie-derivative search (the reference)."""
    from synth.symbolic import analysis as analysis_module
    monkeypatch.setattr(analysis_module._Analyzer, "disturbances_beyond",
                        lambda self, top, r, n, seen: self._disturbances_by_lie_derivatives(top, r, n, seen))
    try:
        return [o.disturbance_relative_degrees for o in synth.analyze(model).outputs]
    finally:
        monkeypatch.undo()


@pytest.mark.parametrize("source", ["chain1", "chain2", "chain3", "hidden_disturbance", "mimo", "decouplable",
                                    "valves2", "cylinder"])
def test_structural_disturbance_degrees_equal_the_full_search(source, monkeypatch, tmp_path):
    """Beyond r, r_d comes from layered dependency sets and one Jacobian product per disturbance;
    it must equal the Lie derivatives taken in full (a cancellation falls back to them)."""
    if source.startswith("chain"):
        path = tmp_path / f"{source}.yaml"
        path.write_text(chain_module().chain_yaml(int(source[-1])))
    elif source == "cylinder":
        path = CYLINDER
    else:
        path = MODELS / f"{source}.yaml"
    model = synth.load_model(path)
    fast = [o.disturbance_relative_degrees for o in synth.analyze(model).outputs]
    assert fast == _full_search_disturbance_degrees(model, monkeypatch)
    if source == "chain3":
        assert fast == [(6,), (4,), (2,)]
    if source == "hidden_disturbance":
        assert fast == [(None,)]     # the two structural paths cancel
