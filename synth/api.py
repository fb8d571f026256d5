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

from synth.symbolic.analysis import Analysis, analyze
from synth.build import build_files, write_files
from synth.emit.casadi.function import control_function, estimator_function, plant_function, step_function
from synth.model.expressions import symbol
from synth.symbolic.law import ControlLaw, derive_law
from synth.model.loader import load_model, load_model_text
from synth.model.model import Controller, EstimatorSpec, Measurement, Model, Parameter, Sensor, Variable
from synth.symbolic.estimator import EstimatorDesign, design_estimator
from synth.symbolic.evaluator import LawEvaluator
from synth.sim.simulate import SimulationResult, run_scenario, run_scenarios, write_result
from synth.emit.analysis.summary import analysis_data, analysis_text
from synth.sweeps.runs import Vary, sweep
from synth.sweeps.tune import tune
from synth.sim.sampled_loop import robustness
from synth.design.search import robust_design
from synth.design.shipped import Shipped, shipped_law
from synth.identification.fit import Identification, identification_data, identify

__all__ = ["Analysis", "ControlLaw", "Controller", "EstimatorDesign", "EstimatorSpec", "LawEvaluator",
           "Measurement", "Model", "Parameter", "Sensor", "SimulationResult", "Variable", "analysis_data",
           "analysis_text", "analyze", "build_files", "control_function", "derive_law", "design_estimator",
           "estimator_function", "load_model", "load_model_text", "plant_function", "run_scenario",
           "run_scenarios", "sweep", "symbol", "tune", "Vary", "write_files", "write_result", "step_function",
           "robustness", "robust_design", "shipped_law", "Shipped", "identify", "Identification",
           "identification_data"]
