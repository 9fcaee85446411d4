"""The table's noise as a function of depth: how far its own readings stray off the plane.

A camera's depth noise grows with the distance (a stereo camera's as z², a time-of-flight
camera's more slowly), so one number for the whole table (the plane's RMS) is too small for its
far end: there the noise's own bumps, correlated over a stereo camera's matching window, rise
a centimetre off the plane and cluster. The estimate here is the robust σ of the free table
readings' heights in bins of equal count along the depth.
"""

from __future__ import annotations

import numpy as np

from ecgrasp.stats import median, robust_sigma


def noise_by_depth(
    depth_m: np.ndarray,
    heights_m: np.ndarray,
    free: np.ndarray,
    *,
    bins: int = 6,
    stride: int = 4,
    max_height_m: float = 0.03,
) -> tuple[np.ndarray, np.ndarray]:
    """The table's noise σ at a few depths.

    Parameters
    ----------
    depth_m, heights_m : ndarray, (H, W) float
        Camera-frame depth and height above the table plane, metres (NaN = no reading).
    free : ndarray, (H, W) bool
        The readings that may be the table's (in no cluster).
    bins : int
        Bins of equal count along the depth.
    stride : int
        Every ``stride``-th row and column is read (the estimate needs thousands, not all).
    max_height_m : float
        Readings farther off the plane than this are not the table's.

    Returns
    -------
    (depths (B,), sigmas (B,)) float64
        Each bin's median depth and the robust σ of its heights, metres, depths ascending;
        both empty when fewer than 50 readings a bin are free.
    """
    z = depth_m[::stride, ::stride]
    h = heights_m[::stride, ::stride]
    with np.errstate(invalid="ignore"):
        sel = free[::stride, ::stride] & np.isfinite(h) & (np.abs(h) < max_height_m)
    z, h = z[sel], h[sel].astype(np.float64)
    if len(z) < 50 * bins:
        return np.zeros(0), np.zeros(0)
    order = np.argsort(z, kind="stable")
    parts = np.array_split(order, bins)
    mids = np.array([median(z[i]) for i in parts], dtype=np.float64)
    sigmas = np.array([robust_sigma(h[i]) for i in parts])
    return mids, sigmas


def noise_at(depth_m: np.ndarray, mids: np.ndarray, sigmas: np.ndarray) -> np.ndarray:
    """The table's noise σ (m) at ``depth_m`` (any shape): linear between the bins' depths,
    the nearest bin's beyond them; 0 without bins."""
    if len(mids) == 0:
        return np.zeros(np.shape(depth_m))
    return np.interp(depth_m, mids, sigmas)
