"""synth: from a nonlinear plant model to a verified disturbance-attenuation controller."""
__version__ = "0.1.0"
