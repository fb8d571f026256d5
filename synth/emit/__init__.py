"""Emitters: ControlLaw -> {path: text} for C, CasADi, manifest, report and the simulation plant."""
