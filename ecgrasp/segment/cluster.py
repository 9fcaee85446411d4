"""Euclidean clustering on the organized pixel grid.

Two selected pixels that are 8-neighbours in the image are linked when their 3-D points are
closer than a tolerance; the clusters are the connected components of that graph
. Working on the grid instead of a k-d tree makes it linear in the
number of selected pixels, and it separates objects that touch in the image but not in space
(a nearer object's edge in front of a farther one: a depth jump larger than the tolerance).
(the components of the links are found on the runs of linked pixels along the rows; every
array operation is vectorised over the image).
"""

from __future__ import annotations

import numpy as np

from ecgrasp.stats import kth_smallest, sorted_unique

# Right, down, down-right, down-left: with their opposites, the 8-neighbourhood.
_OFFSETS = ((0, 1), (1, 0), (1, 1), (1, -1))


def grid_components(
    points: np.ndarray,
    mask: np.ndarray,
    *,
    tolerance_m: float,
    depth_m: np.ndarray | None = None,
    focal_px: float = 1.0,
    spacing_factor: float = 3.0,
    min_tolerance_m: float = 0.004,
) -> tuple[np.ndarray, int]:
    """Connected components of the selected pixels under the 3-D distance tolerance.

    Parameters
    ----------
    points : ndarray, (H, W, 3) float
        Organized cloud (any metric frame), metres.
    mask : ndarray, (H, W) bool
        Selected pixels (their points must be finite).
    tolerance_m : float
        Neighbouring pixels closer than this in 3-D are linked.
    depth_m, focal_px, spacing_factor, min_tolerance_m
        With the depth image (H, W) and the focal length, the tolerance follows the point
        spacing ``z / f``: ``clip(spacing_factor * z / f, min_tolerance_m, tolerance_m)``, so
        that a close, fine-grained cloud (a RealSense at 0.7 m: 1.1 mm pixels) is cut at gaps
        of a few millimetres while a coarse one (Kinect v2 SD at 1.5 m: 4 mm pixels) still
        holds together.

    Returns
    -------
    labels : ndarray, (H, W) int32
        0 for unselected pixels, else 1..n (arbitrary order).
    n : int
        Number of components.
    """
    h, w = mask.shape
    out = np.zeros((h, w), dtype=np.int32)
    rows = np.flatnonzero(mask.any(axis=1))
    if len(rows) == 0:
        return out, 0
    # work on the bounding box of the selection only (views: planar storage is contiguous
    # along rows already)
    r0, r1 = int(rows[0]), int(rows[-1]) + 1
    cols = np.flatnonzero(mask[r0:r1].any(axis=0))
    c0, c1 = int(cols[0]), int(cols[-1]) + 1
    m = mask[r0:r1, c0:c1]
    coords = []
    for k in range(3):
        c = points[r0:r1, c0:c1, k]
        if c.dtype != np.float32 or c.strides[-1] != 4:
            c = np.ascontiguousarray(c, dtype=np.float32)
        coords.append(c)
    hh, ww = m.shape
    tol2 = np.float32(tolerance_m**2)
    tol2_px = None
    if depth_m is not None and spacing_factor > 0:
        tol_px = np.multiply(
            depth_m[r0:r1, c0:c1], np.float32(spacing_factor / focal_px), dtype=np.float32
        )
        np.maximum(tol_px, np.float32(min_tolerance_m), out=tol_px)
        np.minimum(tol_px, np.float32(tolerance_m), out=tol_px)
        tol2_px = np.multiply(tol_px, tol_px, out=tol_px)
    # each offset compares two shifted views of the grid (slices, no gathers): pixel a and its
    # neighbour b = a + (dy, dx) are linked when both are selected and closer than the tolerance
    links = []
    for dy, dx in _OFFSETS:
        a = (slice(0, hh - dy), slice(max(0, -dx), ww - max(0, dx)))
        b = (slice(dy, hh), slice(max(0, dx), ww - max(0, -dx)))
        d2 = _squared_distance(coords, a, b)
        near = np.less(d2, tol2 if tol2_px is None else tol2_px[a])
        near &= m[a]
        near &= m[b]
        links.append(near)
    labels_box, n = _link_components(m, *links)
    out[r0:r1, c0:c1] = labels_box
    return out, n


def _squared_distance(coords: list[np.ndarray], a: tuple, b: tuple) -> np.ndarray:
    """float32 ``(dx*dx + dy*dy) + dz*dz`` between two shifted views ``a`` and ``b`` of the
    (h, w) float32 coordinate planes (cv2's arithmetic: the same IEEE operations as numpy's,
    in fewer passes)."""
    if coords[0][a].size == 0:
        return np.zeros(coords[0][a].shape, dtype=np.float32)
    import cv2

    d = cv2.subtract(coords[0][a], coords[0][b])
    d2 = cv2.multiply(d, d)
    for c in coords[1:]:
        cv2.subtract(c[a], c[b], dst=d)
        cv2.multiply(d, d, dst=d)
        cv2.add(d2, d, dst=d2)
    return d2


def _link_components(
    m: np.ndarray,
    right: np.ndarray,
    down: np.ndarray,
    down_right: np.ndarray,
    down_left: np.ndarray,
) -> tuple[np.ndarray, int]:
    """Connected components of the pixels ``m`` (h, w) under the links to their right (h, w-1),
    down (h-1, w), down-right and down-left (h-1, w-1) neighbours, numbered 1..n in the raster
    order of their first pixel (as ``scipy.sparse.csgraph.connected_components`` on the pixels
    in raster order numbers them).

    The pixels joined by right links form runs along the rows; the other links join runs, and
    the runs' components are found by :func:`_join_labels` (a few thousand runs instead of
    the pixels).
    """
    hh, ww = m.shape
    # runs: maximal chains of right links, numbered 1..R in raster order (0 off the selection)
    start = m.copy()
    start[:, 1:] &= ~right
    run = np.cumsum(start.ravel(), dtype=np.int32).reshape(hh, ww)
    n_runs = int(run[-1, -1]) if run.size else 0
    if n_runs == 0:
        return np.zeros((hh, ww), dtype=np.int32), 0
    np.multiply(run, m, out=run)
    pa, pb = [np.zeros(0, np.int32)], [np.zeros(0, np.int32)]
    if hh > 1:
        # a link whose left neighbour links the same two runs adds nothing: left out
        top, bot = right[:-1], right[1:]
        d = down.copy()
        d[:, 1:] &= ~(down[:, :-1] & top & bot)
        dr = down_right.copy()
        dr[:, 1:] &= ~(down_right[:, :-1] & top[:, :-1] & bot[:, 1:])
        dl = down_left.copy()
        dl[:, 1:] &= ~(down_left[:, :-1] & top[:, 1:] & bot[:, :-1])
        for a, b, link in (
            (run[:-1, :], run[1:, :], d),
            (run[:-1, :-1], run[1:, 1:], dr),
            (run[:-1, 1:], run[1:, :-1], dl),
        ):
            pa.append(a[link])
            pb.append(b[link])
    pa, pb = np.concatenate(pa), np.concatenate(pb)
    root = _join_labels(n_runs + 1, pa, pb) if len(pa) else np.arange(n_runs + 1)
    # a component's representative is its smallest run: the raster order of the components'
    # first pixels is the order of their representatives
    reps = root[1:] == np.arange(1, n_runs + 1)
    n = int(np.count_nonzero(reps))
    rank = np.zeros(n_runs + 1, dtype=np.int32)
    rank[1:][reps] = np.arange(1, n + 1, dtype=np.int32)
    return rank[root].take(run), n


def _join_labels(k: int, pa: np.ndarray, pb: np.ndarray) -> np.ndarray:
    """(k,) representative (smallest member) of each label 0..k-1 once labels ``pa[i]`` and
    ``pb[i]`` are joined."""
    root = np.arange(k)
    while True:
        ra, rb = root[pa], root[pb]
        diff = ra != rb
        if not diff.any():
            return root
        ra, rb = ra[diff], rb[diff]
        np.minimum.at(root, np.maximum(ra, rb), np.minimum(ra, rb))
        while True:  # path compression: every label points at its root
            nxt = root[root]
            if np.array_equal(nxt, root):
                break
            root = nxt


def relabel_by_size(
    labels: np.ndarray, *, min_points: int, max_points: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Keep components with ``min_points ≤ size ≤ max_points``, renumbered 1..k by size.

    Parameters
    ----------
    labels : ndarray, (H, W) int
        Component labels, 0 = none.

    Returns
    -------
    labels : ndarray, (H, W) int32
        Kept components numbered from the largest (1) down; dropped pixels are 0.
    sizes : ndarray, (k,) int64
        Pixel count of each kept component (``sizes[i]`` for label ``i + 1``).
    """
    counts = np.bincount(labels.ravel())
    counts[0] = 0
    keep = counts >= max(1, min_points)
    if max_points is not None:
        keep &= counts <= max_points
    keep[0] = False
    order = np.flatnonzero(keep)
    order = order[np.argsort(-counts[order], kind="stable")]
    lut = np.zeros(len(counts), dtype=np.int32)
    lut[order] = np.arange(1, len(order) + 1, dtype=np.int32)
    return lut.take(labels), counts[order]  # (take: 2x faster than lut[labels])


def _argsort_labels(lab: np.ndarray, n: int) -> np.ndarray:
    """Stable argsort of labels 1..n (a radix sort on 16 bits when n fits)."""
    if n < 32767:
        return np.argsort(lab.astype(np.int16), kind="stable")
    return np.argsort(lab, kind="stable")


class UnionFind:
    """Disjoint sets over 0..n-1 whose representative is always the smallest member."""

    def __init__(self, n: int) -> None:
        self.parent = np.arange(n)

    def root(self, i: int) -> int:
        parent = self.parent
        while parent[i] != i:
            parent[i] = parent[parent[i]]  # path halving
            i = parent[i]
        return int(i)

    def union(self, i: int, j: int) -> None:
        ri, rj = self.root(i), self.root(j)
        if ri != rj:
            self.parent[max(ri, rj)] = min(ri, rj)

    def roots(self) -> np.ndarray:
        """(n,) int: each member's representative."""
        return np.array([self.root(i) for i in range(len(self.parent))], dtype=np.int64)


def merge_by_roots(
    labels: np.ndarray, roots: np.ndarray, *, sizes_px: np.ndarray | None = None
) -> tuple[np.ndarray, int]:
    """Relabel clusters 1..n so that cluster i+1 takes the label of its group ``roots[i]``,
    renumbered 1..k by decreasing size; unchanged (as int32) when every group is a singleton.
    ``sizes_px`` (n,), when the caller has them: the pixel counts of clusters 1..n (e.g.
    ``np.diff(runs.bounds)`` of their :func:`label_runs`), else they are counted here."""
    n = len(roots)
    if len(sorted_unique(roots)) == n:
        return labels.astype(np.int32), n
    lut = np.zeros(n + 1, dtype=np.int32)
    lut[1:] = roots + 1
    # ``relabel_by_size(lut[labels], min_points=1)`` with one pass over the image: the group
    # sizes are sums of the cluster sizes, the two lookups are composed
    if sizes_px is None:
        sizes_px = np.bincount(labels.ravel(), minlength=n + 1)[1 : n + 1]
    sizes = np.bincount(lut[1:], weights=sizes_px, minlength=n + 1).astype(np.int64)
    sizes[0] = 0
    order = np.flatnonzero(sizes >= 1)
    order = order[np.argsort(-sizes[order], kind="stable")]
    lut2 = np.zeros(n + 1, dtype=np.int32)
    lut2[order] = np.arange(1, len(order) + 1, dtype=np.int32)
    return lut2[lut].take(labels), len(order)


def pixels_by_label(labels: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Flat pixel indices grouped by label: cluster k (1-based) is ``order[bounds[k-1]:bounds[k]]``.

    Parameters
    ----------
    labels : ndarray, (H, W) int
        Clusters 1..n (0 = none).

    Returns
    -------
    order : ndarray, (M,) int
        Indices into ``labels.ravel()`` of the labelled pixels, sorted by label (stable).
    bounds : ndarray, (n + 1,) int
        Start of each label's run in ``order`` (and its end).
    """
    flat = labels.ravel()
    pix = np.flatnonzero(flat != 0)  # (a bool array: 3-4x faster than on the labels)
    lab = flat[pix]
    order = pix[_argsort_labels(lab, n)]
    if len(lab) and lab.min() > 0:
        # the start of label k is the count of labels below k (what a search of the sorted
        # labels finds, without gathering them)
        bounds = np.zeros(n + 1, dtype=np.intp)
        np.cumsum(np.bincount(lab, minlength=n + 1)[1 : n + 1], out=bounds[1:])
        return order, bounds
    return order, np.searchsorted(flat[order], np.arange(1, n + 2))


def top_height(z_m: np.ndarray) -> float:
    """A cluster's top: the 97.5th percentile (by rank) of its heights ``z_m`` (N,), metres."""
    kq = len(z_m) - 1 - int(0.025 * len(z_m))
    return kth_smallest(z_m, kq)  # (the same rank: a selection)
