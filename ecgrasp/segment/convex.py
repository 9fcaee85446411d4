"""How deep points lie inside a convex polygon (a footprint's hull in the table plane)."""

from __future__ import annotations

import numpy as np


def inside_depth(hull: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """How deep (metres) points lie inside a convex polygon: the distance to its border inside
    (exact), minus the largest distance past one of its edges outside (at most the true
    distance: a point beyond a corner counts as nearer).

    Parameters
    ----------
    hull : ndarray, (K, 1, 2) or (K, 2) float
        The polygon's vertices in order (``cv2.convexHull``).
    xy : ndarray, (M, 2) float

    Returns
    -------
    ndarray, (M,) float64
    """
    v = np.asarray(hull, dtype=np.float64).reshape(-1, 2)
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    if len(v) < 3:
        return np.full(len(xy), -np.inf)
    nxt = np.concatenate([v[1:], v[:1]])  # np.roll(v, -1, axis=0)
    edge = nxt - v
    length = np.hypot(edge[:, 0], edge[:, 1])
    keep = length > 0
    v, edge, length = v[keep], edge[keep], length[keep]
    # the normal on the polygon's inner side, whichever way its vertices turn
    normal = np.stack([-edge[:, 1], edge[:, 0]], axis=1) / length[:, None]
    nxt = np.concatenate([v[1:], v[:1]])
    area2 = np.sum(v[:, 0] * nxt[:, 1] - nxt[:, 0] * v[:, 1])
    if area2 < 0:
        normal = -normal
    # (M, K) signed distances in chunks of at most ~1e6 (no large temporaries)
    offset = (v * normal).sum(axis=1)
    out = np.empty(len(xy))
    rows = max(1, 1_000_000 // len(v))
    for a in range(0, len(xy), rows):
        out[a : a + rows] = (xy[a : a + rows] @ normal.T - offset).min(axis=1)
    return out
