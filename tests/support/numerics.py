"""Numerical references the tests share."""

from __future__ import annotations

import numpy as np


def central_differences(value, y: np.ndarray, a: float, step: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """(d value / d y, d value / d a) of ``value(y, a)`` by central differences of width 2 step: the reference of
    the continuation's exact Jacobians (tests/runtime/traffic/test_phase.py, tests/runtime/law/test_phase.py)."""
    y = np.asarray(y, dtype=float)
    numeric = np.empty((len(value(y, a)), len(y)))
    for j in range(len(y)):
        dy = np.zeros(len(y))
        dy[j] = step
        numeric[:, j] = (value(y + dy, a) - value(y - dy, a)) / (2 * step)
    return numeric, (value(y, a + step) - value(y, a - step)) / (2 * step)
