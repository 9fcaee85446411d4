"""Distances to the nearest of a set of points, within a bound (what a k-d tree query gives).

In numpy, so that segmenting a frame does not import ``scipy.spatial``: importing it costs a
cold ``ecgrasp place`` 0.2-0.5 s here, more than the plan itself. The queries of the
segmentation passes are all bounded (is there a point of the other cluster within 6 mm, 2 cm?),
which a grid of cells as large as the bound answers exactly: a point's neighbours within the
bound lie in its own cell or one of the 3^D around it. The reference points are sorted by cell;
each query point looks up the 3^D cells' runs and takes the smallest distance among them.
"""

from __future__ import annotations

import itertools

import numpy as np


def nearest_distances(
    reference: np.ndarray, query: np.ndarray, *, upper_bound: float
) -> np.ndarray:
    """Distance from each query point to its nearest reference point, when below a bound.

    Parameters
    ----------
    reference : ndarray, (N, D) float
        The points to search (D = 1, 2 or 3; any frame, metres).
    query : ndarray, (M, D) float
        The points to measure from, in the same frame.
    upper_bound : float
        Only distances strictly below this are returned (≥ 0; 0 returns none).

    Returns
    -------
    ndarray, (M,) float64
        The Euclidean distance (the square root of the sum of the squared coordinate
        differences, as ``scipy.spatial.cKDTree.query(query, k=1, distance_upper_bound=...)``
        gives it), +inf where no reference point is nearer than ``upper_bound``.
    """
    ref = np.asarray(reference, dtype=np.float64)
    q = np.asarray(query, dtype=np.float64)
    if ref.ndim != 2 or q.ndim != 2 or ref.shape[1] != q.shape[1]:
        raise ValueError(f"reference {ref.shape} and query {q.shape} must be (N, D) and (M, D)")
    if not upper_bound >= 0:
        raise ValueError(f"upper_bound must be >= 0, got {upper_bound}")
    m, dim = q.shape
    out = np.full(m, np.inf)
    if len(ref) == 0 or m == 0 or upper_bound == 0:
        return out
    cell = float(upper_bound)
    origin = np.minimum(ref.min(axis=0), q.min(axis=0))
    # cells counted from 1, so that the neighbour offsets -1..1 stay >= 0
    c_ref = np.floor((ref - origin) / cell).astype(np.int64) + 1
    c_q = np.floor((q - origin) / cell).astype(np.int64) + 1
    size = np.maximum(c_ref.max(axis=0), c_q.max(axis=0)) + 2
    strides = np.cumprod(np.concatenate([[1], size[:-1]])).astype(np.int64)
    key = c_ref @ strides
    order = np.argsort(key, kind="stable")
    keys, pts = key[order], ref[order]
    best2 = np.full(m, np.inf)
    for off in itertools.product((-1, 0, 1), repeat=dim):
        kq = (c_q + np.asarray(off, dtype=np.int64)) @ strides
        lo = np.searchsorted(keys, kq, side="left")
        cnt = np.searchsorted(keys, kq, side="right") - lo
        has = np.flatnonzero(cnt)
        if len(has) == 0:
            continue
        c = cnt[has]
        starts = np.cumsum(c) - c
        # every (query, candidate) pair of these cells, query by query
        qi = np.repeat(has, c)
        ri = np.arange(int(c.sum())) - np.repeat(starts, c) + np.repeat(lo[has], c)
        diff = pts[ri] - q[qi]
        d2 = diff[:, 0] * diff[:, 0]
        for k in range(1, dim):
            d2 = d2 + diff[:, k] * diff[:, k]
        best2[has] = np.minimum(best2[has], np.minimum.reduceat(d2, starts))
    d = np.sqrt(best2)
    return np.where(d < upper_bound, d, np.inf)
