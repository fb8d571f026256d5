"""The Python API of synth: everything the CLI does, as functions.

Example:
    >>> from synth import api
    >>> model = api.load_model("examples/hydraulic_cylinder.yaml")
    >>> analysis = api.analyze(model)
    >>> analysis.relative_degrees, analysis.outputs[0].disturbance_relative_degree
    ((3,), 2)
    >>> law = api.derive_law(analysis)
    >>> [b.condition for b in law.blocks[0].branches]
    ['U >= 0', 'U < 0']
"""
from __future__ import annotations

from .analysis import Analysis, analyze
from .build import build_files, write_files
from .emit_casadi import control_function, plant_function
from .expressions import symbol
from .law import ControlLaw, derive_law
from .loader import load_model, load_model_text
from .model import Controller, Model, Parameter, Variable
from .reference import LawEvaluator
from .simulate import SimulationResult, run_scenario, run_scenarios, write_result
from .summary import analysis_data, analysis_text

__all__ = ["Analysis", "ControlLaw", "Controller", "LawEvaluator", "Model", "Parameter",
           "SimulationResult", "Variable", "analysis_data", "analysis_text", "analyze", "build_files",
           "control_function", "derive_law", "load_model", "load_model_text", "plant_function",
           "run_scenario", "run_scenarios", "symbol", "write_files", "write_result"]
