"""The figures both identification methods report of a fit's residuals (per sensor, per equation of
the inverse model): rms, fit % and the lag-1 autocorrelation.

Example:
    >>> import numpy as np
    >>> f = residual_figures(np.array([0.1, -0.1, 0.1, -0.1]), np.array([1.0, 2.0, 3.0, 4.0]))
    >>> round(f["rms"], 3), round(f["fit_percent"], 1), round(f["autocorrelation_lag1"], 2)
    (0.1, 91.1, -1.0)
"""
from __future__ import annotations

import numpy as np


def residual_figures(e: np.ndarray, y: np.ndarray) -> dict:
    """Of residuals e against what they are residuals of, y (both finite): the rms residual, the fit %
    (100 (1 - |e| / |y - mean y|)) and the residuals' lag-1 autocorrelation; None where a figure has
    no value (no residual, y constant, e constant or too short)."""
    spread = float(np.linalg.norm(y - y.mean())) if y.size else 0.0
    return {"rms": float(np.sqrt(np.mean(e ** 2))) if e.size else None,
            "fit_percent": 100.0 * (1.0 - float(np.linalg.norm(e)) / spread) if spread else None,
            "autocorrelation_lag1": (float(np.corrcoef(e[:-1], e[1:])[0, 1])
                                     if e.size > 2 and np.std(e) > 0 else None)}
