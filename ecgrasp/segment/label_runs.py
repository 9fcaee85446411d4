"""The clusters' pixels grouped by label, with their table-frame coordinates and footprint
boxes: what the merge passes share while the labels stay the same (``label_runs``), and
regroup after a merge (``merged_runs``) instead of sorting again."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ecgrasp.segment.cluster import pixels_by_label, top_height


class LabelRuns(NamedTuple):
    """Every cluster's points grouped by cluster (:func:`label_runs`)."""

    bounds: np.ndarray  # (n + 1,) int: cluster k (0-based) is run bounds[k]:bounds[k + 1]
    x: np.ndarray  # (M,) float32, table frame, metres, grouped by cluster
    y: np.ndarray
    z: np.ndarray
    boxes: np.ndarray  # (n, 4) float64: xmin, ymin, xmax, ymax of each cluster
    # what :meth:`top` and :meth:`hull_mm` found, kept for the next step that asks (the
    # merge steps share one LabelRuns while the labels stay the same)
    cache: dict
    # (M,) int: the flat index (in the labels' image) of each point, grouped by cluster, in
    # raster order within each (:func:`merged_runs` regroups them after a merge)
    order: np.ndarray | None = None

    def top(self, k: int) -> float:
        """97.5th percentile (by rank) of cluster k's heights, metres."""
        key = ("top", k)
        if key not in self.cache:
            self.cache[key] = top_height(self.z[self.bounds[k] : self.bounds[k + 1]])
        return self.cache[key]

    def hull_mm(self, k: int, *, max_points: int = 4000) -> np.ndarray:
        """Convex hull of cluster k's (x, y) in millimetres ((K, 1, 2) float32, for cv2; of
        every s-th point of a cluster larger than ``max_points``: it lies within a point
        spacing or two of the full one). Do not write into it: it is cached."""
        import cv2

        key = ("hull", k, max_points)
        if key not in self.cache:
            sl = slice(self.bounds[k], self.bounds[k + 1], max(1, -(-self.size(k) // max_points)))
            xy = np.stack([self.x[sl], self.y[sl]], axis=1) * np.float32(1000.0)
            self.cache[key] = cv2.convexHull(xy)
        return self.cache[key]

    def size(self, k: int) -> int:
        return int(self.bounds[k + 1] - self.bounds[k])

    def box_gaps(self) -> np.ndarray:
        """(n, n) float64: gap between every two clusters' boxes (the larger of the x and y
        gaps; negative where they overlap), metres."""
        b = self.boxes
        gx = np.maximum(b[:, None, 0] - b[None, :, 2], b[None, :, 0] - b[:, None, 2])
        gy = np.maximum(b[:, None, 1] - b[None, :, 3], b[None, :, 1] - b[:, None, 3])
        return np.maximum(gx, gy)


def label_runs(labels: np.ndarray, points_table: np.ndarray) -> LabelRuns | None:
    """The points of clusters 1..n grouped by cluster, with their boxes in the table plane.

    Parameters
    ----------
    labels : ndarray, (H, W) int
        Clusters 1..n (0 = none).
    points_table : ndarray, (H, W, 3) float
        Organized cloud in the table frame, metres.

    Returns
    -------
    LabelRuns or None
        None when there are fewer than two clusters or a label has no pixels (nothing to
        merge).
    """
    n = int(labels.max()) if labels.size else 0
    if n < 2:
        return None
    order, bounds = pixels_by_label(labels, n)
    starts = bounds[:-1]
    if np.any(bounds[1:] == starts):  # a label without pixels: reduceat needs non-empty runs
        return None
    x, y, z = (points_table[..., c].ravel()[order].astype(np.float32, copy=False) for c in range(3))
    return LabelRuns(bounds, x, y, z, _boxes(x, y, starts), {}, order)


def _boxes(x: np.ndarray, y: np.ndarray, starts: np.ndarray) -> np.ndarray:
    return np.c_[
        np.minimum.reduceat(x, starts),
        np.minimum.reduceat(y, starts),
        np.maximum.reduceat(x, starts),
        np.maximum.reduceat(y, starts),
    ].astype(np.float64)


def merged_runs(runs: LabelRuns | None, old: np.ndarray, new: np.ndarray) -> LabelRuns | None:
    """:func:`label_runs` of the labels ``new`` from the runs of the labels ``old`` when ``new``
    only merges and renumbers ``old``'s clusters (``new == lut[old]`` for a table ``lut`` that
    keeps the background and every cluster): the same arrays, gathered from the old runs
    instead of the image (a merged cluster's points in raster order again), with the cached
    tops and hulls of the clusters that stay as they were. None when ``new`` is not such a
    relabelling of ``old`` (or ``runs`` is None): then call :func:`label_runs`.

    Parameters
    ----------
    runs : LabelRuns or None
        ``label_runs(old, points_table)``.
    old, new : ndarray, (H, W) int
        Clusters 1..n and 1..k (0 = none), of one image.
    """
    if runs is None or runs.order is None or old.shape != new.shape:
        return None
    n = len(runs.boxes)
    bounds, order = runs.bounds, runs.order
    lut = np.zeros(n + 1, dtype=np.int64)
    lut[1:] = new.ravel()[order[bounds[:-1]]]  # each cluster's label in new, at its first pixel
    k = int(lut.max())
    if lut.min() < 0:
        return None
    members = np.bincount(lut[1:], minlength=k + 1)
    if k < 2 or members[0] or not members[1:].all():
        return None  # a cluster lost, or fewer than two left: label_runs decides
    sizes = np.diff(bounds)
    # new == lut[old]: on old's pixels each its cluster's new label, and nothing elsewhere
    if np.count_nonzero(new) != len(order) or not np.array_equal(
        new.ravel()[order], np.repeat(lut[1:].astype(new.dtype), sizes)
    ):
        return None
    new_sizes = np.bincount(lut[1:], weights=sizes, minlength=k + 1)[1:].astype(np.int64)
    new_bounds = np.zeros(k + 1, dtype=bounds.dtype)
    np.cumsum(new_sizes, out=new_bounds[1:])
    # the old clusters of each new one, in their order
    by_new = np.argsort(lut[1:], kind="stable")
    first = np.searchsorted(lut[1:][by_new], np.arange(1, k + 2))
    parts_o, parts_x, parts_y, parts_z = [], [], [], []
    kept = {}  # old index -> new index of the clusters that stay as they were
    for j in range(k):
        olds = by_new[first[j] : first[j + 1]]
        sl = [slice(bounds[i], bounds[i + 1]) for i in olds]
        if len(olds) == 1:
            kept[int(olds[0])] = j
            parts_o.append(order[sl[0]])
            parts_x.append(runs.x[sl[0]])
            parts_y.append(runs.y[sl[0]])
            parts_z.append(runs.z[sl[0]])
            continue
        o = np.concatenate([order[s] for s in sl])
        srt = np.argsort(o, kind="stable")  # raster order (the indices are distinct)
        parts_o.append(o[srt])
        parts_x.append(np.concatenate([runs.x[s] for s in sl])[srt])
        parts_y.append(np.concatenate([runs.y[s] for s in sl])[srt])
        parts_z.append(np.concatenate([runs.z[s] for s in sl])[srt])
    # the same points: the same tops and hulls
    cache = {(key[0], kept[key[1]], *key[2:]): v for key, v in runs.cache.items() if key[1] in kept}
    x, y, z = np.concatenate(parts_x), np.concatenate(parts_y), np.concatenate(parts_z)
    boxes = _boxes(x, y, new_bounds[:-1])
    return LabelRuns(new_bounds, x, y, z, boxes, cache, np.concatenate(parts_o))
