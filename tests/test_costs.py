"""Operation counts of the generated C (`emit.c.costs`), checked against counts known by construction:
random expression trees printed as C (hypothesis) with their operations counted on the tree, loops
whose trip counts Python computes, and the headers and manifests of real builds.
"""
from __future__ import annotations

import json
from pathlib import Path

from hypothesis import given, settings, strategies as st

from synth import analyze, derive_law, load_model
from synth.build import build_files
from synth.emit.c.costs import Counts, operation_counts

MODELS = Path(__file__).parent / "models"

_LEAVES = st.sampled_from(["x[0]", "x[1]", "p->a", "p->b_c", "2.0", "1.5e-3", "3", "0.5f", "1e+4", "(-2.0)",
                           "v_t", "p->omega_t"])


@st.composite
def trees(draw, depth=0):
    """(C text, Counts of the tree) of a random expression."""
    if depth > 4 or draw(st.booleans()) and depth > 0:
        return draw(_LEAVES), Counts()
    kind = draw(st.sampled_from(["+", "-", "*", "/", "neg", "sqrt", "sqrtf", "exp", "tanh", "pow", "fabs", "div"]))
    a, ca = draw(trees(depth + 1))
    if kind == "neg":
        return f"(-{a})", ca
    if kind in ("sqrt", "sqrtf"):
        return f"{kind}({a})", ca + Counts(root=1)
    if kind in ("exp", "tanh"):
        return f"{kind}({a})", ca + Counts(transcendental=1)
    if kind == "fabs":
        return f"fabs({a})", ca
    b, cb = draw(trees(depth + 1))
    if kind == "pow":
        return f"pow({a}, {b})", ca + cb + Counts(transcendental=1)
    if kind == "div":            # a helper of the same source: its body's one division at each call
        return f"synth__div({a}, {b})", ca + cb + Counts(div=1)
    op = {"+": Counts(add=1), "-": Counts(add=1), "*": Counts(mul=1), "/": Counts(div=1)}[kind]
    return f"({a} {kind} {b})", ca + cb + op


HELPER = "static double synth__div(double n, double d) { return d != 0.0 ? n / d : 0.0; }\n"


@settings(max_examples=300, deadline=None)
@given(trees(), trees())
def test_counts_of_random_expressions_are_the_trees(first, second):
    (a, ca), (b, cb) = first, second
    source = (HELPER + "int f(const m_params_t *p, const double x[], double u[], double v_t)\n{\n"
              f"    const m_real_t *row = x;\n    double t = {a};\n    u[0] = t;\n    u[1] -= {b};\n    return 0;\n}}\n")
    assert operation_counts(source)["f"] == ca + cb + Counts(add=1)


def test_loops_run_their_trip_counts():
    source = """#define NZ 3
#define NM (2)
static const int rows[] = {0, 2, 2, 5};
static int finite(const double v[], int n) { int i; double s = 0.0; for (i = 0; i < n; ++i) { s += v[i]; } return s == s; }
int f(double a[], const double b[])
{
    int i, j, q;
    for (i = 0; i < NZ * NM; ++i) { a[i] = b[i] * 2.0; }
    for (i = 0; i < NZ; ++i) { for (j = i + 1; j < NZ; ++j) { a[i] = a[i] - b[j]; } }
    for (i = 0; i < NZ; ++i) { for (q = rows[i]; q < rows[i + 1]; ++q) { a[q] = a[q] / b[i]; } }
    for (i = NZ - 1; i >= 0; --i) { a[i] = sqrt(a[i]); }
    return finite(a, NZ * NM);
}
"""
    triangular = sum(1 for i in range(3) for _ in range(i + 1, 3))
    # the mul of the call's argument NZ * NM is in the source (a compiler folds it): 6 + 1
    assert operation_counts(source)["f"] == Counts(add=triangular + 6, mul=6 + 1, div=5, root=3)


def test_an_arm_that_returns_counts_once_and_a_data_bound_is_marked():
    source = """static double expensive(double v) { return exp(v) * v + v; }
int f(double a[], int n)
{
    int i;
    for (i = 0; i < 4; ++i) {
        if (a[i] != a[i]) {
            return (int)expensive(a[i]);
        } else {
            a[i] = a[i] * 0.5;
        }
    }
    for (i = 0; i < n; ++i) { a[i] = a[i] + 1.0; }
    return 0;
}
"""
    counts = operation_counts(source)["f"]
    assert counts == Counts(add=2, mul=5, transcendental=1, bounded=False)


def test_the_header_and_the_manifest_carry_the_counts_of_the_source():
    law = derive_law(analyze(load_model(str(MODELS / "measured_cart.yaml"))))
    for real in ("double", "float"):
        files = build_files(law, real)
        counts = operation_counts(files["measured_cart.c"] + files["measured_cart.h"],
                                  ("measured_cart_params_update", "measured_cart_control", "measured_cart_init",
                                   "measured_cart_step"))
        manifest = json.loads(files["manifest.json"])["costs"]
        assert manifest == {f: c.as_dict() for f, c in counts.items()}
        header = files["measured_cart.h"]
        for function, c in counts.items():
            row = f" *   {function:<40}{c.add:>7}{c.mul:>7}{c.div:>7}{c.root:>7}{c.transcendental:>7}"
            assert row in header, (row, header[:3000])
        assert counts["measured_cart_step"].mul > counts["measured_cart_control"].mul > 0
        # params_update's prefilter squares its matrix exponential as often as the norm asks (at most
        # 16 times, a count the source leaves to data): said, and its body counted once
        assert [f for f, c in counts.items() if not c.bounded] == ["measured_cart_params_update"]
        assert "(a loop bounded by data: its body counted once)" in header


def test_statements_without_braces_count_as_their_braced_form():
    braced = """int f(double a[], const double b[])
{
    int i;
    for (i = 0; i < 3; ++i) { if (b[i] > 0.0) { a[i] = b[i] * 2.0; } else { a[i] = b[i] - 1.0; } }
    if (a[0] != 0) { a[0] = a[0] / 3.0; }
    return 0;
}
"""
    bare = """int f(double a[], const double b[])
{
    int i;
    for (i = 0; i < 3; ++i) if (b[i] > 0.0) a[i] = b[i] * 2.0; else a[i] = b[i] - 1.0;
    if (a[0] != 0) a[0] = a[0] / 3.0;
    return 0;
}
"""
    assert operation_counts(bare)["f"] == operation_counts(braced)["f"] == Counts(add=3, mul=3, div=1)


def test_the_baselines_of_eq19_are_counted_whole():
    """CasADi's generated C (brace-less arms, static helpers) is read as well as ours."""
    import sys
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))
    import baselines
    casadi = operation_counts(baselines.casadi_source("casadi_eq19"), ("casadi_eq19",))["casadi_eq19"]
    assert casadi.mul > 20 and casadi.root >= 1 and casadi.bounded


def test_a_function_with_a_long_signature_is_read_whole():
    params = ", ".join(f"const double a{k}[]" for k in range(40))
    source = f"static double g({params}) {{ return a0[0] * a39[0]; }}\nint f(double y[]) {{ y[0] = g(" + \
        ", ".join("y" for _ in range(40)) + "); return 0; }"
    assert operation_counts(source)["f"] == Counts(mul=1)
