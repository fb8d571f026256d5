"""The benchmark's figures in the docs: the Measurements page and the guides' quoted figures, both
read from the files `make bench` writes (docs/bench/<section>.txt, bench/run.py), none typed.

`bench-output` (a directive) shows every section's file in the bench's order.  FIGURES names each
figure a guide quotes: its section and a pattern of the line that prints it (its first group is
the figure); `substitutions` reads them into MyST substitutions (`{{ identify_25k_seconds }}` in a
guide), and a pattern that does not match exactly once in its section stops the docs' build, so a
bench that prints otherwise cannot leave a guide quoting what it no longer measures.
"""
from __future__ import annotations

import re
import sys
from pathlib import Path

from docutils import nodes
from sphinx.util.docutils import SphinxDirective

ROOT = Path(__file__).resolve().parents[2]
BENCH = ROOT / "docs" / "bench"

_NUM = r"([-+]?[\d.]+)"

#: figure name -> (the bench section that prints it, the pattern of its line; group 1 the figure)
FIGURES: dict[str, tuple[str, str]] = {
    # the plants of the field (docs/guides/design.md): the design's time, nominal max|e| x 1000
    "field_pneumatic_seconds": ("field", rf"^pneumatic_cylinder\s+design exit 0 in {_NUM} s"),
    "field_rotary_seconds": ("field", rf"^rotary_actuator\s+design exit 0 in {_NUM} s"),
    "field_rotary_load_measured": ("field", rf"(?s)^rotary_actuator.*?load_measured {_NUM}"),
    # identification (docs/guides/identify.md)
    "identify_trip_seconds": ("identify", rf"^2500 samples, 5 parameters: {_NUM} s"),
    "identify_trip_iterations": ("identify", r"^2500 samples, 5 parameters: [\d.]+ s, (\d+) iterations"),
    "identify_trip_inside": ("identify", r"^2500 samples, 5 parameters: .*interval for (\d+) of 5"),
    "identify_trip_E_oil": ("identify", rf"(?s)^2500 samples.*?^   E_oil [^\n]*: {_NUM} % of the truth"),
    "identify_trip_m_ta": ("identify", rf"(?s)^2500 samples.*?^   m_ta [^\n]*: {_NUM} % of the truth"),
    "identify_trip_F_c": ("identify", rf"(?s)^2500 samples.*?^   F_c [^\n]*: {_NUM} % of the truth"),
    "identify_trip_F_s": ("identify", rf"(?s)^2500 samples.*?^   F_s [^\n]*: {_NUM} % of the truth"),
    "identify_trip_f_vi": ("identify", rf"(?s)^2500 samples.*?^   f_vi [^\n]*: {_NUM} % of the truth"),
    "identify_25k_seconds": ("identify", rf"^25000 samples, 4 parameters: {_NUM} s"),
    "identify_25k_iterations": ("identify", r"^25000 samples, 4 parameters: [\d.]+ s, (\d+) iterations"),
    "emps_seconds": ("identify_real", rf"^shooting: {_NUM} s"),
    "emps_M": ("identify_real", rf"(?s)^shooting:.*?^   M [^\n]*: {_NUM} % of the published"),
    "emps_F_v": ("identify_real", rf"(?s)^shooting:.*?^   F_v [^\n]*: {_NUM} % of the published"),
    "emps_F_c": ("identify_real", rf"(?s)^shooting:.*?^   F_c [^\n]*: {_NUM} % of the published"),
    "emps_OF": ("identify_real", rf"(?s)^shooting:.*?^   OF [^\n]*: {_NUM} % of the published"),
    "emps_validation": ("identify_real", rf"(?s)^shooting:.*?^   validation [^\n]*: pos {_NUM} %"),
    "emps_inverse_seconds": ("identify_real", rf"^inverse-dynamics: {_NUM} s"),
    "emps_inverse_M": ("identify_real", rf"(?s)^inverse-dynamics:.*?^   M [^\n]*: {_NUM} % of the published"),
    "emps_inverse_F_v": ("identify_real", rf"(?s)^inverse-dynamics:.*?^   F_v [^\n]*: {_NUM} % of the published"),
    "emps_inverse_F_c": ("identify_real", rf"(?s)^inverse-dynamics:.*?^   F_c [^\n]*: {_NUM} % of the published"),
    "emps_inverse_OF": ("identify_real", rf"(?s)^inverse-dynamics:.*?^   OF [^\n]*: {_NUM} % of the published"),
    "emps_inverse_cutoff": ("identify_real", rf"^inverse-dynamics: [^\n]*, cutoff {_NUM} Hz"),
    "emps_inverse_rows": ("identify_real", r"^inverse-dynamics: [^\n]*, (\d+) rows"),
    "coverage_plants": ("identify_coverage", r"^(\d+) plants identified"),
    "coverage_inside": ("identify_coverage", r"^truth inside the 95 % interval: (\d+) of"),
    "coverage_determined": ("identify_coverage", r"^truth inside the 95 % interval: \d+ of (\d+) determined"),
    "coverage_percent": ("identify_coverage", rf"^truth inside the 95 % interval: .*estimates \({_NUM} %\)"),
    "coverage_undetermined": ("identify_coverage", r"; (\d+) estimates named undetermined"),
    "coverage_inverse_inside": ("identify_coverage", r"^inverse dynamics: truth inside the 95 % interval for (\d+) of"),
    "coverage_inverse_estimates": ("identify_coverage",
                                   r"^inverse dynamics: truth inside the 95 % interval for \d+ of (\d+) estimates"),
    "coverage_inverse_worst": ("identify_coverage", rf"(?s)^inverse dynamics: truth.*?^   worst: \w+ {_NUM} stds off"),
    # the estimators (docs/guides/estimators.md): max|e| mm nominal, the 6 seeds' range, rms
    **{f"estimation_{model}_{scenario}": ("estimation", rf"^{label}\s+{scenario}\s+{_NUM}")
       for model, label in (("paper", r"paper's friction \(the example\)"), ("smooth", r"friction smoothed, eps 5 mm/s"))
       for scenario in ("bell", "bell_measured", "damped_measured", "bell_no_force_sensor")},
    **{f"estimation_{model}_{scenario}_seeds": ("estimation", rf"^{label}\s+{scenario}\s+[\d.]+\s+([\d.]+-[\d.]+)")
       for model, label in (("paper", r"paper's friction \(the example\)"), ("smooth", r"friction smoothed, eps 5 mm/s"))
       for scenario in ("bell_measured", "damped_measured", "bell_no_force_sensor")},
    "estimation_paper_bell_measured_rms": ("estimation", r"^paper's friction \(the example\)\s+bell_measured\s+[\d.]+\s+"
                                                         r"[\d.]+-[\d.]+\s+([\d.]+)"),
    "estimation_smooth_bell_measured_rms": ("estimation", r"^friction smoothed, eps 5 mm/s\s+bell_measured\s+[\d.]+\s+"
                                                          r"[\d.]+-[\d.]+\s+([\d.]+)"),
    "step_instructions": ("instructions", rf"^synth _step: EKF update, law, prediction \(4x RK4\)\s+{_NUM} instructions"),
    "control_instructions": ("instructions", rf"^synth \(branch choice, saturation, guards\)\s+{_NUM} instructions"),
    # an unmodelled spool (docs/guides/design.md)
    **{f"lag_{kind}_{what}": ("lag_estimation", rf"^{label}\s+{pattern}")
       for kind, label in (("unmodelled", "EKF without the lag"), ("modelled", r"EKF with lags: \{U: 5 ms\}"))
       for what, pattern in (("error", rf"max\|e\| {_NUM} mm"), ("E_oil", rf"max\|e\| [\d.]+ mm; E_oil {_NUM} %"),
                             ("m_ta", rf".*, m_ta {_NUM} %"))},
    # units (docs/guides/model-format.md)
    "units_seconds": ("units", rf"in load_model \(pint, its registry, the check\): \+{_NUM} s"),
    "units_percent": ("units", rf"in load_model \(pint, its registry, the check\): \+[\d.]+ s = \+{_NUM} %"),
    # processor in the loop (docs/guides/pil.md): the cylinder's bell_measured, then measured_cart's step
    "pil_first_difference": ("pil", r"^hydraulic_cylinder bell_measured: .*first difference at sample (\d+)"),
    "pil_u_samples": ("pil", r"^hydraulic_cylinder bell_measured: .*above 1e-5 in (\d+) samples"),
    "pil_u_max": ("pil", rf"^hydraulic_cylinder bell_measured: .*max\|u_PIL - u_SIL\| {_NUM},"),
    "pil_error": ("pil", rf"^hydraulic_cylinder bell_measured: .*max\|e_y\| PIL {_NUM} /"),
    "pil_rms": ("pil", rf"^hydraulic_cylinder bell_measured: .*, rms {_NUM} %"),
    **{f"pil_{key}_{what}": ("pil", rf"(?s)^{head}.*?{pattern}")
       for key, head in (("cylinder", "hydraulic_cylinder bell_measured:"), ("cart", "measured_cart step:"))
       for what, pattern in (
           ("wall", rf"samples, {_NUM} s wall"),
           ("control", rf"target instructions per call: [^\n]*_control (\d+)"),
           ("control_max", rf"target instructions per call: [^\n]*_control \d+ \(min \d+, max (\d+)\)"),
           ("step", rf"target instructions per call: [^\n]*_step (\d+)"),
           ("step_max", rf"target instructions per call: [^\n]*_step \d+ \(min \d+, max (\d+)\)"),
           ("params_update", r"target instructions per call: _params_update (\d+)"),
           ("init", r"target instructions per call: [^\n]*_init (\d+)"),
           ("text", r"firmware object: text (\d+) B"),
           ("painted_control", r"stack painted \{[^}]*'control': (\d+)"),
           ("painted_step", r"stack painted \{[^}]*'step': (\d+)"),
           ("usage_control", r"-fstack-usage \{[^}]*'control': (\d+)"),
           ("usage_step", r"-fstack-usage \{[^}]*'step': (\d+)"))},
}


def section_names() -> list[str]:
    """The bench's sections in its order (bench/run.py SECTIONS)."""
    if str(ROOT) not in sys.path:        # conf.py puts it there; a test importing this module may not
        sys.path.insert(0, str(ROOT))
    from bench.run import SECTIONS, section_name
    return [section_name(s) for s in SECTIONS]


def section_text(name: str, directory: Path = BENCH) -> str:
    path = directory / f"{name}.txt"
    if not path.is_file():
        where = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path
        raise FileNotFoundError(f"{where} is missing: run `make bench SECTIONS={name}`")
    return path.read_text(encoding="utf-8")


def figure(name: str, directory: Path = BENCH) -> str:
    """FIGURES[name] read from its section's file; ValueError unless its pattern matches once."""
    section, pattern = FIGURES[name]
    found = [m.group(1) for m in re.finditer(pattern, section_text(section, directory), re.M)]
    if len(found) != 1:
        raise ValueError(f"figure {name}: its pattern matches {len(found)} times in docs/bench/{section}.txt "
                         f"(once expected): {pattern}")
    return found[0]


def substitutions(directory: Path = BENCH) -> dict[str, str]:
    """Every figure of FIGURES by name (MyST substitutions)."""
    return {name: figure(name, directory) for name in FIGURES}


class BenchOutput(SphinxDirective):
    """Every section's file of the last `make bench` runs, in the bench's order."""

    def run(self):
        out = []
        for name in section_names():
            path = BENCH / f"{name}.txt"
            self.env.note_dependency(str(path))
            try:
                text = section_text(name)
            except FileNotFoundError as exc:
                raise self.error(str(exc)) from None
            block = nodes.literal_block(text, text)
            block["language"] = "text"
            out.append(block)
        return out


def setup(app):
    app.add_directive("bench-output", BenchOutput)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
