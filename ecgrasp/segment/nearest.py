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


class _Grid:
    """The reference points sorted into cells of side ``cell`` (counted from 1, so that the
    neighbour offsets -1..1 stay >= 0), and the query points' cells."""

    def __init__(self, ref: np.ndarray, q: np.ndarray, cell: float) -> None:
        origin = np.minimum(ref.min(axis=0), q.min(axis=0))
        c_ref = np.floor((ref - origin) / cell).astype(np.int64) + 1
        self.c_q = np.floor((q - origin) / cell).astype(np.int64) + 1
        size = np.maximum(c_ref.max(axis=0), self.c_q.max(axis=0)) + 2
        self.strides = np.cumprod(np.concatenate([[1], size[:-1]])).astype(np.int64)
        key = c_ref @ self.strides
        order = np.argsort(key, kind="stable")
        self.keys, self.pts = key[order], ref[order]
        self.q = q

    def offsets(self) -> tuple[np.ndarray, np.ndarray]:
        """(own, around): the query's own cell's offset (1, D) and the other 3^D - 1."""
        dim = self.q.shape[1]
        every = np.array(list(itertools.product((-1, 0, 1), repeat=dim)), dtype=np.int64)
        own = ~every.any(axis=1)
        return every[own], every[~own]

    def min_d2(self, offsets: np.ndarray, which: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(queries, their smallest squared distance) to the reference points in the cells
        ``offsets`` (K, D) from theirs, of the queries ``which`` (indices) that have any
        there; all K cells in one vectorised pass (a loop over them costs more than the
        distances on the passes' small sets)."""
        n_off = len(offsets)
        kq = ((self.c_q[which] @ self.strides)[:, None] + offsets @ self.strides).ravel()
        lo = np.searchsorted(self.keys, kq, side="left")
        cnt = np.searchsorted(self.keys, kq, side="right") - lo
        has = np.flatnonzero(cnt)  # (query, offset) pairs, query-major
        if len(has) == 0:
            return has, np.zeros(0)
        c = cnt[has]
        starts = np.cumsum(c) - c
        # every (query, candidate) pair of these cells, query by query
        qi = np.repeat(which[has // n_off], c)
        ri = np.arange(int(c.sum())) - np.repeat(starts, c) + np.repeat(lo[has], c)
        diff = self.pts[ri] - self.q[qi]
        d2 = diff[:, 0] * diff[:, 0]
        for k in range(1, diff.shape[1]):
            d2 = d2 + diff[:, k] * diff[:, k]
        per_cell = np.minimum.reduceat(d2, starts)
        # the smallest over each query's cells: the runs of ``has`` of one query
        q_of = has // n_off
        first = np.flatnonzero(np.concatenate([[True], q_of[1:] != q_of[:-1]]))
        return which[q_of[first]], np.minimum.reduceat(per_cell, first)


def _checked(reference, query, bound: float, what: str) -> tuple[np.ndarray, np.ndarray]:
    ref = np.asarray(reference, dtype=np.float64)
    q = np.asarray(query, dtype=np.float64)
    if ref.ndim != 2 or q.ndim != 2 or ref.shape[1] != q.shape[1]:
        raise ValueError(f"reference {ref.shape} and query {q.shape} must be (N, D) and (M, D)")
    if not bound >= 0:
        raise ValueError(f"{what} must be >= 0, got {bound}")
    return ref, q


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
    ref, q = _checked(reference, query, upper_bound, "upper_bound")
    out = np.full(len(q), np.inf)
    if len(ref) == 0 or len(q) == 0 or upper_bound == 0:
        return out
    grid = _Grid(ref, q, float(upper_bound))
    best2 = np.full(len(q), np.inf)
    i, d2 = grid.min_d2(np.concatenate(grid.offsets()), np.arange(len(q)))
    best2[i] = d2
    d = np.sqrt(best2)
    return np.where(d < upper_bound, d, np.inf)


def within_distance(reference: np.ndarray, query: np.ndarray, *, distance: float) -> np.ndarray:
    """Which query points have a reference point nearer than ``distance``.

    Exactly ``np.isfinite(nearest_distances(reference, query, upper_bound=distance))``, but a
    query answered in its own cell is not tested on (most queries of the passes are, and the
    cells of dense surfaces hold hundreds of points); the others then in their neighbours.

    Parameters
    ----------
    reference, query : ndarray, (N, D) and (M, D) float
        As :func:`nearest_distances`.
    distance : float
        The bound (≥ 0; 0: none is).

    Returns
    -------
    ndarray, (M,) bool
    """
    ref, q = _checked(reference, query, distance, "distance")
    found = np.zeros(len(q), dtype=bool)
    if len(ref) == 0 or len(q) == 0 or distance == 0:
        return found
    grid = _Grid(ref, q, float(distance))
    own, around = grid.offsets()
    i, d2 = grid.min_d2(own, np.arange(len(q)))
    found[i[np.sqrt(d2) < distance]] = True
    rest = np.flatnonzero(~found)
    if len(rest):
        i, d2 = grid.min_d2(around, rest)
        found[i[np.sqrt(d2) < distance]] = True
    return found
