"""synth: from a nonlinear plant model to a verified disturbance-attenuation controller.

The stages, each a module: loader (YAML -> Model), analysis (-> Analysis),
law (-> ControlLaw), emitters (C, CasADi, report) and build (files).  The
public API is re-exported here and in `synth.api`.

Example:
    >>> import synth
    >>> synth.analyze(synth.load_model("examples/hydraulic_cylinder.yaml")).relative_degrees
    (3,)
"""
__version__ = "0.1.0"

from .api import *  # noqa: F401,F403
from .api import __all__  # noqa: F401
