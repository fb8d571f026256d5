"""synth: from a nonlinear plant model to a verified disturbance-attenuation controller.

The stages, each a subpackage: `model` (YAML -> Model), `symbolic` (analysis
-> Analysis, law -> ControlLaw), `emit` (C, CasADi, manifest, report), then
`build` (files) and `sim` (closed loop).  The public API is re-exported here
and in `synth.api`.

Example:
    >>> import synth
    >>> synth.analyze(synth.load_model("examples/hydraulic_cylinder.yaml")).relative_degrees
    (3,)
"""
__version__ = "0.1.0"

from synth.api import *  # noqa: F401,F403
from synth.api import __all__  # noqa: F401
