"""Figures over runs: the mean and standard deviation the tables print."""

from __future__ import annotations

import math

import numpy as np


def mean_std(values: list[float | None]) -> tuple[float | None, float | None]:
    """Mean and standard deviation (``ddof=1``; 0 for one value) of the values present
    (``None`` and NaN left out); ``(None, None)`` when none is.
    """
    present = [v for v in values if v is not None and not math.isnan(v)]
    if not present:
        return None, None
    std = float(np.std(present, ddof=1)) if len(present) > 1 else 0.0
    return float(np.mean(present)), std
