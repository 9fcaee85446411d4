"""The algebraic (Kasa) least-squares circle through points in a plane."""

from __future__ import annotations

import numpy as np


def kasa_circle(xy: np.ndarray) -> tuple[np.ndarray, float]:
    """Algebraic (Kasa) least-squares circle through (N, 2) points: centre (2,), radius (the
    points' units). Solves ``[2 x, 2 y, 1] (cx, cy, r^2 - |c|^2) = x^2 + y^2``."""
    A = np.c_[2.0 * xy, np.ones(len(xy))]
    b = (xy * xy).sum(axis=1)
    s = np.linalg.lstsq(A, b, rcond=None)[0]
    c = s[:2]
    return c, float(np.sqrt(max(s[2] + c @ c, 0.0)))
