"""Symbolic stage: Lie derivatives, branches, analysis, the law, gains and numeric checks."""
