"""Sweeps: many closed-loop runs of one scenario over varied plant parameters and gains, on Dask."""
