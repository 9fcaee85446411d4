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

from typing import NamedTuple

import numpy as np

from ecgrasp.segment.label_boxes import find_objects
from ecgrasp.segment.nearest import nearest_distances, within_distance
from ecgrasp.stats import kth_smallest, median, percentile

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
    if len(np.unique(roots)) == n:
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


def merge_overlapping(
    labels: np.ndarray,
    points_table: np.ndarray,
    *,
    min_overlap: float = 0.25,
    runs: LabelRuns | None = None,
) -> tuple[np.ndarray, int]:
    """Merge clusters whose footprints overlap when projected vertically onto the table.

    Two objects standing on a table do not overlap in the table plane, but the parts of one
    object the camera sees can be disconnected in the image (an object seen through the
    handle of a mug, a pen in front of a box splitting it) while projecting onto one
    footprint. (The outer front wall of a bowl and its inside, cut apart by a rim without depth
    readings, only touch in projection and stay two clusters.) Clusters ``i`` and ``j`` merge
    when the convex hulls of their (x, y) points intersect by at least ``min_overlap`` of the
    smaller hull's area.

    Parameters
    ----------
    labels : ndarray, (H, W) int
        Clusters 1..n (0 = none), numbered by decreasing size.
    points_table : ndarray, (H, W, 3) float
        Organized cloud in the table frame, metres.
    runs : LabelRuns, optional
        :func:`label_runs` of these very labels and points, when the caller has it (None: it
        is computed here).

    Returns
    -------
    labels : ndarray, (H, W) int32
        Merged clusters renumbered 1..k by decreasing size.
    k : int
    """
    import cv2

    runs = runs if runs is not None else label_runs(labels, points_table)
    if runs is None:
        return labels.astype(np.int32), int(labels.max()) if labels.size else 0
    n = len(runs.boxes)
    # hulls only for the clusters whose boxes meet another's (the exact test needs them)
    hulls: dict[int, tuple[np.ndarray, float]] = {}

    def hull_of(k: int) -> tuple[np.ndarray, float]:
        if k not in hulls:
            hull = runs.hull_mm(k)
            hulls[k] = (hull, float(cv2.contourArea(hull)))
        return hulls[k]

    groups = UnionFind(n)

    # the pairs (i < j, in row order) whose boxes meet, all tested at once
    b = runs.boxes
    apart = (b[:, None, 0] > b[None, :, 2]) | (b[None, :, 0] > b[:, None, 2])
    apart |= (b[:, None, 1] > b[None, :, 3]) | (b[None, :, 1] > b[:, None, 3])
    for i, j in zip(*np.nonzero(np.triu(~apart, k=1)), strict=True):
        i, j = int(i), int(j)
        hi, ai = hull_of(i)
        hj, aj = hull_of(j)
        small = min(ai, aj)
        if small <= 0:
            continue
        inter, _ = cv2.intersectConvexConvex(hi, hj)
        if inter >= min_overlap * small:
            groups.union(i, j)
    return merge_by_roots(labels, groups.roots(), sizes_px=np.diff(runs.bounds))


def sparse_clusters(
    points_table: np.ndarray,
    leftover: np.ndarray,
    taken: np.ndarray,
    *,
    cell_m: float = 0.01,
    min_cell_points: int = 2,
    min_points: int = 40,
    min_median_height_m: float = 0.02,
    min_taken_cell_points: int = 2,
) -> tuple[np.ndarray, int]:
    """Second pass for objects whose depth is too sparse and noisy to link pixel by pixel.

    A dark object seen by a time-of-flight camera returns few, noisy readings: its pixels do
    not touch each other on the image grid and the first pass shreds it into specks. Here the
    pixels left over are binned on a ``cell_m`` grid in the table plane; cells with at least
    ``min_cell_points`` points (the table's own noise above the height threshold is far
    sparser) are grouped 8-connected, and a group of at least ``min_points`` points, half of
    them at least ``min_median_height_m`` high, that does not touch a cell of an object already
    found is a new object.

    Parameters
    ----------
    points_table : ndarray, (H, W, 3) float
        Organized cloud in the table frame, metres.
    leftover : ndarray, (H, W) bool
        Pass-through pixels no object took.
    taken : ndarray, (H, W) bool
        Pixels of the objects already found.

    Returns
    -------
    labels : ndarray, (H, W) int32
        New objects 1..k on the leftover pixels (0 elsewhere).
    k : int
    """
    import cv2

    h, w = leftover.shape
    out = np.zeros((h, w), dtype=np.int32)
    idx = np.flatnonzero(leftover.ravel())
    if len(idx) < min_points:
        return out, 0
    x = points_table[..., 0].ravel()
    y = points_table[..., 1].ravel()
    z = points_table[..., 2].ravel()
    tk = np.flatnonzero(taken.ravel())
    xl, yl = x[idx], y[idx]
    xt, yt = x[tk], y[tk]
    # the grid spans the leftover and the taken points (extremes of each, no concatenation)
    x_lo, x_hi, y_lo, y_hi = xl.min(), xl.max(), yl.min(), yl.max()
    if len(tk):
        x_lo, x_hi = np.minimum(x_lo, xt.min()), np.maximum(x_hi, xt.max())
        y_lo, y_hi = np.minimum(y_lo, yt.min()), np.maximum(y_hi, yt.max())
    x0, y0 = float(x_lo), float(y_lo)
    ci = ((xl - x0) / cell_m).astype(np.int64)
    cj = ((yl - y0) / cell_m).astype(np.int64)
    nx = int((x_hi - x0) / cell_m) + 1
    ny = int((y_hi - y0) / cell_m) + 1
    if nx * ny > 25_000_000:
        return out, 0
    cell = cj * nx + ci
    counts = np.bincount(cell, minlength=nx * ny).reshape(ny, nx)
    occ = (counts >= min_cell_points).astype(np.uint8)
    busy = np.zeros((ny, nx), dtype=np.uint8)
    if len(tk):
        ti = ((xt - x0) / cell_m).astype(np.int64)
        tj = ((yt - y0) / cell_m).astype(np.int64)
        # a cell is busy with at least ``min_taken_cell_points`` points of found objects: a
        # stray pixel of the dark object linked to its neighbour does not block it
        taken_counts = np.bincount(tj * nx + ti, minlength=nx * ny).reshape(ny, nx)
        busy[taken_counts >= min_taken_cell_points] = 1
        busy = cv2.dilate(busy, np.ones((3, 3), np.uint8))
    k, comp = cv2.connectedComponents(occ, connectivity=8, ltype=cv2.CV_32S)
    if k <= 1:
        return out, 0
    # most of the points well above the table: the leftovers also hold the table's noise and
    # low clutter, which a real object's sparse returns are not
    point_comp = comp.ravel()[cell]
    high = z[idx] >= min_median_height_m
    high_per = np.bincount(point_comp, weights=high.astype(np.float64), minlength=k)
    # points per group (the sum of its cells' counts)
    all_per = np.bincount(point_comp, minlength=k)
    touching = np.zeros(k, dtype=bool)
    touching[comp.ravel()[np.flatnonzero(busy.ravel())]] = True
    good = (all_per >= min_points) & ~touching & (high_per >= 0.5 * np.maximum(all_per, 1))
    good[0] = False
    lut = np.zeros(k, dtype=np.int32)
    lut[good] = np.arange(1, int(good.sum()) + 1, dtype=np.int32)
    out.ravel()[idx] = lut[comp.ravel()[cell]]
    return out, int(good.sum())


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


def _circle_fit(xy: np.ndarray) -> tuple[np.ndarray, float]:
    """Algebraic (Kasa) least-squares circle through (N, 2) points: centre (2,), radius."""
    A = np.c_[2.0 * xy, np.ones(len(xy))]
    b = (xy * xy).sum(axis=1)
    s = np.linalg.lstsq(A, b, rcond=None)[0]
    c = s[:2]
    return c, float(np.sqrt(max(s[2] + c @ c, 0.0)))


def _arc(xy: np.ndarray, center: np.ndarray) -> tuple[float, float]:
    """Angular span (5th-95th percentile about the mean direction) and mean direction, in
    radians, of (N, 2) points seen from ``center``."""
    a = np.arctan2(xy[:, 1] - center[1], xy[:, 0] - center[0])
    mean = float(np.angle(np.exp(1j * a).mean()))
    d = np.angle(np.exp(1j * (a - mean)))
    lo, hi = percentile(d, [5, 95])
    return float(hi - lo), mean


def merge_rims(
    labels: np.ndarray,
    points_table: np.ndarray,
    *,
    max_gap_m: float = 0.04,
    max_top_diff_m: float = 0.01,
    rim_band_m: float = 0.005,
    min_ring_share: float = 0.7,
    radius_range_m: tuple[float, float] = (0.015, 0.2),
    min_arc_rad: float = np.radians(60.0),
    min_apart_rad: float = np.radians(120.0),
    runs: LabelRuns | None = None,
) -> tuple[np.ndarray, int]:
    """Merge the two halves of a hollow object (bowl, mug) cut apart by its rim.

    A thin rim returns no depth readings (mixed pixels dropped by the sensor), so the inside of
    a bowl or a mug and its outer front wall are two clusters that do not even overlap in
    projection (:func:`merge_overlapping` keeps them apart). What the two have in common is
    the rim: their highest points (within ``max(20 % of the height, rim_band_m)`` of the top)
    lie on one circle, the front half of the rim on one cluster and the back half on the
    other. Two solid objects' highest points are their filled top faces, which no circle
    fits. Clusters ``i`` and ``j`` merge when their bounding boxes in the table plane are at
    most ``max_gap_m`` apart, their tops (97.5th percentile of the height) differ by at most
    ``max_top_diff_m``, and at least ``min_ring_share`` of their highest points lie within
    10 % of the radius of the circle fitted to them all, a radius in ``radius_range_m``, and
    each cluster's highest points span an arc of at least ``min_arc_rad`` around its centre,
    the two arcs' mean directions at least ``min_apart_rad`` apart (the front and the back of
    the rim, not two blobs any circle passes through). On the 6dof-graspnet mugs and bowl the
    share is 0.86-1.0, the arcs 75-172 degrees, 168-179 degrees apart; on pairs of simulated
    solid objects the share is at most 0.33; on the uois frames no pair passes.

    Parameters
    ----------
    labels : ndarray, (H, W) int
        Clusters 1..n (0 = none).
    points_table : ndarray, (H, W, 3) float
        Organized cloud in the table frame, metres.
    runs : LabelRuns, optional
        :func:`label_runs` of these very labels and points, when the caller has it (None: it
        is computed here).

    Returns
    -------
    labels : ndarray, (H, W) int32
        Merged clusters renumbered 1..k by decreasing size.
    k : int
    """
    n = int(labels.max()) if labels.size else 0
    if n < 2:
        return labels.astype(np.int32), n
    runs = runs if runs is not None else label_runs(labels, points_table)
    if runs is None:
        return labels.astype(np.int32), n
    bounds, xs, ys, zs = runs.bounds, runs.x, runs.y, runs.z
    top_of = runs.top

    groups = UnionFind(n)

    # bounding-box gaps of all pairs at once; only close pairs are looked at
    close = np.triu(runs.box_gaps() <= max_gap_m, k=1)
    for i, j in zip(*np.nonzero(close), strict=True):
        i, j = int(i), int(j)
        if abs(top_of(i) - top_of(j)) > max_top_diff_m:
            continue
        top = max(top_of(i), top_of(j))
        lo = top - max(0.2 * top, rim_band_m)
        rims = []
        for k in (i, j):
            sl = slice(bounds[k], bounds[k + 1])
            hi = zs[sl] >= lo
            rims.append(np.stack([xs[sl][hi], ys[sl][hi]], axis=1).astype(np.float64))
        if min(len(r) for r in rims) < 10:
            continue
        xy = np.concatenate(rims)
        c, r = _circle_fit(xy)
        if not radius_range_m[0] <= r <= radius_range_m[1]:
            continue
        share = float((np.abs(np.linalg.norm(xy - c, axis=1) - r) < 0.1 * r).mean())
        if share < min_ring_share:
            continue
        # each cluster holds an arc of the rim (not a blob a circle passes through), and
        # the two arcs face each other across the centre (front and back of the rim)
        arcs = [_arc(q, c) for q in rims]
        if min(a[0] for a in arcs) < min_arc_rad:
            continue
        apart = abs(np.angle(np.exp(1j * (arcs[0][1] - arcs[1][1]))))
        if apart >= min_apart_rad:
            groups.union(i, j)
    return merge_by_roots(labels, groups.roots(), sizes_px=np.diff(runs.bounds))


def split_bridged(
    labels: np.ndarray,
    points_table: np.ndarray,
    flying: np.ndarray,
    *,
    min_points: int,
    min_gap_m: float = 0.008,
    min_cover: float = 0.6,
    min_share: float = 0.1,
    max_parts: int = 6,
    screen_max_spacing_m: float = 0.0024,
    **component_kw,
) -> tuple[np.ndarray, int]:
    """Cut clusters that are two objects joined by a chain of mixed ("flying") pixels.

    A time-of-flight pixel straddling the rims of two objects a centimetre apart reads a
    depth in between, and a chain of them links the two into one cluster. Dropping every
    mixed pixel before clustering (``SegmentParams.drop_flying_pixels``) also cuts single
    objects whose steep faces are seen almost edge-on. Here each cluster holding mixed pixels
    is clustered again without them (:func:`grid_components`, same tolerances); it is cut only
    when that gives parts of at least ``min_points`` points whose footprints (x, y in the
    table plane) are at least ``min_gap_m`` apart: two objects standing apart on the table,
    not two faces of one object, which touch in the table plane. Parts closer than that stay
    together (a group); the parts must hold ``min_cover`` of the cluster's pixels and every
    group ``min_share`` of them and twice ``min_points`` (on a noisy surface the mixed-pixel
    test also fires inside one object and shreds it into specks that lie apart), and there must
    be at most ``max_parts`` parts of ``min_points`` (a shredded cluster, not two objects and a
    bridge; this also bounds the time on fine-grained real frames). Smaller parts
    and the mixed pixels go to the nearest group in the image (within 3 pixels) or are
    dropped. Clusters whose mean point spacing z/f is below ``screen_max_spacing_m`` (dense
    clouds) are first screened on the image grid (cheap, but it misses objects of one height
    bridged across a horizontal gap).

    Parameters
    ----------
    labels : ndarray, (H, W) int
        Clusters 1..n (0 = none).
    points_table : ndarray, (H, W, 3) float
        Organized cloud in the table frame, metres.
    flying : ndarray, (H, W) bool
        Mixed pixels (:func:`flying_pixels`).
    min_points : int
    **component_kw
        Passed to :func:`grid_components` (``tolerance_m``, ``depth_m``, ``focal_px``, ...).

    Returns
    -------
    labels : ndarray, (H, W) int32
        Clusters renumbered 1..k by decreasing size.
    k : int
    """
    n = int(labels.max()) if labels.size else 0
    if n == 0:
        return labels.astype(np.int32), 0
    hit = np.bincount(labels[flying], minlength=n + 1)
    out = np.array(labels, dtype=np.int32)  # (a copy: it is written into)
    if not hit[1:].any():
        return out, n
    # one clustering of every cluster's pixels without the mixed ones (links never cross
    # clusters: different clusters were not linked before either, and fewer pixels link less)
    # a cluster can only be cut when its parts (without the mixed pixels) can hold
    # ``min_cover`` of it and two groups of ``2 min_points``: the others are not clustered again
    n_pix = np.bincount(labels.ravel(), minlength=n + 1)
    cand = (hit <= (1.0 - min_cover) * n_pix) & (n_pix >= 4 * min_points)
    cand[0] = False
    if not cand.any():
        return out, n
    # quick screen for dense clouds (fine point spacing: many pixels per object, so that
    # clustering them again costs tens of milliseconds, and the uncapped link tolerance,
    # three spacings, rarely lets mixed pixels bridge a centimetre) on the image grid:
    # pixels at a height step or next to another cluster left out, only clusters that fall
    # into two parts of ``2 min_points`` there are clustered again with the 3-D tolerance.
    # It is a shortcut, not an exact test: two objects of one height bridged across a
    # horizontal gap pass as one part, so coarse clusters (mean spacing z/f at least
    # ``screen_max_spacing_m``) skip it
    import cv2

    depth = component_kw.get("depth_m")
    focal = float(component_kw.get("focal_px", 1.0))
    if depth is None:
        screened = cand.copy()
    else:
        sel = labels > 0
        z_sum = np.bincount(
            labels[sel],
            weights=np.nan_to_num(depth[sel].astype(np.float64), copy=False),
            minlength=n + 1,
        )
        spacing = z_sum / np.maximum(n_pix, 1) / focal
        screened = cand & (spacing < screen_max_spacing_m)
    if screened.any():
        k3 = np.ones((3, 3), np.uint8)
        z = np.nan_to_num(points_table[..., 2].astype(np.float32), copy=False, nan=0.0)
        tol = float(component_kw.get("tolerance_m", 0.008))
        step = (cv2.dilate(z, k3) - cv2.erode(z, k3)) > 2 * tol
        # pixels whose 3x3 neighbours are of their own cluster or none: the largest label
        # around is its own, and the smallest (the background counted as n + 1) too
        if n < 255 and labels.min() >= 0:
            # (on 8-bit labels: the same comparisons, 4x less to filter; the screened
            # clusters' pixels by a table lookup)
            lab_m = labels.astype(np.uint8)
            fg_m = np.where(lab_m > 0, lab_m, np.uint8(n + 1))
            lut = np.zeros(256, np.uint8)
            lut[: n + 1] = screened
            quick = cv2.LUT(lab_m, lut).view(bool)
        else:
            lab_m = labels.astype(np.float32)
            fg_m = np.where(labels > 0, lab_m, np.float32(n + 1))
            quick = screened.take(labels)
        quick &= ~flying
        quick &= cv2.dilate(lab_m, k3) == lab_m
        quick &= cv2.erode(fg_m, k3) == lab_m
        quick &= ~step
        mq, cq = cv2.connectedComponents(quick.view(np.uint8), connectivity=8, ltype=cv2.CV_32S)
        cq_quick = cq[quick]
        sq = np.bincount(cq_quick, minlength=mq)  # (the background's count is not needed)
        oq = np.zeros(mq, dtype=np.int64)
        oq[cq_quick] = labels[quick]
        bigq = np.flatnonzero(sq >= 2 * min_points)
        bigq = bigq[bigq > 0]
        cand &= ~screened | (np.bincount(oq[bigq], minlength=n + 1)[: n + 1] >= 2)
    if not cand.any():
        return out, n
    sub_all, m_all = grid_components(points_table, cand.take(labels) & ~flying, **component_kw)
    if m_all <= n:
        return out, n
    sizes_all = np.bincount(sub_all.ravel(), minlength=m_all + 1)
    sel = sub_all > 0
    owner = np.zeros(m_all + 1, dtype=np.int64)
    owner[sub_all[sel]] = labels[sel]
    big_all = np.flatnonzero((sizes_all >= min_points) & (np.arange(m_all + 1) > 0))
    n_big = np.bincount(owner[big_all], minlength=n + 1)
    next_label = n + 1
    changed = False
    slices = find_objects(out)  # (out is still the labels, as int32)
    for k in np.flatnonzero(n_big[1:] >= 2) + 1:
        big = [int(j) for j in big_all[owner[big_all] == k]]
        sizes = sizes_all
        if len(big) > max_parts or sizes[big].sum() < min_cover * n_pix[k]:
            continue
        bs = slices[k - 1]
        mine_box = labels[bs] == k
        sub = np.where(mine_box, sub_all[bs], 0)
        px, py = points_table[bs][..., 0], points_table[bs][..., 1]
        xy = [np.c_[px[sub == j], py[sub == j]] for j in big]
        lo = np.array([q.min(axis=0) for q in xy])
        hi = np.array([q.max(axis=0) for q in xy])
        parts = UnionFind(len(big))
        for a in range(len(big)):
            for b in range(a + 1, len(big)):
                # (only two groups whose boxes come within the gap, and only the points of
                # each within the gap of the other's box, can hold two points that close)
                if parts.root(a) == parts.root(b) or np.any(
                    (lo[b] - hi[a] >= min_gap_m) | (lo[a] - hi[b] >= min_gap_m)
                ):
                    continue
                near_a = xy[a][np.all((xy[a] > lo[b] - min_gap_m) & (xy[a] < hi[b] + min_gap_m), 1)]
                near_b = xy[b][np.all((xy[b] > lo[a] - min_gap_m) & (xy[b] < hi[a] + min_gap_m), 1)]
                if not len(near_a) or not len(near_b):
                    continue
                if within_distance(near_a, near_b, distance=min_gap_m).any():
                    parts.union(a, b)
        roots = parts.roots()
        groups = sorted(set(roots.tolist()))
        if len(groups) < 2:
            continue
        n_mine = int(n_pix[k])
        big_sizes = np.array([sizes[j] for j in big])
        group_sizes = [int(big_sizes[roots == g].sum()) for g in groups]
        # the parts must be most of the cluster (on a noisy surface the mixed-pixel test also
        # fires inside one object and shreds it) and each group a sizeable share of it
        if big_sizes.sum() < min_cover * n_mine or min(group_sizes) < max(
            2 * min_points, min_share * n_mine
        ):
            continue
        changed = True
        # every pixel of the cluster goes to the group of the nearest big part in the image
        import cv2

        g = np.zeros_like(sub)
        for i, j in enumerate(big):
            g[sub == j] = groups.index(int(roots[i])) + 1
        dist, idx = cv2.distanceTransformWithLabels(
            (g == 0).astype(np.uint8), cv2.DIST_L2, 3, labelType=cv2.DIST_LABEL_PIXEL
        )
        seed_vals = np.zeros(int(idx.max()) + 1, dtype=np.int32)
        seed_vals[idx[g > 0]] = g[g > 0]
        filled = seed_vals[idx]
        filled[dist > 3] = 0  # mixed pixels farther than 3 px from any part: dropped
        box_mine = mine_box
        new = np.where(box_mine, filled, 0)
        region = out[bs]
        region[box_mine] = 0
        for gi in range(1, len(groups) + 1):
            lab = k if gi == 1 else next_label
            if gi > 1:
                next_label += 1
            region[new == gi] = lab
    if not changed:
        return out, n
    merged, sizes = relabel_by_size(out, min_points=1)
    return merged, len(sizes)


def merge_fragments(
    labels: np.ndarray,
    points_table: np.ndarray,
    mixed: np.ndarray,
    depth_m: np.ndarray,
    *,
    fx: float,
    fy: float,
    max_area_m2: float = 2.5e-3,
    min_spacing_m: float = 2.4e-3,
    max_gap_m: float = 0.011,
    max_top_diff_m: float = 0.005,
    local: bool = False,
) -> tuple[np.ndarray, int]:
    """Merge small fragments into the cluster of the same height standing next to them.

    A flat object's top (a book 3 cm high) or a face seen at a grazing angle breaks under
    time-of-flight noise into one large cluster and a few small ones, the links between them
    lost in pixels too noisy to link. A cluster showing at most ``max_area_m2`` joins the
    larger cluster nearest to it in the table plane when their footprints (without the mixed
    pixels) come within ``max_gap_m`` and their tops (97.5th percentile of height) within
    ``max_top_diff_m``. Two objects 1-3 cm apart of the same height stay apart unless one of
    them is such a fragment. Only where the points are coarse, median spacing z/f of the
    fragment at least ``min_spacing_m`` (a Kinect v2 SD beyond ~0.9 m, where the link
    tolerance is capped below three point spacings; a VGA camera at 0.7 m has 1.1 mm, and
    such frames are left unchanged; 0 tests every fragment).

    With ``local``, the footprint of a larger cluster is its points in the fragment's image
    box grown by ``max_gap_m`` (in pixels at the fragment's nearest depth), not all of them:
    as fast for a cluster of 20 000 points as for one of 200, and the same where the two
    meet in the image (a container's far rim cut off by a row of mixed pixels).

    Parameters
    ----------
    labels : ndarray, (H, W) int
        Clusters 1..n (0 = none).
    points_table : ndarray, (H, W, 3) float
        Organized cloud in the table frame, metres.
    mixed : ndarray, (H, W) bool
        Mixed ("flying") pixels, left out of the footprint distance.
    depth_m : ndarray, (H, W) float
        Depth of each pixel, metres (for the seen area, (z/fx)(z/fy) per pixel).
    fx, fy : float
        Focal lengths, pixels.

    Returns
    -------
    labels : ndarray, (H, W) int32
        Clusters renumbered 1..k by decreasing size (unchanged when nothing merges).
    k : int
    """
    labels = np.asarray(labels, dtype=np.int32)
    n = int(labels.max()) if labels.size else 0
    if n < 2:
        return labels, n
    if min_spacing_m > 0:
        # screen on every 4th pixel: a fragment's larger neighbour stands at its depth
        lab4 = labels[::4, ::4]
        z4 = np.asarray(depth_m)[::4, ::4][lab4 > 0]
        if len(z4) == 0 or float(np.max(z4)) / np.sqrt(fx * fy) < 0.9 * min_spacing_m:
            return labels, n
    counts = np.bincount(labels.ravel(), minlength=n + 1)
    counts[0] = 0
    max_points = max_area_m2 / min_spacing_m**2 if min_spacing_m > 0 else np.inf
    small = np.flatnonzero((counts > 0) & (counts <= max_points))
    if len(small) == 0:
        return labels, n
    flat = labels.ravel()
    sel = flat > 0
    z_sel = np.asarray(depth_m, dtype=np.float64).ravel()[sel]
    if min_spacing_m > 0:
        # quick screen on the clusters' mean depth (the exact tests follow on their pixels)
        z_mean = np.bincount(flat[sel], weights=z_sel, minlength=n + 1)[small] / counts[small]
        small = small[z_mean / np.sqrt(fx * fy) >= 0.9 * min_spacing_m]
    else:
        # on the clusters' seen area (the exact test follows on their pixels)
        area = np.bincount(flat[sel], weights=z_sel * z_sel, minlength=n + 1) / (fx * fy)
        small = small[area[small] <= 1.001 * max_area_m2]
    if len(small) == 0:
        return labels, n
    slices = find_objects(labels)
    h, w = labels.shape
    z_img = np.asarray(depth_m)
    info: dict[int, tuple[np.ndarray, float]] = {}  # k -> (xy of non-mixed points, top)

    def info_of(k: int) -> tuple[np.ndarray, float]:
        if k not in info:
            sl = slices[k - 1]
            m = labels[sl] == k
            p = points_table[sl][m].astype(np.float64)
            info[k] = (p[~mixed[sl][m], :2], float(percentile(p[:, 2], 97.5)))
        return info[k]

    tops: dict[int, float] = {}

    def top_of(k: int) -> float:
        """A larger cluster's top; with ``local`` without its footprint, which is not needed."""
        if not local:
            return info_of(k)[1]
        if k not in tops:
            sl = slices[k - 1]
            tops[k] = float(percentile(points_table[sl][..., 2][labels[sl] == k], 97.5))
        return tops[k]

    parent = np.arange(n + 1)
    for s in small:
        s = int(s)
        sl = slices[s - 1]
        m = labels[sl] == s
        z = z_img[sl][m].astype(np.float64)
        if np.sum(z * z) / (fx * fy) > max_area_m2:
            continue
        if min_spacing_m > 0 and median(z) / np.sqrt(fx * fy) < min_spacing_m:
            continue
        xy_s, top_s = info_of(s)
        if len(xy_s) == 0:
            continue
        # candidates: the clusters in the fragment's image box grown by the gap in pixels
        r = int(np.ceil(max_gap_m * max(fx, fy) / max(float(np.min(z)), 0.1))) + 1
        win_sl = (
            slice(max(sl[0].start - r, 0), min(sl[0].stop + r, h)),
            slice(max(sl[1].start - r, 0), min(sl[1].stop + r, w)),
        )
        win = labels[win_sl]
        best, best_gap = 0, max_gap_m
        for k in np.unique(win):
            k = int(k)
            if k in (0, s) or counts[k] <= counts[s] or parent[k] != k:
                continue
            if not abs(top_of(k) - top_s) <= max_top_diff_m:
                continue
            if not local and len(info_of(k)[0]) == 0:
                continue
            if local:
                near_k = (win == k) & ~mixed[win_sl]
                if not near_k.any():
                    continue
                ref = points_table[win_sl][near_k][:, :2].astype(np.float64)
            else:
                ref = info_of(k)[0]
            gap = float(nearest_distances(ref, xy_s, upper_bound=best_gap).min())
            if gap <= best_gap:
                best, best_gap = k, gap
        if best:
            parent[s] = best
    if np.all(parent == np.arange(n + 1)):
        return labels, n
    while np.any(parent[parent] != parent):  # a fragment merged into one merged itself
        parent = parent[parent]
    merged = parent.take(labels)
    sizes = np.bincount(merged.ravel(), minlength=n + 1)
    sizes[0] = 0
    keep = np.flatnonzero(sizes)
    keep = keep[np.argsort(-sizes[keep], kind="stable")]
    lut = np.zeros(n + 1, dtype=np.int32)
    lut[keep] = np.arange(1, len(keep) + 1, dtype=np.int32)
    return lut.take(merged), len(keep)
