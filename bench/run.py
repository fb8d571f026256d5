"""`make bench`: analysis/law/build times, C instructions per call, Cortex-M4F code size, simulation speed,
the measured-signal firmware in the loop, the step's sensitivity to its readings' last bits, sweeps, processor in the loop, the Eva proof of every law, faults.

Prints figures; asserts nothing.  Each section (SECTIONS) also writes what it printed to
docs/bench/<section>.txt when it completes (`python bench/run.py identify pil` runs those alone):
the Measurements page shows those files and the guides read their figures from them
(docs/_ext/bench_figures.py).  Instruction counts come from valgrind's
callgrind with collection toggled on inside the measured function only
(inclusive of the libm calls it makes), averaged over the same 1000 operating
points for synth's controller and the two baselines of eq. 19.
"""
from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))

import baselines  # noqa: E402
import chain  # noqa: E402

import synth  # noqa: E402
from synth.emit.c.code import emit_c  # noqa: E402

CYLINDER = ROOT / "examples" / "hydraulic_cylinder.yaml"
POINTS = 1000


def timed(fn, repeat=3):
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


CHAIN_SIZES = (1, 2, 4, 8, 16, 32)


def models(tmp: Path) -> list[tuple[str, Path]]:
    """The reference plant and the N-cylinder chains (N = 1 .. 32), as model files."""
    items = [("hydraulic_cylinder", CYLINDER)]
    for n in CHAIN_SIZES:
        path = tmp / f"chain{n}.yaml"
        path.write_text(chain.chain_yaml(n))
        items.append((f"chain N={n}", path))
    return items


ANALYSIS_PROBE = r"""
import sys, time, json
t0 = time.perf_counter()
import synth
t1 = time.perf_counter()
model = synth.load_model(sys.argv[1])
t2 = time.perf_counter()
analysis = synth.analyze(model)
t3 = time.perf_counter()
law = synth.derive_law(analysis)
t4 = time.perf_counter()
synth.build_files(law)
t5 = time.perf_counter()
print(json.dumps([len(model.states), t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4]))
"""


def bench_analysis(tmp: Path) -> None:
    print("== Analysis and law derivation after start-up (fresh process each, SymPy cache cold)")
    items = models(tmp)
    print(f"{'model':<20}{'states':>7}{'import s':>10}{'load s':>8}{'analysis s':>12}{'law s':>8}"
          f"{'analysis+law':>14}{'emit all s':>12}")
    for label, path in items:
        out = subprocess.run([sys.executable, "-c", ANALYSIS_PROBE, str(path)], capture_output=True,
                             text=True, check=True).stdout
        nx, imp, load, ana, law, emit = json.loads(out)
        print(f"{label:<20}{nx:>7}{imp:>10.2f}{load:>8.3f}{ana:>12.3f}{law:>8.3f}{ana + law:>14.3f}{emit:>12.3f}")


def bench_build(tmp: Path) -> None:
    print("\n== Build time and peak memory, whole process (`synth MODEL.yaml`: interpreter start, "
          "analysis, law, all emitters, the compile check; best of 3)")
    print("goals: N=8 within 4x and N=16 within 10x of N=1; peak RSS <= 500 MB at N=16")
    synth_exe = Path(sys.executable).parent / "synth"
    base = None
    print(f"{'model':<20}{'states':>7}{'build s':>9}{'x N=1':>7}{'peak RSS':>10}")
    for label, path in models(tmp):
        t, _ = timed(lambda: subprocess.run([str(synth_exe), str(path), "-o", str(tmp / "out")],
                                            check=True, capture_output=True))
        # the largest resident set of the synth process itself (the compiler runs as its child)
        probe = ("import resource, subprocess, sys; subprocess.run(sys.argv[1:], check=True, capture_output=True);"
                 "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")
        rss = subprocess.run([sys.executable, "-c", probe, str(synth_exe), str(path), "-o", str(tmp / "out")],
                             check=True, capture_output=True, text=True).stdout.strip()
        states = len(synth.load_model(path).states)
        if label == "chain N=1":
            base = t
        ratio = f"{t / base:>7.1f}" if base and label.startswith("chain") else f"{'':>7}"
        print(f"{label:<20}{states:>7}{t:>9.2f}{ratio}{int(rss) / 1024:>7.0f} MB")


def without_ranges(text: str) -> str:
    """The example without its declared parameter ranges (and so without estimating them online)."""
    import re
    for name in ("m_ta", "E_oil", "F_c"):
        text = re.sub(rf"(\n  {name}:\s*\{{value: [0-9.e]+), min: [0-9.e]+, max: [0-9.e]+", r"\1", text)
    return text.replace("  parameters: [E_oil, m_ta, F_c]", "")


def bench_reproducible_build(tmp: Path) -> None:
    """Issue 25: builds and analyses that are a function of the files, and fast on declared plants."""
    import os
    print("\n== Reproducible and fast builds: the design recorded, the shipped poles verified by every build")
    print("goals: cold build and cold `synth analyze` of the reference at most 2x the same model without "
          "its declared ranges (both print the table); the same bytes under other numeric kernels")
    synth_exe = Path(sys.executable).parent / "synth"
    bare = tmp / "ranges_removed" / "hydraulic_cylinder.yaml"
    bare.parent.mkdir(parents=True, exist_ok=True)
    bare.write_text(without_ranges(CYLINDER.read_text()))
    rows = {}
    from synth.sim.sampled_loop import declared_plants
    plants = len(declared_plants(synth.load_model(CYLINDER)))
    for label, path in ((f"the example ({plants} declared plants)", CYLINDER), ("ranges removed (the nominal)", bare)):
        build, _ = timed(lambda: subprocess.run([str(synth_exe), str(path), "-o", str(tmp / "rb")], check=True,
                                                capture_output=True))
        analyze, _ = timed(lambda: subprocess.run([str(synth_exe), "analyze", str(path)], check=True,
                                                  capture_output=True))
        rows[label] = (build, analyze)
    (b1, a1), (b0, a0) = rows.values()
    print(f"{'model':<36}{'build s':>9}{'analyze s':>11}")
    for label, (b, a) in rows.items():
        print(f"{label:<36}{b:>9.2f}{a:>11.2f}")
    print(f"ratio: build {b1 / b0:.2f}x, analyze {a1 / a0:.2f}x (each the best of 3 cold processes)")
    t0 = time.perf_counter()
    subprocess.run([str(synth_exe), "design", str(CYLINDER), "-o", str(tmp / "d.design.yaml")], check=True,
                   capture_output=True)
    same = (tmp / "d.design.yaml").read_text() == (CYLINDER.parent / "hydraulic_cylinder.design.yaml").read_text()
    print(f"synth design {time.perf_counter() - t0:.1f} s; its record here is "
          f"{'byte-identical to the committed one' if same else 'not the committed one (another machine recorded it)'}")
    golden = ROOT / "generated" / "hydraulic_cylinder"
    configs = [("as is", {}), ("NumPy AVX2 kernels, 1 BLAS thread", {"NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL "
                                                                          "AVX512_SPR", "OPENBLAS_NUM_THREADS": "1"}),
               ("NumPy SSE baseline, Sandy Bridge BLAS", {"NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL "
                                                          "AVX512_SPR", "OPENBLAS_CORETYPE": "Sandybridge"})]
    for label, env in configs:
        out = tmp / "repro"
        proc = subprocess.run([str(synth_exe), str(CYLINDER), "-o", str(out)], capture_output=True, text=True,
                              env={**os.environ, **env})
        differ = [p.name for p in sorted(golden.iterdir()) if p.is_file() and
                  (not (out / p.name).exists() or (out / p.name).read_bytes() != p.read_bytes())]
        print(f"  {label:<40} exit {proc.returncode}: "
              f"{'the committed generated/ byte for byte' if not differ else 'DIFFERS: ' + ', '.join(differ)}")


def without_units(text: str) -> str:
    """The example with every `unit:` removed: nothing for the dimensional check to do, pint never loaded."""
    import re
    return re.sub(r",?\s*unit: *(\"[^\"]*\"|[^,}]+)", "", text)


UNITS_PROBE = r"""
import sys, time, json
import synth
t0 = time.perf_counter()
model = synth.load_model(sys.argv[1])
t1 = time.perf_counter()
print(json.dumps([t1 - t0, "pint" in sys.modules, len(model.units.units), len(model.units.inferred)]))
"""


def bench_units(tmp: Path) -> None:
    """Issue 26: what checking the units costs the reference plant's analysis."""
    print("\n== Units: the dimensional check's share of `synth analyze` (goal: analysis up by at most 10 %)")
    synth_exe = Path(sys.executable).parent / "synth"
    bare = tmp / "units_removed" / "hydraulic_cylinder.yaml"
    bare.parent.mkdir(parents=True, exist_ok=True)
    bare.write_text(without_units(CYLINDER.read_text()))
    # the same recorded poles for both (the record names the digest of the model it was made for)
    import yaml
    from synth.model.loader import document_digest
    record = (CYLINDER.parent / "hydraulic_cylinder.design.yaml").read_text()
    digest = document_digest(yaml.safe_load(bare.read_text()))
    bare.with_name("hydraulic_cylinder.design.yaml").write_text(
        re.sub(r'model_digest: "[^"]*"', f'model_digest: "{digest}"', record))
    times = {"the example (units checked)": float("inf"), "every unit removed": float("inf")}
    for _ in range(7):                   # alternately, so that a slow minute of the machine hits both
        for label, path in zip(times, (CYLINDER, bare)):
            t, _ = timed(lambda: subprocess.run([str(synth_exe), "analyze", str(path)], check=True,
                                                capture_output=True), repeat=1)
            times[label] = min(times[label], t)
    loads = {label: [] for label in times}
    for _ in range(7):
        for label, path in zip(times, (CYLINDER, bare)):
            loads[label].append(json.loads(subprocess.run([sys.executable, "-c", UNITS_PROBE, str(path)], check=True,
                                                          capture_output=True, text=True).stdout))
    for label, t in times.items():
        probe = min(loads[label])
        print(f"  {label:<30} synth analyze {t:6.2f} s, of which load_model {probe[0]:.3f} s "
              f"({'pint loaded, ' if probe[1] else 'pint not loaded, '}{probe[2]} quantities with a unit, "
              f"{probe[3]} inferred; best of 7 cold processes each, taken in turn)")
    (checked, bare_t), (load_c, load_b) = times.values(), (min(v)[0] for v in loads.values())
    print(f"  units cost, whole process: {checked - bare_t:+.2f} s = {100 * (checked / bare_t - 1):+.1f} %; "
          f"in load_model (pint, its registry, the check): {load_c - load_b:+.3f} s = "
          f"{100 * (load_c - load_b) / bare_t:+.1f} % of the analysis")


def operating_points(seed: int = 3):
    """States in range, near force balance, both velocity and command signs."""
    rng = np.random.default_rng(seed)
    n = POINTS
    x = np.stack([rng.uniform(0.05, 0.45, n), rng.uniform(-0.1, 0.1, n),
                  rng.uniform(10e5, 70e5, n), rng.uniform(10e5, 70e5, n)], axis=1)
    friction = np.sign(x[:, 1]) * 500.0 + 2000.0 * x[:, 1]
    force = (x[:, 2] - x[:, 3] / 1.6754) * 3.1172e-3 - friction
    dist = np.stack([force + rng.normal(0, 200, n), rng.normal(0, 1e4, n)], axis=1)
    ref = np.stack([x[:, 0] + rng.normal(0, 2e-3, n), x[:, 1] + rng.normal(0, 2e-2, n),
                    rng.normal(0, 2.0, n), rng.normal(0, 100.0, n)], axis=1)
    return x, ref, dist


HARNESS = r"""
#include <stdio.h>
#include <string.h>
#include "hydraulic_cylinder.h"
#include "points.h"

extern double sympy_eq19(const double *p, const double *x, const double *ref, const double *dist);
extern double sympy_eq19_fixed(const double *p, const double *x, const double *ref, const double *dist);
extern int casadi_eq19(const double **arg, double **res, long long *iw, double *w, int mem);

int main(int argc, char **argv)
{
    const char *which = argc > 1 ? argv[1] : "synth";
    double p[18];
    double acc = 0.0;
    int k;
    int status_nonzero = 0;
    const hydraulic_cylinder_params_t *P = &hydraulic_cylinder_params_default;
    const double *pp = (const double *)P;
    for (k = 0; k < 18; ++k) p[k] = pp[k];
    for (k = 0; k < NPOINTS; ++k) {
        double u[1];
        if (strcmp(which, "sympy") == 0) {
            acc += sympy_eq19(p, X[k], REF[k], DIST[k]);
        } else if (strcmp(which, "fixed") == 0) {
            acc += sympy_eq19_fixed(p, X[k], REF[k], DIST[k]);
        } else if (strcmp(which, "casadi") == 0) {
            const double *arg[4];
            double *res[1];
            double w[64];
            arg[0] = X[k]; arg[1] = REF[k]; arg[2] = DIST[k]; arg[3] = p;
            res[0] = u;
            casadi_eq19(arg, res, 0, w, 0);
            acc += u[0];
        } else if (strcmp(which, "step") == 0) {
            static hydraulic_cylinder_state_t s;
            if (k == 0) {
                hydraulic_cylinder_init(&s, P, MEAS[0]);
            }
            status_nonzero += hydraulic_cylinder_step(P, &s, MEAS[k], SREF[k], u) != 0;
            acc += u[0];
        } else {
            status_nonzero += hydraulic_cylinder_control(P, X[k], REF[k], DIST[k], u) != 0;
            acc += u[0];
        }
    }
    printf("%s %g %d\n", which, acc, status_nonzero);
    return 0;
}
"""


def write_cylinder_c(real: str, directory: Path, measured: bool = True) -> None:
    """The cylinder's C; without `measured`, as if the model had no measurements (the law alone)."""
    import dataclasses
    model = synth.load_model(CYLINDER)
    if not measured:
        model = dataclasses.replace(model, measurements=(), estimator=None)
    law = synth.derive_law(synth.analyze(model))
    directory.mkdir(parents=True, exist_ok=True)
    for rel, text in emit_c(law, real).items():   # beside the baselines and objects of the bench
        (directory / rel).write_text(text, encoding="utf-8")


def _table(name: str, rows: np.ndarray) -> str:
    body = ",\n".join("{" + ", ".join(repr(float(v)) for v in row) + "}" for row in rows)
    return f"static const double {name}[{len(rows)}][{rows.shape[1]}] = {{\n{body}\n}};\n"


def bench_instructions(tmp: Path) -> None:
    print("\n== Instructions per call of the controller (valgrind callgrind, inside the function only)")
    if not shutil.which("valgrind"):
        print("valgrind not installed: skipped")
        return
    write_cylinder_c("double", tmp)
    (tmp / "sympy_eq19.c").write_text(baselines.sympy_source("sympy_eq19"))
    (tmp / "sympy_eq19_fixed.c").write_text(baselines.sympy_source("sympy_eq19_fixed", friction_fixed=True))
    (tmp / "casadi_eq19.c").write_text(baselines.casadi_source("casadi_eq19"))
    x, ref, dist = operating_points()
    meas, step_ref = measured_points()
    (tmp / "points.h").write_text(f"#define NPOINTS {POINTS}\n" + _table("X", x) + _table("REF", ref)
                                  + _table("DIST", dist) + _table("MEAS", meas) + _table("SREF", step_ref))
    (tmp / "harness.c").write_text(HARNESS)
    exe = tmp / "harness"
    subprocess.run(["gcc", "-O2", "-std=c99", "-o", str(exe), str(tmp / "harness.c"),
                    str(tmp / "hydraulic_cylinder.c"), str(tmp / "sympy_eq19.c"), str(tmp / "casadi_eq19.c"),
                    str(tmp / "sympy_eq19_fixed.c"),
                    "-lm"], check=True, cwd=tmp, capture_output=True)
    results = {}
    for label, arg, fn in (("synth (branch choice, saturation, guards)", "synth", "hydraulic_cylinder_control"),
                           ("CasADi codegen of eq. 19 (SX, one branch)", "casadi", "casadi_eq19"),
                           ("SymPy cse+ccode of eq. 19 (one branch)", "sympy", "sympy_eq19"),
                           ("  same, friction x2 >= 0 arm only (no branch)", "fixed", "sympy_eq19_fixed"),
                           ("synth _step: EKF update, law, prediction (4x RK4)", "step", "hydraulic_cylinder_step")):
        out = tmp / f"callgrind.{arg}"
        subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
                        f"--toggle-collect={fn}", str(exe), arg], check=True, capture_output=True)
        totals = re.search(r"^(?:totals|summary):\s+(\d+)", out.read_text(), re.M)
        results[arg] = int(totals.group(1)) / POINTS
        print(f"{label:<46}{results[arg]:>8.1f} instructions/call")
    print(f"ratio synth / SymPy-structured baseline: {results['synth'] / results['sympy']:.2f} (goal <= 0.90)")
    print(f"ratio synth / CasADi baseline:           {results['synth'] / results['casadi']:.2f}")
    print(f"ratio synth / branch-free SymPy code:    {results['synth'] / results['fixed']:.2f} "
          "(that code is wrong for x2 < 0 and U < 0)")
    print(f"_step / _control: {results['step'] / results['synth']:.1f} (the step runs on 1000 samples of "
          "bell_measured: encoder, pressures and force with their noise)")


def bench_operation_counts(tmp: Path) -> None:
    """The header's operation counts (`emit.c.costs`) of the reference plant's build, both reals, the
    committed manifest's beside them, and the same count of the baselines of eq. 19."""
    import json
    from synth.emit.c.code import operation_costs
    from synth.emit.c.costs import operation_counts
    print("\n== Operations per call in the generated C (static counts the header and manifest carry)")
    from synth.design.shipped import shipped_law
    law = shipped_law(synth.load_model(CYLINDER)).law     # as `synth examples/hydraulic_cylinder.yaml` builds it
    committed = json.loads((ROOT / "generated" / "hydraulic_cylinder" / "manifest.json").read_text()).get("costs", {})
    print(f"{'function':<44}{'add':>7}{'mul':>7}{'div':>6}{'root':>6}{'transc':>7}")
    for real in ("double", "float"):
        for function, c in operation_costs(law, real).items():
            said = committed.get(function)
            note = "" if real != "double" or said == c.as_dict() else \
                ("  (not in the committed manifest)" if said is None else f"  (committed: {said})")
            print(f"{function + ' ' + real:<44}{c.add:>7}{c.mul:>7}{c.div:>6}{c.root:>6}{c.transcendental:>7}{note}")
    for label, function, source in (("CasADi codegen of eq. 19 (one branch)", "casadi_eq19", baselines.casadi_source("casadi_eq19")),
                                    ("SymPy cse+ccode of eq. 19 (one branch)", "sympy_eq19", baselines.sympy_source("sympy_eq19"))):
        c = operation_counts(source, (function,))[function]
        print(f"{label:<44}{c.add:>7}{c.mul:>7}{c.div:>6}{c.root:>6}{c.transcendental:>7}")


def measured_points():
    """POINTS consecutive samples of bell_measured as the sensors deliver them, and the step's ref[]."""
    from synth.sim.simulate import ScenarioRunner
    runner = ScenarioRunner(synth.load_model(CYLINDER), "bell_measured")
    result = runner.run()
    sensors = runner.sensors
    sensors.start(len(result.t))
    meas = np.array([sensors.measure(k, result.plant_x[k], runner.dgrid[k, 0]) for k in range(POINTS)])
    return meas, result.ref[:POINTS]


def bench_size(tmp: Path) -> None:
    print("\n== Code size, float32 object for Cortex-M4F (arm-none-eabi-gcc -O2)")
    if not shutil.which("arm-none-eabi-gcc"):
        print("arm-none-eabi-gcc not installed: skipped")
        return
    d = tmp / "arm"
    write_cylinder_c("float", d)
    law_only = tmp / "arm_law"
    write_cylinder_c("float", law_only, measured=False)

    def compile_m4(directory: Path, opt: str) -> tuple[Path, list[str]]:
        """The float32 object for the Cortex-M4F (with its stack usage) and its size columns."""
        obj = directory / f"hc{opt}.o"
        subprocess.run(["arm-none-eabi-gcc", "-std=c99", opt, "-mcpu=cortex-m4", "-mfpu=fpv4-sp-d16",
                        "-mfloat-abi=hard", "-mthumb", "-fstack-usage", "-c", str(directory / "hydraulic_cylinder.c"),
                        "-o", str(obj)], check=True, cwd=directory)
        size = subprocess.run(["arm-none-eabi-size", str(obj)], capture_output=True, text=True, check=True)
        return obj, size.stdout.splitlines()[1].split()[:3]
    for opt in ("-O2", "-Os"):
        _, (text, _, _) = compile_m4(law_only, opt)
        print(f"{opt}: the law alone (_control, _params_update): text {text} B")
    for opt in ("-O2", "-Os"):
        obj, (text, data, bss) = compile_m4(d, opt)
        undefined = subprocess.run(["arm-none-eabi-nm", "-u", str(obj)], capture_output=True, text=True).stdout.split()
        print(f"{opt}: with _init and _step (EKF): text {text} B, data {data} B, bss {bss} B; external calls: "
              f"{', '.join(s for s in undefined if s != 'U')}")
        if opt == "-O2":
            usage = {line.split("\t")[0].rsplit(":", 1)[-1]: int(line.split("\t")[1])
                     for line in obj.with_suffix(".su").read_text().splitlines()}
            print(f"     stack: _control {usage.get('hydraulic_cylinder_control')} B, _step "
                  f"{usage.get('hydraulic_cylinder_step')} B (its static callees inlined; it calls _control), _init "
                  f"{usage.get('hydraulic_cylinder_init')} B")
            cycles, counted = m4_cycle_estimate(obj, "hydraulic_cylinder_control")
            print(f"     Cortex-M4F cycle estimate of hydraulic_cylinder_control: {cycles} cycles for its "
                  f"{counted} instructions each run once (both friction arms and both valve branches, so "
                  "an upper bound of one call's own code), plus one expf call")


def bench_pil(tmp: Path) -> None:
    """Issue 18's goals: bell_measured under PIL against the host float32 build (SIL), wall time,
    and the target's own figures beside the host's and the static ones above."""
    from synth.sim import pil
    from synth.sim.simulate import run_scenario
    from synth.design.shipped import shipped_law
    print("\n== Processor in the loop: float32 firmware on qemu-system-arm -M mps2-an386 (Cortex-M4F)")
    lacking = pil.missing_tools()
    if lacking:
        print(f"{', '.join(lacking)} not installed: skipped")
        return
    print("goals: u within 1e-5 of the host float32 run at every sample (or the difference explained), "
          "tracking within 2 % of SIL; 2,500 samples in at most 20 s")
    for path, scenario in (("examples/hydraulic_cylinder.yaml", "bell_measured"),
                           ("tests/models/measured_cart.yaml", "step")):
        model = synth.load_model(path)
        law = shipped_law(model).law
        sil = run_scenario(model, scenario, law, firmware="float")
        started = time.perf_counter()
        target = run_scenario(model, scenario, law, firmware="pil")
        wall = time.perf_counter() - started
        du = np.abs(sil.u - target.u).max(axis=1)
        first = int(np.argmax(du > 0)) if (du > 0).any() else None
        e_sil, e_pil = sil.metrics["max_abs_error"], target.metrics["max_abs_error"]
        rms_sil, rms_pil = sil.metrics["rms_error"], target.metrics["rms_error"]
        name = model.outputs[0].name
        print(f"{model.name} {scenario}: {len(target.t)} samples, {wall:.2f} s wall (build and QEMU start included); "
              f"max|u_PIL - u_SIL| {du.max():.3g}, above 1e-5 in {int((du > 1e-5).sum())} samples, first "
              f"difference at sample {first}; max|e_{name}| PIL {e_pil[name]:.4g} / SIL {e_sil[name]:.4g} "
              f"({100 * abs(e_pil[name] / e_sil[name] - 1):.2f} %), rms {100 * abs(rms_pil[name] / rms_sil[name] - 1):.2f} %"
              f"; status equal in {100 * np.mean(sil.status == target.status):.2f} % of samples")
        fw = target.metrics["firmware"]
        counts = ", ".join(f"_{e} {c['mean']:.0f} (min {c['min']}, max {c['max']})"
                           for e, c in fw["instructions"].items())
        print(f"     target instructions per call: {counts}")
        sz = fw["firmware_object_bytes"]
        print(f"     firmware object: text {sz['text']} B, data {sz['data']} B, bss {sz['bss']} B; stack painted "
              f"{fw['stack_bytes_painted']} B; -fstack-usage {fw['stack_bytes_gcc_static']} B")


#: Cortex-M4 with FPv4-SP, cycles per instruction (ARM DDI 0439B, tables 3-1 and 7-1): most
#: are 1; loads/stores 2; divide and square root 14; multiply-accumulate 3; a taken branch
#: about 3 (counted for every branch); push/pop 1 + registers.
M4_CYCLES = {"vdiv.f32": 14, "vsqrt.f32": 14, "vldr": 2, "vstr": 2, "ldr": 2, "str": 2, "vmla.f32": 3,
             "vmls.f32": 3, "vnmla.f32": 3, "vnmls.f32": 3, "vfma.f32": 3, "vfms.f32": 3, "bl": 4}


def m4_cycle_estimate(obj: Path, function: str) -> tuple[int, int]:
    """Static cycle count of one function of an ARM object: every instruction once, M4 costs."""
    dump = subprocess.run(["arm-none-eabi-objdump", "-d", str(obj)], capture_output=True, text=True,
                          check=True).stdout
    body = dump.split(f"<{function}>:", 1)[1].split("\n\n", 1)[0]
    total = count = 0
    for line in body.splitlines():
        parts = line.split("\t")
        if len(parts) < 3 or parts[2].startswith("."):
            continue
        op = parts[2].strip()
        if op.startswith(("b", "cb")) and op != "bl":
            cost = 3
        elif op.startswith(("push", "pop", "vpush", "vpop")):
            cost = 2 + (parts[3].count(",") if len(parts) > 3 else 0)
        else:   # conditional forms (vdivne.f32, vldreq) cost as their base instruction
            cost = next((v for k, v in M4_CYCLES.items() if op.startswith(k[:4]) and
                         op.endswith(k[4:].split(".")[-1] if "." in k else "")), 1)
        total += cost
        count += 1
    return total, count


def bench_simulation(tmp: Path) -> None:
    print("\n== Closed-loop simulation (generated C controller + compiled plant)")
    try:
        from synth.sim import simulate
    except ImportError:
        print("simulation not available: skipped")
        return
    model = synth.load_model(CYLINDER)
    for scenario in model.scenarios:
        result = simulate.run_scenario(model, scenario.name)
        print(f"{scenario.name:<16}{result.metrics['wall_time_s']:>8.3f} s for {result.metrics['steps']} samples; "
              f"max|e| {result.metrics['max_abs_error']['y'] * 1e3:.3f} mm")
    t_py = python_rk4_loop_time(model, model.scenarios[0].name)
    first = simulate.run_scenario(model, model.scenarios[0].name).metrics["wall_time_s"]
    print(f"plain-Python RK4, 40 substeps/sample, same scenario: {t_py:.2f} s "
          f"-> speed-up {t_py / first:.0f}x (goal >= 30x)")


def python_rk4_loop_time(model, scenario_name: str, substeps: int = 40) -> float:
    """Wall time of the same closed loop with a plain-Python RK4 plant (the comparison baseline)."""
    import math

    import sympy
    from synth.sim import simulate
    scenario = {s.name: s for s in model.scenarios}[scenario_name]
    law = synth.derive_law(synth.analyze(model))
    compiled = simulate.compiled_loop(law)
    expand = {}
    for d in model.definitions:
        expand[d.sym] = d.expr.xreplace(expand)
    exprs = [f.xreplace(expand).xreplace(model.parameter_values) for f in model.dynamics]
    args = [s.sym for s in model.states] + [u.sym for u in model.inputs] + [d.sym for d in model.disturbances]
    rhs = sympy.lambdify(args, exprs, modules=[{"sign": lambda v: math.copysign(1.0, v) if v else 0.0}, "math"])
    n = int(round(scenario.duration / scenario.sample_time))
    times = np.arange(n) * scenario.sample_time
    ref, dist = simulate._signals(scenario, law, times)
    dfun = sympy.lambdify(simulate.T_SYM, scenario.disturbance.get(model.disturbances[0].name, 0), "math")
    params = np.array([p.value for p in model.parameters] + [g.value for g in law.gains])
    x = np.array([scenario.initial_state[s.name] for s in model.states], dtype=float)
    u = np.zeros(len(model.inputs))
    h = scenario.sample_time / substeps
    start = time.perf_counter()
    for k in range(n):
        compiled.control(params.ctypes.data, x.ctypes.data, ref[k].ctypes.data, dist[k].ctypes.data, u.ctypes.data)
        xs, uk = list(x), float(u[0])
        t = times[k]
        for _ in range(substeps):
            d0, dm, d1 = dfun(t), dfun(t + h / 2), dfun(t + h)
            k1 = rhs(*xs, uk, d0)
            k2 = rhs(*[a + h / 2 * b for a, b in zip(xs, k1)], uk, dm)
            k3 = rhs(*[a + h / 2 * b for a, b in zip(xs, k2)], uk, dm)
            k4 = rhs(*[a + h * b for a, b in zip(xs, k3)], uk, d1)
            xs = [a + h / 6 * (b + 2 * c + 2 * d + e) for a, b, c, d, e in zip(xs, k1, k2, k3, k4)]
            t += h
        x[:] = xs
    return time.perf_counter() - start


#: the friction of the controller model, smoothed (the plant keeps the paper's discontinuous one)
SMOOTH_FRICTION = 'f_vi*x2 + (F_c + F_s*exp(-Abs(x2)/c_s))*tanh(2*x2/c_s)'   # eps = c_s/2 = 5 mm/s
EXACT_FRICTION = '''"Piecewise((f_vi*x2 + F_c + F_s*exp(-x2/c_s), x2 >= 0),
                  (f_vi*x2 - F_c - F_s*exp(x2/c_s), x2 < 0))"'''


def bench_estimation(tmp: Path) -> None:
    import dataclasses
    print("\n== Firmware on what is measured (<name>_step: EKF, law, overlap compensation) in the loop")
    print("goals: bell_measured max|e| <= 1.5 mm, rms <= 0.2 mm, no saturation; bell_no_force_sensor "
          "max|e| <= 3 mm (each controller with the poles synth's build ships for it)")
    from synth.design.search import robust_design
    from synth.design.shipped import shipped_law
    from synth.sim.simulate import ScenarioRunner
    plant = synth.load_model(CYLINDER)
    text = CYLINDER.read_text()
    assert EXACT_FRICTION in text
    smooth = synth.load_model_text(text.replace(EXACT_FRICTION, f'"{SMOOTH_FRICTION}"'), "smooth.yaml")
    print(f"{'controller model':<34}{'scenario':<22}{'max|e| mm':>10}{'6 seeds':>14}{'rms mm':>8}{'sat %':>7}"
          f"  estimation rms (x2 mm/s, F_d N, dF_d/dt N/s)")
    smooth_law = synth.derive_law(synth.analyze(smooth))   # no design file beside it: designed here
    smooth_law = robust_design(smooth_law).law(smooth_law)
    for label, model, law in (("paper's friction (the example)", plant, shipped_law(plant).law),
                              ("friction smoothed, eps 5 mm/s", smooth, smooth_law)):
        for scenario in ("bell", "bell_measured", "damped_measured", "bell_no_force_sensor"):
            m = ScenarioRunner(model, scenario, law, plant=plant).run().metrics
            est = m.get("estimation") or {}
            detail = (f"  {est['x2']['rms'] * 1e3:.2f}, {est['F_d_0']['rms']:.0f}, {est['F_d_1']['rms']:.0f}"
                      if est else "  (full state, exact dF_d/dt)")
            spread = ""
            if est:   # the same scenario with other noise seeds
                errors = [m["max_abs_error"]["y"]]
                for seed in range(1, 6):
                    sc = dataclasses.replace({s.name: s for s in model.scenarios}[scenario], seed=seed)
                    other = dataclasses.replace(model, scenarios=tuple(sc if s.name == scenario else s
                                                                       for s in model.scenarios))
                    errors.append(ScenarioRunner(other, scenario, law, plant=plant).run().metrics["max_abs_error"]["y"])
                spread = f"{min(errors) * 1e3:.2f}-{max(errors) * 1e3:.2f}"
            print(f"{label:<34}{scenario:<22}{m['max_abs_error']['y'] * 1e3:>10.3f}{spread:>14}"
                  f"{m['rms_error']['y'] * 1e3:>8.3f}{m['saturated_fraction'] * 100:>7.1f}{detail}")


CORNERS = [(e, m, f) for e in (0.8e9, 1.6e9) for m in (80.0, 120.0) for f in (200.0, 450.0)]
#: the testbed: a 2 ms valve lag, a 5 % overlap the step compensates, a pressure floor, end stops
TESTBED_PLANT = """    plant:
      actuators: {U: {lag: 0.002, overlap: 0.05}}
      limits:
        x1: {min: 0.0, max: 0.5, stop: x2}
        x3: {min: 0.0}
        x4: {min: 0.0}
"""


def cylinder_variant(estimate: bool = True, testbed: bool = False):
    """The example, without its parameter estimation, or with a `bell_testbed` scenario (bell_measured on
    the testbed plant) and the valve's overlap declared, so that <name>_step compensates it."""
    text = CYLINDER.read_text()
    if not estimate:
        text = text.replace("  parameters: [E_oil, m_ta, F_c]", "")
    if testbed:
        valve = "reserve), min: -1.0, max: 1.0,"      # the input U's line (x2 has the same range)
        assert text.count(valve) == 1
        text = text.replace(valve, valve + " overlap: 0.05, overlap_band: 0.005,")
        block = text[text.index("  bell_measured:"):text.index("  damped_measured:")]
        text = text.replace(block, block + block.replace("bell_measured:", "bell_testbed:") + TESTBED_PLANT)
    return synth.load_model_text(text, str(CYLINDER))


#: `_step` poles measured for their sensitivity beside the shipped ones (docs/guides/design.md): the
#: 80-degree set the search finds with that angle in its start grid, and a schedule's soft corner
FRAGILITY_POLES = (("80-degree set (not shipped)", (-57.7, complex(-46.5, 282), complex(-46.5, -282))),
                   ("soft corner -68, -39+-265j", (-68.0, complex(-39, 265), complex(-39, -265))))


def bench_fragility(tmp: Path) -> None:
    """How far `_step`'s state moves when its readings are rounded to float32 (a relative 6e-8), and
    how far the float32 build moves, over the replayed bell run of the firmware tests."""
    print("\n== Sensitivity of _step to its readings' last bits (replayed bell readings, 1000 samples)")
    print("max over the run of |state - state of the double step on the exact readings| / the state's scale")
    sys.path.insert(0, str(ROOT / "tests"))
    from estimator_helpers import CStep
    from test_estimator import _replay
    from synth.design.poles import gain_fields
    from synth.design.shipped import shipped_law
    from synth.symbolic.interface import Interface
    from synth.symbolic.law import step_gain_symbol
    law = shipped_law(synth.load_model(CYLINDER)).law
    meas, ref = _replay("bell", 1000)
    rounded = meas.astype(np.float32).astype(np.float64), ref.astype(np.float32).astype(np.float64)
    iface = Interface.of(law)
    names = [f.field for f in iface.params]
    print(f"{'_step poles':<34}{'double, rounded readings':>26}{'float32 build':>15}")
    for label, poles in (("as shipped", None),) + FRAGILITY_POLES:
        values = {f.field: f.value for f in iface.params}
        if poles is not None:
            values.update(gain_fields({"y": poles}, step_gain_symbol))
        steps = [CStep(law, tmp / f"fragility_{k}", real) for k, real in enumerate(("double", "double", "float"))]
        for c in steps:
            c.set_params([values[n] for n in names])
        feeds = [(meas, ref), rounded, (meas, ref)]
        for c, (m, _) in zip(steps, feeds):
            c.init(m[0])
        scale = np.array(steps[0].design.z_scale)
        n = len(steps[0].design.z) - len(steps[0].design.parameters_estimated)
        gaps = [0.0, 0.0]
        for k in range(len(meas)):
            for c, (m, r) in zip(steps, feeds):
                c.step(m[k], r[k])
            base = steps[0].member("z")
            for j, c in enumerate(steps[1:]):
                gaps[j] = max(gaps[j], float(np.max(np.abs(c.member("z") - base)[:n] / scale[:n])))
        print(f"{label:<34}{gaps[0]:>26.2g}{gaps[1]:>15.2g}")


def bench_robustness(tmp: Path) -> None:
    """Issue 16: the sampled loop as it runs, the robust design, parameters estimated online."""
    from synth.sim.sampled_loop import robustness
    from synth.design.poles import with_poles
    from synth.design.search import robust_design
    from synth.design.shipped import shipped_law
    from synth.sim.simulate import ScenarioRunner
    from synth.sweeps.runs import Vary, sweep
    print("\n== Robust on the real plant: the sampled loop as it runs, robust poles, parameters estimated online")
    print("goals: bell_measured max|e| <= 1.0 mm nominal, <= 2.0 mm on every corner of E_oil 0.8-1.6 GPa x "
          "m_ta 80-120 kg x F_c 200-450 N and on the testbed plant, no run > 5 % saturated; 1000-run Monte Carlo "
          "p99 <= 2.0 mm; E_oil within 5 % after 3 s")
    model = synth.load_model(CYLINDER)
    given = synth.derive_law(synth.analyze(model))
    t0 = time.perf_counter()
    r = robustness(given)
    t_analysis = time.perf_counter() - t0
    worst = max(r.cases, key=lambda c: c.worst)
    print(f"the example's poles (-300, -50+-50j), {len(r.scenarios)} scenarios x {len(r.cases)} plants + margins "
          f"in {t_analysis:.1f} s: nominal rho bell {r.cases[0].radius['bell']:.3f}, bell_measured "
          f"{r.cases[0].radius['bell_measured']:.3f}; worst {worst.label}: {worst.worst:.3f}; unstable on "
          f"{sum(not c.stable for c in r.cases)} of {len(r.cases)} plants")
    for mg in r.margins:
        print(f"  margin {mg.parameter}: stable for {mg.text()} (declared {mg.declared[0]:.4g} .. {mg.declared[1]:.4g}"
              f"{'' if mg.covered else ', NOT covered'})")
    t0 = time.perf_counter()
    design = robust_design(given)
    print(f"synth design's search in {time.perf_counter() - t0:.1f} s ({design.evaluations} objective evaluations): "
          f"{design.text()}")
    shipped = shipped_law(model)
    law = shipped.law
    _design_regression(design, shipped.record)
    print(f"the build ships the {shipped.text()}"
          + ("" if shipped.record is None or dict(shipped.record.poles) == dict(design.poles) else
             f"; the search here found {design.poles} (the recorded design comes from the machine that ran it)"))
    before_model = cylinder_variant(estimate=False)
    cases = (("example's poles, no estimation (before)", before_model, synth.derive_law(synth.analyze(before_model)),
              cylinder_variant(estimate=False, testbed=True), None),
             ("as synth builds it from the example", model, law, cylinder_variant(testbed=True),
              {o.name: p for o, p in zip(law.analysis.outputs, law.analysis.gains.poles)}))
    print(f"{'controller':<42}{'nominal':>9}{'corners max':>12}{'testbed':>9}{'sat % max':>10}  the 8 corners (mm)")
    for label, m_, law_, bed, poles in cases:
        runner = ScenarioRunner(m_, "bell_measured", law_)
        nominal = runner.run().metrics
        corner = [runner.run(plant={"E_oil": e, "m_ta": mt, "F_c": f}).metrics for e, mt, f in CORNERS]
        bed_law = synth.derive_law(synth.analyze(bed))
        tb = ScenarioRunner(bed, "bell_testbed", with_poles(bed_law, poles) if poles else bed_law).run().metrics
        sat = max([nominal["saturated_fraction"], tb["saturated_fraction"]] + [c["saturated_fraction"] for c in corner])
        print(f"{label:<42}{nominal['max_abs_error']['y'] * 1e3:>9.3f}"
              f"{max(c['max_abs_error']['y'] for c in corner) * 1e3:>12.3f}{tb['max_abs_error']['y'] * 1e3:>9.3f}"
              f"{sat * 100:>10.2f}  " + " ".join(f"{c['max_abs_error']['y'] * 1e3:.2f}" for c in corner))
        if poles:
            est = [c["parameter_estimation"]["E_oil"] for c in corner]
            print(f"  E_oil estimate on the corners: within 5 % of the plant's from "
                  f"{max(e['within_5_percent_from_s'] or 99.0 for e in est):.3f} s on; worst error after 3 s "
                  f"{max(e['max_relative_error_after_3s'] for e in est) * 100:.2f} %")
    varies = [Vary("E_oil", 0.8e9, 1.6e9), Vary("m_ta", 80.0, 120.0), Vary("F_c", 200.0, 450.0)]
    t0 = time.perf_counter()
    table, summary = sweep(CYLINDER, "bell_measured", varies, samples=1000, seed=1, workers=2)
    q = summary["max_abs_error_y"]
    e_oil = summary.get("E_oil_estimate", {})
    print(f"Monte Carlo, 1000 runs of bell_measured over the three ranges ({time.perf_counter() - t0:.0f} s): max|e| "
          f"p50 {q['p50'] * 1e3:.3f}, p90 {q['p90'] * 1e3:.3f}, p99 {q['p99'] * 1e3:.3f}, max {q['max'] * 1e3:.3f} mm; "
          f"runs saturated {summary['saturated_runs_fraction'] * 100:.1f} % (at most "
          f"{table['saturated_fraction'].max() * 100:.2f} % of the samples); E_oil within 5 % after 3 s in "
          f"{e_oil.get('within_5_percent_after_3s', float('nan')) * 100:.1f} % of the runs (worst "
          f"{e_oil.get('max_error_after_3s', float('nan')) * 100:.2f} %)")


def bench_sweep(tmp: Path) -> None:
    print("\n== Sweep on Dask (Monte Carlo of bell over m_ta and E_oil; cluster start-up included)")
    print("goals: per-run cost <= 1.5x the loop, >= 30 runs/s/core; 2 workers >= 1.7x one")
    from synth.sim.simulate import ScenarioRunner
    from synth.sweeps.runs import Vary, sweep
    runner = ScenarioRunner(synth.load_model(CYLINDER), "bell")
    runner.run()
    t0 = time.perf_counter()
    loops = [runner.run(plant={"m_ta": 95.0 + k}).metrics["wall_time_s"] for k in range(20)]
    per_run = (time.perf_counter() - t0) / 20
    print(f"one run {per_run * 1e3:.1f} ms, of it the loop {np.mean(loops) * 1e3:.1f} ms "
          f"(ratio {per_run / np.mean(loops):.2f})")
    varies = [Vary("m_ta", 90.0, 110.0), Vary("E_oil", 0.8e9, 1.4e9)]
    rates = {}
    for workers in (1, 2):
        t0 = time.perf_counter()
        sweep(CYLINDER, "bell", varies, samples=1000, seed=1, workers=workers)
        rates[workers] = 1000 / (time.perf_counter() - t0)
        print(f"{workers} worker(s): {rates[workers]:.1f} runs/s")
    print(f"speed-up of 2 workers: {rates[2] / rates[1]:.2f}; a 10,000-run Monte Carlo: "
          f"about {10000 / rates[2]:.0f} s with 2 workers")


_HARNESSES: dict = {}


def _fault_chunk(case: str, real: str, directory: str, first: int, count: int):
    """Sequences first .. first+count-1 of one build (a worker process builds its own harness, once)."""
    import os
    sys.path.insert(0, str(ROOT / "tests"))
    from test_fault_injection import _harness
    if (case, real) not in _HARNESSES:
        _HARNESSES[(case, real)] = _harness(case, real, Path(f"{directory}_{os.getpid()}"))
    h = _HARNESSES[(case, real)]
    start = time.perf_counter()
    table = h.run(count, seed=FAULT_SEED, first=first).table
    return table, time.perf_counter() - start, h.tol_est, h.tol_track, h.period


FAULT_SEED = 2026
#: sequences per task of the fault benchmark (the unit of its progress)
FAULT_CHUNK = 2000
FAULT_BUILDS = (("cylinder", "double"), ("cylinder", "float"), ("cylinder_close", "double"), ("cart", "double"),
                ("cart", "float"))


def bench_faults(tmp: Path) -> None:
    """Issue 17's goals: random fault sequences per build, the contract after every call, recovery."""
    import os
    from concurrent.futures import ProcessPoolExecutor
    sys.path.insert(0, str(ROOT / "tests"))
    from fault_injection import EVENTS, FaultResults
    count = int(os.environ.get("SYNTH_FAULT_SEQUENCES", "100000"))
    workers = max(1, min(os.cpu_count() or 1, 8))
    print(f"\n== Firmware that survives its sensors: {count} random fault sequences per build "
          f"(SYNTH_FAULT_SEQUENCES), seed {FAULT_SEED}, {workers} processes")
    print("goals: 0 contract violations, 0 lock-ups (the estimate back within the model's tracking accuracy "
          "within 1 s after every burst); every sensor out for up to 2 s while moving: back within 1 s")
    from concurrent.futures import as_completed
    from synth.progress import Progress
    for case, real in FAULT_BUILDS:
        pieces = max(workers, count // FAULT_CHUNK)
        chunks = [(k * count // pieces, (k + 1) * count // pieces) for k in range(pieces)]
        with ProcessPoolExecutor(workers) as pool, \
                Progress(f"fault sequences, {case} {real}", unit="sequences") as progress:
            progress.expect(count)
            futures = {pool.submit(_fault_chunk, case, real, str(tmp / f"faults_{case}_{real}"), a, b - a): k
                       for k, (a, b) in enumerate(chunks)}
            parts = [None] * len(chunks)
            for future in as_completed(futures):
                parts[futures[future]] = future.result()
                a, b = chunks[futures[future]]
                progress.advance(b - a)
        table = np.vstack([p[0] for p in parts])
        cpu = sum(p[1] for p in parts)
        _, _, tol_est, tol_track, period = parts[0]
        summary = FaultResults(table, period).per_event()
        total = {k: sum(v[k] for v in summary.values()) for k in ("violations", "lockups", "mismatches",
                                                                   "tracking_slow")}
        print(f"{case} ({'filters' if case == 'cart' else 'EKF'}{', U closed after 100 ms without the encoder' if case == 'cylinder_close' else ''}), {real}: {len(table)} sequences, "
              f"{cpu / len(table) * 1e3:.1f} ms CPU each; tolerance: estimate {tol_est * 1e3:.2f} mm, tracking "
              f"{tol_track * 1e3:.2f} mm; violations {total['violations']}, lock-ups {total['lockups']}, twin "
              f"mismatches {total['mismatches']}, tracking slower than 1 s {total['tracking_slow']}")
        late = sum(v["late_over"] for v in summary.values())
        print(f"  bursts after which the loop is more than 5 mm off 1 s after clean readings: {late} "
              f"({100 * late / len(table):.2f} %; goal 0)")
        print(f"  {'event':<12}{'sequences':>10}{'viol.':>7}{'lock-ups':>9}{'estimate p99/max s':>20}"
              f"{'tracking >1 s':>14}{'tracking p99/max s':>20}{'late >5 mm':>11}{'sensor back p99/max s':>23}"
              f"{'never':>6}")
        for event in EVENTS:
            row = summary.get(event)
            if row is None:
                continue
            print(f"  {event:<12}{row['sequences']:>10}{row['violations']:>7}{row['lockups']:>9}"
                  f"{row['estimate_p99_s']:>11.2f}/{row['estimate_max_s']:<8.2f}{row['tracking_slow']:>14}"
                  f"{row['tracking_p99_s']:>11.2f}/{row['tracking_max_s']:<8.2f}{row['late_over']:>11}"
                  f"{row['back_p99_s']:>14.2f}/{row['back_max_s']:<8.2f}{row['never_back']:>6}")
        out = table[table[:, 0] == EVENTS.index("all_out")]
        long = out[out[:, 1] * period >= 1.0]
        if len(long):
            print(f"  every sensor out for 1-2 s ({len(long)} sequences): estimate back within "
                  f"{(long[:, 4] * period).max():.2f} s at most, tracking within {(long[:, 8] * period).max():.2f} s")


def bench_proof(tmp: Path) -> None:
    """Frama-C's Eva on every model with a law, double and float32: alarms, contracts, seconds."""
    print("\n== Proof of the generated C (Frama-C Eva; synth MODEL.yaml --prove)")
    from synth.build import build_files
    from synth.proof import STEP_ENTRY, frama_c, prove, proven
    if frama_c() is None:
        print("frama-c not installed: skipped")
        return
    sys.path.insert(0, str(ROOT / "tests"))
    from helpers import LAW_MODELS
    print(f"{'model':<34}{'real':<8}{'law: alarms':>12}{'contracts':>11}{'step alarms':>13}{'seconds':>9}")
    totals = {"double": 0.0, "float": 0.0}
    failing = []
    for path in LAW_MODELS:
        law = synth.derive_law(synth.analyze(synth.load_model(path)))
        for real in ("double", "float"):
            start = time.perf_counter()
            proof = prove(build_files(law, real), law, real)
            seconds = time.perf_counter() - start
            totals[real] += seconds
            runs = [e for e in proof["entries"] if e["entry"] != STEP_ENTRY]
            step = [e for e in proof["entries"] if e["entry"] == STEP_ENTRY]
            contracts = [s for e in runs for f in e["ensures"].values() for s in f.values()]
            if not all(proven(e) for e in runs):
                failing.append(f"{Path(path).name} {real}")
            print(f"{Path(path).stem:<34}{real:<8}{sum(len(e['alarms']) for e in runs):>12}"
                  f"{contracts.count('valid'):>5} of {len(contracts):<3}"
                  f"{len(step[0]['alarms']) if step else '-':>13}{seconds:>9.1f}")
    print(f"total seconds: double {totals['double']:.1f}, float32 {totals['float']:.1f}; "
          f"not proven: {', '.join(failing) or 'none'}")


FIELD = ROOT / "tests" / "models" / "field"


def bench_field(tmp: Path) -> None:
    """`synth design` on the plants of the field we keep (tests/models/field), each from its model file
    as its user wrote it, and every scenario on the nominal plant with the recorded design."""
    from synth.design.shipped import shipped_law
    from synth.sim.simulate import run_scenario
    print("\n== Plants of the field: `synth design` from the model file, then every scenario on the nominal plant")
    print("goals: design <= 180 s each; pneumatic every scenario <= 2 mm, rotary <= 20 mrad, maglev exit 0")
    for name in ("pneumatic_cylinder", "rotary_actuator", "maglev"):
        model = FIELD / f"{name}.yaml"
        out = tmp / f"{name}.design.yaml"
        start = time.perf_counter()
        run = subprocess.run([sys.executable, "-m", "synth", "design", str(model), "-o", str(out)],
                             capture_output=True, text=True)
        seconds = time.perf_counter() - start
        same = out.is_file() and _record_body(out) == _record_body(FIELD / f"{name}.design.yaml")
        print(f"{name:<20} design exit {run.returncode} in {seconds:.0f} s; record "
              f"{'the committed one' if same else 'differs from the committed one'}")
        if run.returncode != 0:
            print("   " + run.stderr.strip().splitlines()[-1][:300])
        m = synth.load_model(str(model))
        law = shipped_law(m).law
        errors = []
        for scenario in m.scenarios:
            metrics = run_scenario(m, scenario.name, law=law).metrics
            errors.append(f"{scenario.name} {metrics['max_abs_error']['y'] * 1e3:.3g}")
        print(f"{'':<20} nominal max|e| (x1000, the output's unit): " + ", ".join(errors))


def _design_regression(design, record) -> None:
    """The search's own simulated worst case (one set for every scenario) beside the recorded design's:
    a search that lands worse than the record it shipped is a regression of `synth design` (it was,
    from 1f3517f to the start's sweep: 1.36 against 0.863)."""
    found = design.costs.get("joint")
    recorded = (record.search or {}).get("simulated_cost_after") if record is not None else None
    if found is None or recorded is None:
        print("design regression check: no joint cost to compare (the record or the search has none)")
        return
    verdict = "ok" if found[1] <= 1.05 * recorded else "REGRESSION (the search lands more than 5 % worse)"
    print(f"design regression check: the search's simulated worst case {found[1]:.3f} against the record's "
          f"{recorded:.3f} ({verdict})")


def _record_body(path: Path) -> str:
    """A design record without its comment lines and timing (what a re-run must reproduce)."""
    return "\n".join(ln for ln in path.read_text().splitlines()
                     if not ln.startswith("#") and not ln.startswith("search:") and "seconds" not in ln)


def bench_lag_estimation(tmp: Path) -> None:
    """The cylinder's online parameter estimates behind a 5 ms spool, with and without the lag in the
    EKF's model (estimator.lags)."""
    import dataclasses
    from synth.design.shipped import shipped_law
    from synth.model.model import Actuator
    from synth.sim.simulate import run_scenario
    print("\n== Parameter estimates behind a 5 ms spool (bell_measured on a plant with U lag 5 ms)")
    print("goal: E_oil and m_ta within 5 % at the end with the lag modelled (estimator.lags: {U: 5 ms})")
    sys.path.insert(0, str(ROOT / "tests"))
    from helpers import shipped_cylinder_text
    text = shipped_cylinder_text()
    for label, lags in (("EKF without the lag", ""), ("EKF with lags: {U: 5 ms}", "\n  lags: {U: 5 ms}")):
        m = synth.load_model_text(text.replace("  parameters: [E_oil, m_ta, F_c]",
                                               "  parameters: [E_oil, m_ta, F_c]" + lags, 1), "cylinder.yaml")
        sc = {s.name: s for s in m.scenarios}["bell_measured"]
        lagged = dataclasses.replace(sc, plant=dataclasses.replace(sc.plant, actuators=(Actuator("U", lag=0.005),)))
        m = dataclasses.replace(m, scenarios=tuple(lagged if s.name == sc.name else s for s in m.scenarios))
        metrics = run_scenario(m, "bell_measured", law=shipped_law(m, stale="given").law).metrics
        est = metrics["parameter_estimation"]
        print(f"{label:<28} max|e| {metrics['max_abs_error']['y'] * 1e3:.2f} mm; "
              + ", ".join(f"{n} {100 * e['relative_error_final']:.1f} % (after 3 s at most "
                          f"{100 * e['max_relative_error_after_3s']:.1f} %)" for n, e in est.items()))


def bench_identify(tmp: Path) -> None:
    """`synth identify` on the cylinder: bell_measured simulated on a plant with other parameters,
    identified back from the example's values (the issue's round trip), and the time of a record of
    25,000 samples with four parameters."""
    import dataclasses
    from synth.design.shipped import shipped_law
    from synth.identification.fit import identify
    from synth.sim.simulate import run_scenario, write_result
    print("\n== Identification: the cylinder's bell_measured on another plant, identified back (multiple shooting)")
    print("goals: each within 5 % (F_s 15 %), the truth inside the 95 % interval for >= 4 of 5, <= 60 s; "
          "25,000 samples and four parameters <= 60 s")
    m = synth.load_model(CYLINDER)
    law = shipped_law(m).law
    truth = {"E_oil": 1.37e9, "m_ta": 112.0, "F_c": 380.0, "F_s": 95.0, "f_vi": 2600.0}
    for duration, names in ((10.0, list(truth)), (100.0, ["E_oil", "m_ta", "F_c", "f_vi"])):
        sc = {s.name: s for s in m.scenarios}["bell_measured"]
        sc = dataclasses.replace(sc, duration=duration, plant=dataclasses.replace(sc.plant, parameters=dict(truth)))
        plant = dataclasses.replace(m, scenarios=tuple(sc if s.name == sc.name else s for s in m.scenarios))
        csv = write_result(run_scenario(plant, "bell_measured", law=law), tmp / f"id{int(duration)}")[0]
        result = identify(m, [csv], names)
        inside = sum(e.interval[0] <= truth[e.name] <= e.interval[1] for e in result.estimates)
        print(f"{len(result.records[0].t)} samples, {len(names)} parameters: {result.seconds:.1f} s, "
              f"{result.method['iterations']} iterations; truth inside the interval for {inside} of {len(names)}")
        for e in result.estimates:
            print(f"   {e.name:<6} {e.value:.6g} (std {e.std:.3g}, from {e.initial:g}): "
                  f"{100 * (e.value / truth[e.name] - 1):+.2f} % of the truth")


def bench_identify_real(tmp: Path) -> None:
    """Issue 37's goal on a real record: the EMPS benchmark's positioning axis (tests/records/emps/),
    from guesses 40-60 % off, against the published IDIM-LS values."""
    from synth.identification.fit import identify
    print("\n== Identification: a real record (EMPS benchmark, closed loop, 4,968 samples of 5 ms)")
    print("goals: M within 3 %, F_v 5 %, F_c 10 % of the published values from guesses 40-60 % off; "
          "a validation fit on the second record; <= 120 s")
    folder = ROOT / "tests" / "records" / "emps"
    published = {"M": 95.1089, "F_v": 203.5034, "F_c": 20.3935, "OF": -3.1648}
    for method in ("shooting", "inverse-dynamics"):
        result = identify(synth.load_model(str(folder / "emps.yaml")), [folder / "estimation.csv"], list(published),
                          validate=[folder / "validation.csv"], method=method)
        extra = (f", cutoff {result.method['cutoff_hz']:g} Hz, {result.method['rows']} rows"
                 if "cutoff_hz" in result.method else "")
        print(f"{method}: {result.seconds:.1f} s, {result.method['iterations']} iterations{extra}")
        for e in result.estimates:
            inside = "inside" if e.interval[0] <= published[e.name] <= e.interval[1] else "outside"
            print(f"   {e.name:<4} {e.value:.6g} (std {e.std:.3g}, 95 % [{e.interval[0]:.6g}, {e.interval[1]:.6g}], "
                  f"from {e.initial:g}): {100 * (e.value / published[e.name] - 1):+.2f} % of the published "
                  f"{published[e.name]:g} ({inside})")
        for path, val in result.validation.items():
            fits = ", ".join(f"{n} {v['fit_percent']:.3f} % (rms {v['rms']:.3g})" for n, v in val["sensors"].items())
            print(f"   validation {Path(path).name} ({val['kind'].split(' (')[0]}): {fits}")
        for w in result.warnings:
            print(f"   warning: {w}")


def bench_identify_coverage(tmp: Path) -> None:
    """Issue 37's coverage: random oscillators with a random bounded nonlinearity
    (tests/identification_plants.py), simulated by NumPy, identified back from guesses 20-45 % off;
    how often the truth is inside the reported 95 % interval (measured, not assumed), by multiple
    shooting and by the inverse model (`inverse.fit`, the same records)."""
    import math
    from hypothesis import given
    sys.path.insert(0, str(ROOT / "tests"))
    import identification_plants
    from helpers import fuzz_settings
    from synth.errors import SynthError
    from synth.identification.fit import identify
    print("\n== Identification: random plants, the truth inside the 95 % interval (goal: about 95 %)")
    from synth.identification import inverse
    from synth.identification.data import read_record
    found = {"skipped": 0, "refused": 0, "inside": 0, "determined": 0, "undetermined": 0, "seconds": 0.0}
    by_inverse = {"refused": 0, "inside": 0, "estimates": 0}
    worst, worst_inverse = [], []

    @fuzz_settings(60)
    @given(identification_plants.cases)
    def one(spec):
        folder = Path(tempfile.mkdtemp(dir=tmp))
        made = identification_plants.case(spec, folder)
        if made is None:
            found["skipped"] += 1
            return
        model_path, record, truth = made
        try:
            result = identify(synth.load_model(str(model_path)), [record], list(truth))
        except SynthError:
            found["refused"] += 1
            return
        found["seconds"] += result.seconds
        for e in result.estimates:
            if math.isinf(e.std):
                found["undetermined"] += 1
                continue
            found["determined"] += 1
            found["inside"] += e.interval[0] <= truth[e.name] <= e.interval[1]
            worst.append((abs(e.value - truth[e.name]) / e.std, e.name, spec[0]))
        model = synth.load_model(str(model_path))
        try:
            fit = inverse.fit(model, [read_record(model, record)], list(truth))
        except SynthError:
            by_inverse["refused"] += 1
            return
        for name, value, std in zip(truth, fit.theta, np.sqrt(np.diag(fit.covariance))):
            by_inverse["estimates"] += 1
            by_inverse["inside"] += abs(value - truth[name]) <= 1.959963984540054 * std
            worst_inverse.append((abs(value - truth[name]) / std, name, spec[0]))
    one()
    plants = 60 - found["skipped"]
    print(f"{plants} plants identified ({found['skipped']} of 60 trees leave the finite numbers, "
          f"{found['refused']} refused), {found['seconds']:.0f} s in identify")
    print(f"truth inside the 95 % interval: {found['inside']} of {found['determined']} determined estimates "
          f"({100 * found['inside'] / max(found['determined'], 1):.1f} %); {found['undetermined']} estimates named "
          "undetermined (std infinite)")
    for z, name, tree in sorted(worst, reverse=True)[:3]:
        print(f"   worst: {name} {z:.2f} stds off, tree {tree[:70]}")
    print(f"inverse dynamics: truth inside the 95 % interval for {by_inverse['inside']} of {by_inverse['estimates']} "
          f"estimates ({100 * by_inverse['inside'] / max(by_inverse['estimates'], 1):.1f} %), "
          f"{by_inverse['refused']} plants refused")
    for z, name, tree in sorted(worst_inverse, reverse=True)[:3]:
        print(f"   worst: {name} {z:.2f} stds off, tree {tree[:70]}")


class _Tee:
    """Standard output, also kept to be written into the section's file once the section completes."""

    def __init__(self, stream):
        self.stream, self.kept = stream, []

    def write(self, text: str) -> int:
        self.kept.append(text)
        return self.stream.write(text)

    def flush(self) -> None:
        self.stream.flush()


#: `make bench`'s sections in their order; each prints its figures and, once it completes, writes
#: them to OUTPUT/<its name without bench_>.txt: the Measurements page shows those files, and the
#: guides' figures are read from them (docs/_ext/bench_figures.py), so none is typed by hand
SECTIONS = (bench_analysis, bench_build, bench_reproducible_build, bench_units, bench_instructions,
            bench_operation_counts, bench_size, bench_simulation, bench_estimation, bench_lag_estimation,
            bench_field, bench_identify, bench_identify_real, bench_identify_coverage, bench_fragility,
            bench_robustness, bench_sweep, bench_pil, bench_proof, bench_faults)
OUTPUT = ROOT / "docs" / "bench"


def section_name(section) -> str:
    """A section's name on the command line and in OUTPUT: its function's without `bench_`."""
    return section.__name__.removeprefix("bench_")


def provenance() -> str:
    """The first line of each section's file: the commit the bench ran at ("+changes" where the
    checkout had uncommitted ones) and the day."""
    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True, check=True).stdout.strip()
    try:
        commit = git("rev-parse", "--short=7", "HEAD") + ("+changes" if git("status", "--porcelain",
                                                                             "--untracked-files=no") else "")
    except (OSError, subprocess.CalledProcessError):
        commit = "unknown"
    return f"# make bench at commit {commit}, {time.strftime('%Y-%m-%d')}"


def main(argv: list[str]) -> int:
    """Run the named sections (all without a name; `make bench SECTIONS="identify pil"`), in
    SECTIONS' order, each written to its file as it completes (an interrupted bench keeps the
    sections it finished)."""
    known = {section_name(s): s for s in SECTIONS}
    unknown = [n for n in argv if n not in known]
    if unknown:
        print(f"bench: no section {', '.join(unknown)}; the sections: {', '.join(known)}", file=sys.stderr)
        return 1
    OUTPUT.mkdir(exist_ok=True)
    stamp = provenance()
    with tempfile.TemporaryDirectory() as tmpdir:
        for name in [n for n in known if n in argv or not argv]:
            tee = _Tee(sys.stdout)
            sys.stdout = tee
            try:
                known[name](Path(tmpdir))
            finally:
                sys.stdout = tee.stream
            # the paths of this checkout relative to it (no machine's paths)
            text = "".join(tee.kept).replace(f"{ROOT}/", "").lstrip("\n")
            (OUTPUT / f"{name}.txt").write_text(f"{stamp}\n{text}", encoding="utf-8")
            print(f"written to {(OUTPUT / f'{name}.txt').relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
