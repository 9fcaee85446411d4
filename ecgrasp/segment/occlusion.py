"""Rejoin the parts of one object that the camera sees apart (free-space consistency).

An object standing behind a taller, nearer one shows the camera two parts, left and right of
the occluder, that no link joins; a flat top broken by noise shows several. Joining every pair
of same-height clusters would also join two neighbours standing a centimetre apart. What tells
the two apart is what the camera saw where the joined object would be: one object's footprint
is convex-ish and solid up to its top, so the space its hull fills at the top height must be
hidden from the camera (behind a nearer surface) or on the surface itself, never space the
camera looked through. Two neighbours leave a gap between them that the camera sees through
(the table or a farther object shows there), and an occluder between two objects stands inside
their joint hull.
"""

from __future__ import annotations

import numpy as np

from ecgrasp.segment.cluster import UnionFind, merge_by_roots
from ecgrasp.segment.label_runs import LabelRuns, label_runs


def merge_occluded(
    labels: np.ndarray,
    points_table: np.ndarray,
    depth_m: np.ndarray,
    *,
    max_seen_through: float,
    T_camera_from_table: np.ndarray,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    origin_px: tuple[int, int] = (0, 0),
    max_top_diff_m: float = 0.005,
    max_gap_m: float = 0.15,
    max_size_m: float = 0.40,
    cell_m: float = 0.004,
    below_top_m: float = 0.005,
    margin_m: float = 0.015,
    min_inside_area_m2: float = 2e-4,
    max_hull_points: int = 4000,
    min_observed: float = 0.5,
    min_anchor_points: int = 160,
    runs: LabelRuns | None = None,
) -> tuple[np.ndarray, int]:
    """Merge clusters that are the visible parts of one object.

    Clusters ``i`` and ``j`` (tops, the 97.5th percentile of height, within
    ``max_top_diff_m``; footprint boxes within ``max_gap_m``; joint extent at most
    ``max_size_m``; the larger of at least ``min_anchor_points`` pixels) merge when the convex
    hull of their joint footprint (shrunk by one cell), sampled on a ``cell_m`` grid
    ``below_top_m`` under the lower top where it lies outside both clusters' own hulls, is
    consistent with what the camera saw. A sample counts where it has a depth reading and the
    table behind it along its ray lies more than ``2 margin_m`` farther (else a reading cannot
    tell solid from free); at least ``min_observed`` of the samples must count, and of those
    at most ``max_seen_through`` may be "seen through" — the reading lies more than
    ``margin_m`` beyond the sample, or more than ``margin_m`` before it on one of the two
    clusters themselves (a taller neighbour in front hides the gap behind it; only a third
    surface, the occluder, explains a hidden part of one object). No other cluster's footprint
    hull may overlap the joint hull by ``min_inside_area_m2`` or more. On 150 simulated
    8-object scenes the parts of one object had tops within 2 mm and at most 0.04 seen
    through; neighbours passing the height test at least 0.14.

    Parameters
    ----------
    labels : ndarray, (h, w) int
        Clusters 1..n (0 = none), on the whole image or a window of it.
    points_table : ndarray, (h, w, 3) float
        Organized cloud in the table frame, metres, on the same pixels.
    depth_m : ndarray, (H, W) float
        Measured depth of the whole image, metres (NaN = no reading).
    T_camera_from_table : ndarray, (4, 4)
    fx, fy, cx, cy : float
        Intrinsics of the depth image, pixels.
    origin_px : (int, int)
        (row, column) of the window's first pixel in the whole image.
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
    bounds, boxes = runs.bounds, runs.boxes
    n = len(boxes)
    tops = np.array([runs.top(k) for k in range(n)])
    ex = np.maximum(boxes[:, None, 2], boxes[None, :, 2]) - np.minimum(
        boxes[:, None, 0], boxes[None, :, 0]
    )
    ey = np.maximum(boxes[:, None, 3], boxes[None, :, 3]) - np.minimum(
        boxes[:, None, 1], boxes[None, :, 1]
    )
    cand = (
        (runs.box_gaps() <= max_gap_m)
        & (np.abs(tops[:, None] - tops[None, :]) <= max_top_diff_m)
        & (np.hypot(ex, ey) <= max_size_m)
    )
    # one of the two must be an object on its own (two specks of clutter or mixed pixels
    # joined are not one)
    size = np.diff(bounds)
    cand &= np.maximum(size[:, None], size[None, :]) >= min_anchor_points
    cand = np.triu(cand, k=1)
    if not cand.any():
        return labels.astype(np.int32), n
    T = np.asarray(T_camera_from_table, dtype=np.float64)
    R, t = T[:3, :3], T[:3, 3]
    cam_height = float(-(R.T @ t)[2])  # the camera centre's height above the table
    h, w = depth_m.shape
    z_img = np.asarray(depth_m)
    hulls: dict[int, np.ndarray] = {}

    def hull_of(k: int) -> np.ndarray:
        """(K, 1, 2) float32 hull of cluster k in metres."""
        if k not in hulls:
            hulls[k] = runs.hull_mm(k, max_points=max_hull_points) * np.float32(0.001)
        return hulls[k]

    def raster(hull: np.ndarray, x0: float, y0: float, shape: tuple[int, int]) -> np.ndarray:
        m = np.zeros(shape, np.uint8)
        q = np.round((hull.reshape(-1, 2) - [x0, y0]) / cell_m).astype(np.int32)
        cv2.fillConvexPoly(m, q, 1)
        return m.astype(bool)

    groups = UnionFind(n)
    for i, j in zip(*np.nonzero(cand), strict=True):
        i, j = int(i), int(j)
        if groups.root(i) == groups.root(j):
            continue
        hi, hj = hull_of(i), hull_of(j)
        joint = cv2.convexHull(np.concatenate([hi, hj]).reshape(-1, 2))
        x0, y0 = joint.reshape(-1, 2).min(axis=0) - cell_m
        x1, y1 = joint.reshape(-1, 2).max(axis=0) + cell_m
        # another cluster standing inside the joint hull: an occluder between two objects
        # (objects do not interpenetrate)
        near = ~((boxes[:, 0] > x1) | (boxes[:, 2] < x0) | (boxes[:, 1] > y1) | (boxes[:, 3] < y0))
        near[[i, j]] = False
        if any(
            cv2.intersectConvexConvex(joint, hull_of(int(k)))[0] >= min_inside_area_m2
            for k in np.flatnonzero(near)
        ):
            continue
        shape = (int((y1 - y0) / cell_m) + 2, int((x1 - x0) / cell_m) + 2)
        m_joint = raster(joint, x0, y0, shape)
        # shrink by one cell: the hull of noisy points reaches past the object's side
        m_joint = cv2.erode(m_joint.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        new = m_joint & ~raster(hi, x0, y0, shape) & ~raster(hj, x0, y0, shape)
        n_new = int(new.sum())
        # a joint hull that adds no cell to the two clusters' own (footprints touching or
        # overlapping less than merge_overlapping needs) has nothing the camera could have
        # seen through: one object
        seen = 0.0
        if n_new:
            jj, ii = np.nonzero(new)
            top = min(tops[i], tops[j]) - below_top_m
            q = np.c_[x0 + (ii + 0.5) * cell_m, y0 + (jj + 0.5) * cell_m, np.full(len(ii), top)]
            pc = q @ R.T + t
            u = np.round(fx * pc[:, 0] / pc[:, 2] + cx).astype(np.int64)
            v = np.round(fy * pc[:, 1] / pc[:, 2] + cy).astype(np.int64)
            ok = (pc[:, 2] > 0) & (u >= 0) & (u < w) & (v >= 0) & (v < h)
            d_obs = np.full(len(q), np.nan)
            d_obs[ok] = z_img[v[ok], u[ok]]
            # a reading tells solid from free only where the table behind the sample (along
            # its ray) lies more than twice the margin beyond it: not for samples a few
            # millimetres above the table (low clutter, noise blobs)
            table_depth = pc[:, 2] * cam_height / max(cam_height - top, 1e-6)
            has = np.isfinite(d_obs) & (table_depth - pc[:, 2] > 2 * margin_m)
            through = has & (d_obs > pc[:, 2] + margin_m)
            # hidden behind one of the two parts themselves: a nearer, taller neighbour hides
            # the gap behind it; only a third surface (the occluder) or the surface itself
            # explains a hidden part of one object
            lab_obs = np.zeros(len(q), dtype=np.int64)
            vr, uc = v - origin_px[0], u - origin_px[1]
            inw = ok & (vr >= 0) & (vr < labels.shape[0]) & (uc >= 0) & (uc < labels.shape[1])
            lab_obs[inw] = labels[vr[inw], uc[inw]]
            self_hidden = (
                has & (d_obs < pc[:, 2] - margin_m) & ((lab_obs == i + 1) | (lab_obs == j + 1))
            )
            through |= self_hidden
            # no readings is no evidence (a far background out of range, a sample too low
            # to tell from the table): at least ``min_observed`` of the samples must count
            n_has = int(has.sum())
            seen = float(through.sum()) / n_has if n_has >= min_observed * n_new else 1.0
        if seen <= max_seen_through:
            groups.union(i, j)
    return merge_by_roots(labels, groups.roots(), sizes_px=np.diff(bounds))
