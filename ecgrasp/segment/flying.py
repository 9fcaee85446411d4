"""Mixed ("flying") pixels: readings at a depth edge that average the two sides of it."""

from __future__ import annotations

import numpy as np


def flying_pixels(depth_m: np.ndarray, *, edge_m: float = 0.015, share: float = 0.25) -> np.ndarray:
    """Mixed ("flying") pixels at depth edges: readings between the two surfaces of an edge.

    A time-of-flight pixel straddling the rim of a near object and a far one reads a depth in
    between; a chain of them can bridge the gap between two objects standing a centimetre
    apart. A pixel is flying when, along one of the four directions through it, its two
    neighbours differ by more than ``edge_m`` (an edge) and its own depth lies between them,
    at least ``share`` of that difference away from both.

    Parameters
    ----------
    depth_m : ndarray, (H, W) float
        Depth in metres, NaN = no reading.

    Returns
    -------
    ndarray, (H, W) bool
    """
    z = np.ascontiguousarray(depth_m, dtype=np.float32)
    h, w = z.shape
    out = np.zeros((h, w), dtype=bool)
    if h < 3 or w < 3:
        return out
    zf = z.ravel()
    n = h * w
    # centre pixels as flat indices p in [w + 1, n - w - 1) (every neighbour p + o is in the
    # image); those on the left and right borders are masked out
    span = slice(w + 1, n - w - 1)
    inner = np.zeros((h, w), dtype=bool)
    inner[1:-1, 1:-1] = True
    inner = inner.ravel()[span]
    jump = np.empty(n - 2 * w - 2, dtype=np.float32)
    with np.errstate(invalid="ignore"):
        # the flat offsets of the two neighbours along each direction
        for oa, ob in ((-1, 1), (-w, w), (-w - 1, w + 1), (-w + 1, w - 1)):
            np.subtract(zf[w + 1 + ob : n - w - 1 + ob], zf[w + 1 + oa : n - w - 1 + oa], out=jump)
            np.abs(jump, out=jump)
            # the rest only at the edges (few pixels), in the same float32 arithmetic
            edge = jump > edge_m
            edge &= inner
            e = np.flatnonzero(edge)
            if len(e) == 0:
                continue
            pc = e + (w + 1)
            av, bv, cv = zf[pc + oa], zf[pc + ob], zf[pc]
            margin = share * jump[e]
            lo = np.minimum(av, bv)
            hi = np.maximum(av, bv)
            hit = (cv > lo + margin) & (cv < hi - margin)
            out.ravel()[pc[hit]] = True
    return out
