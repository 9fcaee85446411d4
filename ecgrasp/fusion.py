"""Temporal fusion of depth frames of a static scene (``ecgrasp place --fuse K``).

A time-of-flight camera's depth noise is independent from frame to frame, while the scene of a
tabletop log is static: the per-pixel median of K frames cuts the noise (σ/√K·√(π/2) for the
median of Gaussian noise) and removes flying pixels and dropouts that appear in a minority of
the frames.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def valid_fraction(depth_m: np.ndarray) -> float:
    """Share of pixels with a reading (finite and > 0) in a (H, W) depth image."""
    d = np.asarray(depth_m)
    return float(np.count_nonzero(np.isfinite(d) & (d > 0)) / max(d.size, 1))


def fuse_depth(depths_m: Sequence[np.ndarray], *, min_valid_share: float = 0.5) -> np.ndarray:
    """Per-pixel median of several depth images of one static scene.

    Parameters
    ----------
    depths_m : sequence of ndarray, each (H, W) float
        Depth in metres, NaN or 0 = no reading, all of one shape.
    min_valid_share : float
        A pixel gets a fused value only if at least this share of the frames read it; a reading
        seen in fewer frames (a flying pixel, a dropout's neighbour) is dropped.

    Returns
    -------
    ndarray, (H, W) float32
        The fused depth, NaN where too few frames had a reading.
    """
    if len(depths_m) == 0:
        raise ValueError("fuse_depth needs at least one depth image")
    shapes = {np.shape(d) for d in depths_m}
    if len(shapes) != 1:
        raise ValueError(f"depth images to fuse differ in shape: {sorted(shapes)}")
    if len(depths_m) == 1:
        d = np.asarray(depths_m[0], dtype=np.float32)
        return np.where(d > 0, d, np.nan).astype(np.float32)
    stack = np.stack([np.asarray(d, dtype=np.float32) for d in depths_m])
    stack[~(stack > 0)] = np.nan  # 0, negative and NaN are "no reading"
    n_valid = np.count_nonzero(np.isfinite(stack), axis=0)
    # sort along time (NaN last), then take the median of the first n_valid entries per pixel
    stack.sort(axis=0)
    k = len(depths_m)
    lo = np.clip((n_valid - 1) // 2, 0, k - 1)
    hi = np.clip(n_valid // 2, 0, k - 1)
    rows = np.arange(stack.shape[1])[:, None]
    cols = np.arange(stack.shape[2])[None, :]
    fused = 0.5 * (stack[lo, rows, cols] + stack[hi, rows, cols])
    fused[n_valid < max(1, int(np.ceil(min_valid_share * k)))] = np.nan
    return fused.astype(np.float32)
