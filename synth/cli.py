"""Command line: `synth MODEL.yaml`, `synth analyze`, `synth simulate`.

User errors print `FILE:LINE: key: what is wrong` and exit 1, without a
traceback; anything unexpected is an internal error and exits 2 (set
SYNTH_DEBUG=1 for the traceback).

Example:
    >>> main(["--version"])  # doctest: +SKIP
    synth 0.1.0
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import traceback
from pathlib import Path

from synth import __version__
from synth.errors import BuildError, SynthError

COMMANDS = ("build", "design", "analyze", "simulate", "sweep", "tune", "identify")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):
        self.print_usage(sys.stderr)
        self.exit(1, f"{self.prog}: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="synth", description=(
        "Derive a nonlinear disturbance-attenuation tracking controller from a model file and "
        "generate firmware C, a CasADi function, a manifest and a report. "
        "'synth MODEL.yaml' is short for 'synth build MODEL.yaml'."))
    parser.add_argument("--version", action="version", version=f"synth {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    build = sub.add_parser("build", help="analyze, derive the law and write generated/<name>/")
    build.add_argument("model", help="model file (YAML)")
    build.add_argument("-o", "--output", help="output directory (default: generated/<name>)")
    build.add_argument("--float32", action="store_true", help="generate float (single precision) C")
    build.add_argument("--fmu", action="store_true",
                       help="also write <name>_controller.fmu (FMI 2.0 co-simulation; needs FMPy), and with "
                            "measurements <name>_firmware.fmu around <name>_step")
    build.add_argument("--fmu-plant", action="store_true",
                       help="also write <name>_plant.fmu: the model as an FMI 2.0 co-simulation unit")
    build.add_argument("--prove", action="store_true",
                       help="prove the C free of run-time errors and its contracts with Frama-C's Eva "
                            "(writes proof/, adds `proof` to manifest and report)")
    build.add_argument("--no-compile-check", action="store_true",
                       help="do not compile the generated C with the system compiler (CC, else cc) "
                            "before writing it (for machines without a C compiler)")
    design = sub.add_parser("design", help="choose poles stable on every declared plant and record them in "
                                           "MODEL.design.yaml beside the model (the build ships them)")
    design.add_argument("model", help="model file (YAML)")
    design.add_argument("-o", "--output", help="where to write the design (default: MODEL.design.yaml beside "
                                                "the model, where the build reads it)")
    ident = sub.add_parser("identify", help="estimate the model's parameters from records of the machine "
                                            "(multiple shooting or inverse dynamics) and record them in MODEL.identification.yaml")
    ident.add_argument("model", help="model file (YAML)")
    ident.add_argument("--data", action="append", required=True, metavar="RUN.csv",
                       help="a record (CSV with a header: t, the inputs, the sensors; a unit in brackets is "
                            "converted); give it again for more records")
    ident.add_argument("--estimate", required=True, metavar="NAME,...", help="the parameters to estimate")
    ident.add_argument("--validate", action="append", default=[], metavar="RUN.csv",
                       help="a held-out record to validate the estimates on")
    ident.add_argument("--json", action="store_true", help="print exactly one JSON object")
    ident.add_argument("-o", "--output", help="where to write the record (default: MODEL.identification.yaml "
                                              "beside the model; its figure beside it, .png)")
    ident.add_argument("--method", choices=("shooting", "inverse-dynamics"), default="shooting",
                       help="multiple shooting (default: any model, any sampling) or inverse dynamics (IDIM-LS: "
                            "models linear in the estimated parameters whose states are read or derivatives of "
                            "read ones, uniform sampling; no simulation, no start)")
    ident.add_argument("--cutoff", type=float, metavar="HZ",
                       help="with --method inverse-dynamics: the filter's cutoff (default: 5 times the band of "
                            "the differentiated readings, at most 0.4 of the Nyquist frequency)")
    ident.add_argument("--substeps", type=int, metavar="N",
                       help="RK4 substeps per sample of the fit (default: 10, or 40 where the model jumps in a "
                            "state, such as a Coulomb friction's sign)")
    ident.add_argument("--update", action="store_true",
                       help="write the estimates into the model file (its comments and layout kept)")
    ident.add_argument("--ranges", type=float, metavar="FACTOR",
                       help="with --update: set each estimated parameter's min/max to its 99 %% interval "
                            "widened by FACTOR (what `synth design` then designs against)")
    analyze = sub.add_parser("analyze", help="print relative degrees, branches, decoupling matrix")
    analyze.add_argument("model", help="model file (YAML)")
    analyze.add_argument("--json", action="store_true", help="print exactly one JSON object")
    analyze.add_argument("--no-robustness", action="store_true",
                         help="skip the sampled loop as it runs (robustness cases and margins), which "
                              "simulates the scenarios and linearizes the loop along them")
    sim = sub.add_parser("simulate", help="run a closed-loop scenario with the generated C")
    sim.add_argument("model", help="model file (YAML)")
    sim.add_argument("--scenario", required=True, help="scenario name from the model file, or 'all'")
    sim.add_argument("-o", "--output", help="output directory (default: generated/<name>/sim)")
    sim.add_argument("--plant", help="another model file to run the controller on (same inputs and "
                                     "disturbances, the controller's states by name, possibly more)")
    sim.add_argument("--no-robustness", action="store_true",
                     help="skip the check the build makes of poles not recorded by `synth design` (the "
                          "sampled loop on every declared plant), which says when the build would refuse them")
    where = sim.add_mutually_exclusive_group()
    where.add_argument("--float32", action="store_true",
                       help="run the float32 build of the firmware on this machine (software in the loop)")
    where.add_argument("--pil", action="store_true",
                       help="processor in the loop: the float32 firmware built for a Cortex-M4F and run under "
                            "qemu-system-arm -M mps2-an386, one sample at a time against the host's plant "
                            "(default output: generated/<name>/pil)")
    sw = sub.add_parser("sweep", help="Monte Carlo or grid runs of a scenario on Dask")
    sw.add_argument("model", help="model file (YAML)")
    sw.add_argument("--scenario", required=True, help="scenario name from the model file")
    sw.add_argument("--vary", action="append", default=[], metavar="NAME=LO:HI",
                    help="a model parameter (varies the plant) or a gain field (varies the controller)")
    sw.add_argument("--samples", type=int, default=100, help="runs (Monte Carlo) or points per axis (--grid)")
    sw.add_argument("--grid", action="store_true", help="a grid of --samples points per varied quantity")
    sw.add_argument("--seed", type=int, default=1)
    sw.add_argument("--workers", type=int, default=2, help="Dask workers of the local cluster")
    sw.add_argument("--scheduler", help="address of an existing Dask scheduler (tcp://HOST:PORT)")
    sw.add_argument("-o", "--output", help="output directory (default: generated/<name>/sweep/<scenario>)")
    tn = sub.add_parser("tune", help="optimize the poles against closed-loop runs; prints a controller section")
    tn.add_argument("model", help="model file (YAML)")
    tn.add_argument("--scenario", action="append", required=True, help="scenario(s) the cost runs")
    tn.add_argument("--plant", action="append", default=[], metavar="NAME=V1,V2,...",
                    help="plant variations: each value of a model parameter is one more plant")
    tn.add_argument("--runs", type=int, default=300, help="closed-loop runs the optimizer may spend")
    return parser


def _tune(args) -> int:
    from synth.model.loader import load_model
    from synth.sweeps.tune import controller_section, tune
    model = load_model(args.model)
    where = {"file": args.model, "line": 1, "key": "tune"}
    known = {p.name for p in model.parameters}
    variations = []
    for text in args.plant:
        name, _, values = text.partition("=")
        if name not in known:
            raise BuildError(f"--plant {text!r}: '{name}' is not a parameter of the model", **where)
        try:
            variations += [{name: float(v)} for v in values.split(",")]
        except ValueError:
            raise BuildError(f"--plant {text!r}: write NAME=V1,V2,...", **where) from None
    for name in args.scenario:
        if name not in {s.name for s in model.scenarios}:
            raise BuildError(f"no scenario '{name}' (the model has: "
                             f"{', '.join(s.name for s in model.scenarios) or 'none'})", **where)
    if args.runs < 1:
        raise BuildError("--runs must be at least 1", **where)
    poles, report = tune(model, args.scenario, variations, args.runs)
    print(f"# worst-case cost {report['cost']:.4g} (the model's poles: {report['nominal_cost']:.4g}) after "
          f"{report['evaluations']} evaluations; worst case: scenario {report['worst_case'][0]}, plant "
          f"{report['worst_case'][1] or 'nominal'}, max|e| {report['worst_case'][2]}")
    ctl = model.controller
    others = {k: v for k, v in (("poles", ctl.poles), ("step_poles", ctl.step_poles))
              if v is not None and k != report["section"]}
    print(controller_section(poles, ctl.sample_time, report["section"], others, ctl.schedule), end="")
    return 0


def _sweep(args) -> int:
    from synth.model.loader import load_model
    from synth.sweeps.runs import parse_vary, sweep
    model = load_model(args.model)
    where = {"file": args.model, "line": 1, "key": "sweep"}
    varies = [parse_vary(v, where) for v in args.vary]
    if args.workers < 1:
        raise BuildError("--workers must be at least 1", **where)
    out = Path(args.output) if args.output else Path("generated") / model.name / "sweep" / args.scenario

    from synth.progress import Progress
    with Progress(f"sweep {args.scenario}", unit="batches") as progress:
        table, summary = sweep(args.model, args.scenario, varies, args.samples, args.seed, args.grid,
                               args.workers, args.scheduler, out, progress)
    for o in model.outputs:
        q = summary[f"max_abs_error_{o.name}"]
        print(f"{summary['runs']} runs in {summary['wall_time_s']:.1f} s; max|e_{o.name}| "
              f"p50 {q['p50']:.4g}, p90 {q['p90']:.4g}, max {q['max']:.4g}; diverged "
              f"{summary['diverged_fraction']:.1%}; written to {out}")
    return 0


def _build(args) -> int:
    from synth.build import build_files, check_c_compiles, check_output, write_files
    from synth.design.shipped import shipped_law
    from synth.model.loader import load_model
    model = load_model(args.model)
    shipped = shipped_law(model)
    law = shipped.law
    real = "float" if args.float32 else "double"
    files = build_files(law, real, fmu=args.fmu, fmu_plant=args.fmu_plant, design=shipped.data())
    out = Path(args.output) if args.output else Path("generated") / model.name
    binary = True
    unproven = None
    notes: list[str] = []      # printed once the build succeeded: an error is its one located line
    try:
        check_output(files, out)           # a wrong -o is said before the verification's seconds
        if not args.no_compile_check:
            check_c_compiles(files, real)
        verified = _verify(shipped, notes, skip_without_compiler=args.no_compile_check)
        if args.prove:
            from synth.build import add_proof
            from synth.proof import prove
            from synth.progress import Progress
            try:
                with Progress("proof (Frama-C Eva)", unit="entry points", final=notes) as progress:
                    proof = prove(files, law, real, progress=progress)
            except BuildError as exc:   # no Frama-C: the build as without --prove, then the error
                unproven = exc
            else:
                unproven = _proof_notes(model.source, proof, model, files)
                if unproven is not None:     # a proof that fails writes nothing
                    raise unproven.located(file=args.model, line=1, key="prove")
                files = add_proof(files, law, proof, real, fmu=args.fmu, fmu_plant=args.fmu_plant,
                                  design=shipped.data())
        if args.fmu or args.fmu_plant:
            from synth.build import fmu_members, package_fmu
            for ident, members in fmu_members(law, fmu=args.fmu, fmu_plant=args.fmu_plant).items():
                files[f"{ident}.fmu"], built = package_fmu(members, ident)
                binary = binary and built
        written = write_files(files, out)
    except SynthError as exc:
        raise exc.located(file=args.model, line=1, key="output")
    for path in written:
        print(path)
    if not binary:
        raise BuildError("no C compiler (CC, else cc): the FMU holds the sources only, no linux64 binary",
                         file=args.model, line=1, key="output")
    if unproven is not None:
        raise unproven.located(file=args.model, line=1, key="prove")
    for line in notes:
        print(line, file=sys.stderr)
    _warn(law.analysis, verified is not None and all(c.verdict != "unstable" for c in verified.cases),
          internal_said=model.internal_dynamics_accepted)
    from synth.symbolic.estimator import estimator_of
    estimator = estimator_of(law)
    for warning in estimator.warnings if estimator else ():
        print(f"{model.source}: warning: measurements: {warning}", file=sys.stderr)
    return 0


def _verify(shipped, notes: list[str], skip_without_compiler: bool = False):
    """The build's check of the poles it ships: the sampled loop as it runs on every declared plant
    (`sim.sampled_loop`), its table added to `notes`; poles unstable on one are refused (exit 1)
    with the command that finds stable ones."""
    import shutil
    from synth.progress import Progress
    from synth.sim.sampled_loop import robustness, robustness_data
    from synth.emit.analysis.summary import robustness_rows
    from synth.design.internal import check_internal
    model = shipped.law.model
    if skip_without_compiler and not (shutil.which("cc") or shutil.which("gcc")):
        notes.append(f"{model.source}: note: the sampled loop was not verified (no C compiler to run it)")
        notes += [f"{model.source}: warning: {line}"
                  for line in check_internal(shipped.law, (), model.where("controller"))]
        return None
    with Progress("verifying the shipped poles", unit="runs", final=notes) as progress:
        found = robustness(shipped.law, margins=False, progress=progress)
    accepted = check_internal(shipped.law, found.cases if found else (), model.where("controller"))
    notes += [f"{model.source}: warning: {line}" for line in accepted]
    if found is None:
        return None
    for name, message in found.fallen:       # rho along a run of the fallback says nothing of the law
        raise BuildError(message, **model.where(f"scenarios.{name}"))
    data = robustness_data(found)
    notes.append(f"{model.source}: note: the sampled loop of the shipped {shipped.text()}, T = "
                 f"{found.sample_time:g} s, rho per declared plant and scenario:")
    notes += [f"  {row}" for row in robustness_rows(data)]
    if data["verdict"] == "unstable":
        worst, where, plants = _unstable(found)
        if shipped.record is not None:
            raise BuildError(f"the recorded poles make the sampled loop unstable on {plants} here (worst "
                             f"{worst.label}, rho {worst.worst:.3f} in scenario {where}): run `synth design "
                             f"{model.source}` again", **shipped.record.where("poles"))
        raise BuildError(f"the sampled loop of the model's poles is unstable on {plants} (worst {worst.label}, "
                         f"rho {worst.worst:.3f} in scenario {where}): run `synth design {model.source}` to choose "
                         f"and record poles stable on every declared plant (it writes {shipped.path}), or give "
                         "slower poles or a shorter sample time", **model.where("controller.poles"))
    # accepted internal dynamics are said once, in check_internal's line (which holds their growth)
    notes += [f"{model.source}: warning: {warning}" for warning in found.warnings
              if not (accepted and warning in found.internal_warnings)]
    return found


def _unstable(found):
    """(the worst unstable case, its scenario, "the nominal plant" or "N of M declared plants") of a
    verification with an unstable case, else None."""
    unstable = [c for c in found.cases if c.verdict == "unstable"] if found else []
    if not unstable:
        return None
    worst = max(unstable, key=lambda c: c.worst)
    plants = "the nominal plant" if worst.label == "nominal" else f"{len(unstable)} of {len(found.cases)} declared plants"
    return worst, max(worst.radius, key=worst.radius.get), plants


def _refused(shipped) -> str | None:
    """Why the build would refuse the poles `synth simulate` runs, in one line (None where it would
    ship them): the build's own check of the sampled loop on every declared plant, made for poles
    no current design record verified."""
    from synth.sim.sampled_loop import robustness
    if shipped.record is not None:
        return None          # `synth design` verified them on every declared plant
    summary = _unstable(robustness(shipped.law, margins=False))
    if summary is None:
        return None
    worst, where, plants = summary
    return (f"the build would refuse these poles ({shipped.poles_text()}): the sampled loop is unstable on {plants} "
            f"(worst {worst.label}, rho {worst.worst:.3f} in scenario {where}); simulated as given "
            f"(`synth design {shipped.law.model.source}` chooses poles the build ships)")


def _identify(args) -> int:
    from synth import __version__ as version
    import math
    from synth.identification.fit import (IdentifyError, identification_data, identification_path,
                                          identification_text, identify, record_text)
    from synth.identification.plots import plot_identification
    from synth.files import staged
    from synth.identification.update import update_model_file
    from synth.model.loader import load_model
    model = load_model(args.model)
    estimate = [n.strip() for n in args.estimate.split(",") if n.strip()]
    if args.ranges is not None and not (args.ranges > 0 and math.isfinite(args.ranges)):
        raise IdentifyError("--ranges takes a positive factor (2: twice the 99 % interval)",
                            file=model.source, line=1, key="ranges")
    from synth.progress import Progress
    with Progress("identify: Levenberg-Marquardt", unit="iterations") as progress:
        result = identify(model, args.data, estimate, args.validate, substeps=args.substeps, progress=progress,
                          method=args.method, cutoff=args.cutoff)
    update = args.update or args.ranges is not None
    if update and result.unidentifiable:
        raise IdentifyError("not written into the model: " + "; ".join(result.unidentifiable),
                            file=model.source, line=1, key="parameters")
    path = Path(args.output) if args.output else identification_path(model.source)
    # the record and its figure staged beside their places, the model file updated, then both moved in
    try:
        with staged(path) as tmp, staged(path.with_suffix(".png")) as tmp_png:
            tmp.write_text(record_text(result, version), encoding="utf-8", newline="\n")
            plot_identification(result, tmp_png)
            if update:
                update_model_file(model.source, {e.name: (e.value, e.interval) for e in result.estimates},
                                  args.ranges)
    except OSError as exc:
        raise IdentifyError(f"cannot write '{exc.filename or path}': {exc.strerror or exc}",
                            file=model.source, line=1, key="output") from None
    if args.json:
        print(json.dumps(identification_data(result), indent=2, allow_nan=False))
    else:
        print(identification_text(result))
        print(path)
    for w in result.warnings:
        print(f"{model.source}: warning: identify: {w}", file=sys.stderr)
    return 0


def _design(args) -> int:
    from synth import __version__ as version
    from synth.design.record import design_path, write_record
    from synth.design.search import design_record, robust_design
    from synth.model.loader import load_model
    from synth.progress import Progress
    from synth.symbolic.analysis import analyze
    from synth.symbolic.law import derive_law
    model = load_model(args.model)
    path = Path(args.output) if args.output else design_path(model.source)
    with Progress("design: sampled loop", unit="runs") as progress:
        design = robust_design(derive_law(analyze(model)), progress)
    record = design_record(model, design, version)
    write_record(record, path)
    print(path)
    print(f"{model.source}: note: design: {design.text()}", file=sys.stderr)
    return 0


def _proof_notes(source: str, proof: dict, model=None, files=None) -> BuildError | None:
    """One note per Eva run on stderr; the error to raise when a run did not prove: every run counts
    (0 alarms and every contract valid, or exit 1)."""
    from synth.proof import proven
    failed = {}
    for e in proof["entries"]:
        statuses = [s for f in e["ensures"].values() for s in f.values()]
        print(f"{source}: note: proof: {e['entry']}: {len(e['alarms'])} alarms, "
              f"{statuses.count('valid')} of {len(statuses)} ensures valid ({proof['tool']})", file=sys.stderr)
        if not proven(e):
            failed[e["entry"]] = e
    broken = [entry for entry in failed if entry.endswith("_any")]
    if broken:
        return BuildError(f"the contract of the C is not proven on any double input ({', '.join(broken)}): see the "
                          "alarms in report.md (a bug in synth's C: please report it)")
    if failed:
        from synth.proof import alarm_sites
        entry = next(iter(failed.values()))
        where = sorted({f"{a['function']} ({a['kind']}, line {a['line']})" for a in entry["alarms"]})
        unbounded = [] if model is None else [v.name for v in model.states + model.disturbances
                                              if v.min is None or v.max is None]
        ask = (f"; these have no declared min/max (the sampling domain's box was used): {', '.join(unbounded)}"
               if unbounded else "; every state and disturbance has its declared range: the C may overflow or "
                                 "divide by zero inside that box, or the analyser cannot follow it there")
        sites = alarm_sites(entry, files or {}, model) if model is not None else ""
        what = "the law" if entry["entry"] != "synth_eva_step" else "the step (<name>_step, its estimator's model)"
        return BuildError(f"{what} is not proven free of NaN and Inf on the model's ranges ({entry['entry']}): Eva "
                          f"could not bound {len(entry['alarms'])} operation{'s' if len(entry['alarms']) != 1 else ''}, "
                          f"in {'; '.join(where[:3])}{' ...' if len(where) > 3 else ''}{sites}{ask}; nothing was written")
    return None


def _advised(analysis):
    """`analysis` with each warning that its zero dynamics are unstable at an equilibrium completed by
    what follows from it: no poles, sample time or observer tuning change them, and what can (other
    outputs synth checked, the acceptance; `design.internal.remedies`) or that the model accepts them."""
    from dataclasses import replace
    from synth.design.internal import remedies
    if not analysis.zero_dynamics_warnings:
        return analysis
    m = analysis.model
    tail = ("accepted (controller.internal_dynamics)" if m.internal_dynamics_accepted else
            f"no poles, sample time or observer tuning can change them; {remedies(m)}")
    done = {w: f"{w}; {tail}" for w in analysis.zero_dynamics_warnings}
    return replace(analysis, warnings=tuple(done.get(w, w) for w in analysis.warnings),
                   zero_dynamics_warnings=tuple(done.values()))


def _warn(analysis, loop_verified: bool = False, internal_said: bool = False) -> None:
    """The analysis' warnings on stderr; where the build verified the loop as it runs on every declared
    plant, those of the error ODE's integrator chain are notes (that loop is what runs); where the
    build said the accepted zero dynamics in a line of its own (`internal_said`), not again."""
    from synth.emit.analysis.summary import chain_note
    analysis = _advised(analysis)
    for warning in analysis.warnings:
        if internal_said and warning in analysis.zero_dynamics_warnings:
            continue
        note = chain_note(analysis, warning) if loop_verified else None
        if note is not None:
            print(f"{analysis.model.source}: note: {note} (rho above)", file=sys.stderr)
        else:
            print(f"{analysis.model.source}: warning: {warning}", file=sys.stderr)


def _analyze(args) -> int:
    from synth.design.shipped import shipped_model, shipped_text
    from synth.model.loader import load_model
    from synth.emit.analysis.summary import analysis_data, analysis_text
    from synth.symbolic.analysis import analyze
    model = load_model(args.model)
    shipped_as, record, path, given, stale = shipped_model(model, stale="given")
    analysis = _advised(analyze(shipped_as))
    robust = design = None
    if analysis.gains is not None:
        design = {"poles": shipped_text(analysis, record, path, given),
                  "source": "recorded" if record else "given" if given else "coefficients", "stale": stale}
        if analysis.gains.sample_time and model.scenarios and not args.no_robustness:
            from synth.progress import Progress
            from synth.sim.sampled_loop import robustness, robustness_data
            from synth.symbolic.law import derive_law
            with Progress("sampled loop", unit="runs") as progress:
                found = robustness(derive_law(analysis), progress=progress)
            robust = robustness_data(found) if found else None
    data = analysis_data(analysis, robust, design)
    if args.json:
        print(json.dumps(data, indent=2))
    else:
        print(analysis_text(analysis, robust, design), end="")
    sys.stdout.flush()
    # the report holds them too; on standard error each carries its file, as every warning does
    for warning in data["warnings"]:
        print(f"{model.source}: warning: {warning}", file=sys.stderr)
    return 0


def _simulate(args) -> int:
    from synth.model.loader import load_model
    from synth.sim.simulate import check_results, run_scenarios
    from synth.design.shipped import shipped_law
    model = load_model(args.model)
    firmware = "pil" if args.pil else "float" if args.float32 else "double"
    out = Path(args.output) if args.output else Path("generated") / model.name / ("pil" if args.pil else "sim")
    if args.pil:
        from synth.sim.pil import missing_tools
        lacking = missing_tools()
        if lacking:
            raise BuildError(f"--pil needs {', '.join(lacking)} on PATH (Debian: gcc-arm-none-eabi, "
                             "libnewlib-arm-none-eabi, qemu-system-arm)", file=args.model, line=1, key="pil")
    try:
        plant = load_model(args.plant) if args.plant else None
        if args.scenario != "all" and args.scenario not in {s.name for s in model.scenarios}:
            known = ", ".join(s.name for s in model.scenarios) or "none"
            raise BuildError(f"no scenario '{args.scenario}' (the model has: {known})", **model.where("scenarios"))
        shipped = shipped_law(model) if model.scenarios else None
        refused = None if shipped is None or args.no_robustness else _refused(shipped)
        results = run_scenarios(model, args.scenario, out, plant, shipped.law if shipped else None, firmware)
    except OSError as exc:
        raise BuildError(f"cannot write the simulation results to '{out}': {exc.strerror or exc}",
                         file=args.model, line=1, key="output") from None
    # the poles simulated were verified on every declared plant (by the design that recorded them, or
    # by the build's check just made): the error ODE's chain findings are notes, as in a build
    _warn(results[0].law.analysis, loop_verified=shipped is not None and not args.no_robustness and refused is None)
    if refused is not None:
        print(f"{model.source}: note: {refused}", file=sys.stderr)
    for result in results:
        print(result.summary())
        for warning in result.metrics.get("warnings", []):
            print(f"{model.source}: warning: {warning}", file=sys.stderr)
    sys.stdout.flush()
    check_results(results, out)
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `synth` console script; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] not in COMMANDS and not argv[0].startswith("-"):
        argv.insert(0, "build")
    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version and usage errors
        return int(exc.code or 0)
    if args.command is None:
        parser.print_help()
        return 1
    for stream in (sys.stdout, sys.stderr):
        # A file name with bytes that are not UTF-8 reaches Python as lone surrogates
        # (surrogateescape); a message naming it must still print.
        if hasattr(stream, "reconfigure"):
            stream.reconfigure(errors="backslashreplace")
    try:
        code = {"build": _build, "design": _design, "analyze": _analyze, "simulate": _simulate, "sweep": _sweep,
                "tune": _tune, "identify": _identify}[args.command](args)
        sys.stdout.flush()   # a closed pipe shows here, not at interpreter exit
        return code
    except SynthError as exc:
        print(str(exc), file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # The reader closed the pipe (`synth analyze --json | head -1`): stop quietly, with
        # the status of a Unix tool ended by SIGPIPE, and let nothing flush into the pipe.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except Exception as exc:  # noqa: BLE001 - the one place that turns bugs into exit 2
        if os.environ.get("SYNTH_DEBUG"):
            traceback.print_exc()
        print(f"synth: internal error: {type(exc).__name__}: {exc} "
              "(please report it; SYNTH_DEBUG=1 shows the traceback)", file=sys.stderr)
        return 2
