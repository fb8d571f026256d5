"""Simulation: closed loop of the generated C with a compiled plant, signals and plots."""
