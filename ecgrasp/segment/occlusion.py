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

The test, in :func:`merge_occluded`'s thresholds: clusters ``i`` and ``j`` (tops, the 97.5th
percentile of height, within ``max_top_diff_m``; footprint boxes within ``max_gap_m``; joint
extent at most ``max_size_m``; the larger of at least ``min_anchor_points`` pixels) merge when
the convex hull of their joint footprint (shrunk by one cell), sampled on a ``cell_m`` grid
``below_top_m`` under the lower top where it lies outside both clusters' own hulls, is
consistent with what the camera saw. A sample counts where it has a depth reading and the table
behind it along its ray lies more than ``2 margin_m`` farther (else a reading cannot tell solid
from free); at least ``min_observed`` of the samples must count, and of those at most
``max_seen_through`` may be "seen through" — the reading lies more than ``margin_m`` beyond the
sample, or more than ``margin_m`` before it on one of the two clusters themselves (a taller
neighbour in front hides the gap behind it; only a third surface, the occluder, explains a
hidden part of one object). No other cluster's footprint hull may overlap the joint hull by
``min_inside_area_m2`` or more. On 150 simulated 8-object scenes the parts of one object had
tops within 2 mm and at most 0.04 seen through; neighbours passing the height test at least
0.14.

With the colour image, the two parts must also be of one colour (:func:`_one_colour`: their mean
CIELAB chroma (a*, b*; lightness, which shading changes most, left out) within
``same_hue_deg`` of hue when both are coloured, or within ``grey_chroma_gap`` of chroma when
either is grey, under ``grey_chroma``). Two objects of one height on either side of a nearer
one pass the free-space test as one (simulated D435 scenes 348 and 377: an orange and an apple,
a black box and an apple, each made one object 25 cm long, the apple lost). Data (simulated
scenes 150-399, D435 at both stand-offs, Kinect ``sd``, every pair the test joined): the parts
of one object, 20 pairs, hue gaps 0.0-5.6° where both are coloured (the shaded side darker,
its chroma up to a third lower) and both grey otherwise; two objects, 9 pairs, hue gaps
22-72° or one part grey (chroma 3) and the other coloured (29-50), but for one pair of one
colour. No real frame has a pair that the test joins.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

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
    same_hue_deg: float = 12.0,
    grey_chroma: float = 8.0,
    grey_chroma_gap: float = 10.0,
    rgb: np.ndarray | None = None,
    runs: LabelRuns | None = None,
) -> tuple[np.ndarray, int]:
    """Merge clusters that are the visible parts of one object.

    The test and its thresholds (``max_top_diff_m`` ... ``min_anchor_points``) are those of the
    module docstring.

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
    rgb : ndarray, (h, w, 3) uint8, optional
        The registered colour image on the same pixels as ``labels`` (None: no colour test).
    runs : LabelRuns, optional
        :func:`label_runs` of these very labels and points, when the caller has it (None: it
        is computed here).

    Returns
    -------
    labels : ndarray, (H, W) int32
        Merged clusters renumbered 1..k by decreasing size.
    k : int
    """
    rule = _Rule(
        max_seen_through=max_seen_through,
        max_top_diff_m=max_top_diff_m,
        max_gap_m=max_gap_m,
        max_size_m=max_size_m,
        cell_m=cell_m,
        below_top_m=below_top_m,
        margin_m=margin_m,
        min_inside_area_m2=min_inside_area_m2,
        max_hull_points=max_hull_points,
        min_observed=min_observed,
        min_anchor_points=min_anchor_points,
        same_hue_deg=same_hue_deg,
        grey_chroma=grey_chroma,
        grey_chroma_gap=grey_chroma_gap,
    )
    intrinsics = (fx, fy, cx, cy)
    return _merge(
        labels, points_table, depth_m, T_camera_from_table, intrinsics, origin_px, runs, rule, rgb
    )


@dataclass(frozen=True)
class _Rule:
    """The thresholds of :func:`merge_occluded` (see the module docstring)."""

    max_seen_through: float
    max_top_diff_m: float
    max_gap_m: float
    max_size_m: float
    cell_m: float
    below_top_m: float
    margin_m: float
    min_inside_area_m2: float
    max_hull_points: int
    min_observed: float
    min_anchor_points: int
    same_hue_deg: float
    grey_chroma: float
    grey_chroma_gap: float


class _Camera(NamedTuple):
    """What the camera saw, and from where: ``R`` (3, 3) and ``t`` (3,) take table-frame points
    to the camera frame (metres), ``height_m`` is the camera centre's height above the table,
    ``fx``, ``fy``, ``cx``, ``cy`` the intrinsics (pixels), ``depth_m`` the measured depth of
    the whole image ((H, W) metres, NaN = no reading), ``labels`` the clusters ((h, w) int)
    on the window whose first pixel is ``origin_px`` (row, column)."""

    R: np.ndarray
    t: np.ndarray
    height_m: float
    fx: float
    fy: float
    cx: float
    cy: float
    depth_m: np.ndarray
    labels: np.ndarray
    origin_px: tuple[int, int]


class _Hulls:
    """The clusters' footprint hulls ((K, 1, 2) float32, table frame, metres) by cluster
    (0-based), each computed once, when first asked for."""

    def __init__(self, runs: LabelRuns, max_points: int):
        self._runs, self._max_points = runs, max_points
        self._hulls: dict[int, np.ndarray] = {}

    def __getitem__(self, k: int) -> np.ndarray:
        if k not in self._hulls:
            hull_mm = self._runs.hull_mm(k, max_points=self._max_points)
            self._hulls[k] = hull_mm * np.float32(0.001)
        return self._hulls[k]


def _merge(
    labels: np.ndarray,
    points_table: np.ndarray,
    depth_m: np.ndarray,
    T_camera_from_table: np.ndarray,
    intrinsics: tuple[float, float, float, float],
    origin_px: tuple[int, int],
    runs: LabelRuns | None,
    rule: _Rule,
    rgb: np.ndarray | None = None,
) -> tuple[np.ndarray, int]:
    """:func:`merge_occluded` with its thresholds in ``rule`` and ``intrinsics`` (fx, fy, cx,
    cy): the candidate pairs, each tested (:func:`_one_object`, then :func:`_one_colour` with
    ``rgb``) unless already joined."""
    runs = runs if runs is not None else label_runs(labels, points_table)
    if runs is None:
        return labels.astype(np.int32), int(labels.max()) if labels.size else 0
    n = len(runs.boxes)
    tops = np.array([runs.top(k) for k in range(n)])
    cand = _candidate_pairs(runs, tops, rule)
    if not cand.any():
        return labels.astype(np.int32), n
    T = np.asarray(T_camera_from_table, dtype=np.float64)
    R, t = T[:3, :3], T[:3, 3]
    cam_height = float(-(R.T @ t)[2])  # the camera centre's height above the table
    camera = _Camera(R, t, cam_height, *intrinsics, np.asarray(depth_m), labels, origin_px)
    hulls = _Hulls(runs, rule.max_hull_points)
    chroma = _Chroma(labels, rgb) if rgb is not None else None
    groups = UnionFind(n)
    for i, j in zip(*np.nonzero(cand), strict=True):
        i, j = int(i), int(j)
        if groups.root(i) == groups.root(j):
            continue
        # the colours only of the pairs the free-space test joins (a few a frame, if any)
        if _one_object(i, j, tops, runs.boxes, hulls, camera, rule) and (
            chroma is None or _one_colour(chroma[i], chroma[j], rule)
        ):
            groups.union(i, j)
    return merge_by_roots(labels, groups.roots(), sizes_px=np.diff(runs.bounds))


class _Chroma:
    """Each cluster's mean CIELAB chroma (a*, b*; (2,) float64) over its pixels, by cluster
    (0-based), computed when first asked for: the clusters 1..n of ``labels`` ((h, w) int) on
    the colour image ``rgb`` ((h, w, 3) uint8)."""

    def __init__(self, labels: np.ndarray, rgb: np.ndarray):
        self._labels, self._rgb = labels, rgb
        self._chroma: dict[int, np.ndarray] = {}

    def __getitem__(self, k: int) -> np.ndarray:
        if k not in self._chroma:
            from ecgrasp.segment.hue import lab8

            lab = lab8(self._rgb[self._labels == k + 1])
            self._chroma[k] = lab[:, 1:].mean(axis=0, dtype=np.float64) - 128.0
        return self._chroma[k]


def _one_colour(ab_i: np.ndarray, ab_j: np.ndarray, rule: _Rule) -> bool:
    """Whether two parts of mean chroma ``ab_i``, ``ab_j`` ((2,) a*, b*) are of one colour:
    hues within ``same_hue_deg`` when both are coloured (chroma ``grey_chroma`` or more),
    chromas within ``grey_chroma_gap`` when either is grey."""
    from ecgrasp.segment.hue import hue_gap_deg

    c_i, c_j = float(np.hypot(*ab_i)), float(np.hypot(*ab_j))
    if min(c_i, c_j) < rule.grey_chroma:
        return abs(c_i - c_j) < rule.grey_chroma_gap
    return float(hue_gap_deg(ab_i, ab_j)) < rule.same_hue_deg


def _candidate_pairs(runs: LabelRuns, tops: np.ndarray, rule: _Rule) -> np.ndarray:
    """Pairs of clusters to test: tops (``tops``, (n,) metres) within ``max_top_diff_m``,
    footprint boxes within ``max_gap_m``, joint extent at most ``max_size_m``, the larger of
    ``min_anchor_points`` pixels or more. (n, n) bool, only above the diagonal."""
    bounds, boxes = runs.bounds, runs.boxes
    ex = np.maximum(boxes[:, None, 2], boxes[None, :, 2]) - np.minimum(
        boxes[:, None, 0], boxes[None, :, 0]
    )
    ey = np.maximum(boxes[:, None, 3], boxes[None, :, 3]) - np.minimum(
        boxes[:, None, 1], boxes[None, :, 1]
    )
    cand = (
        (runs.box_gaps() <= rule.max_gap_m)
        & (np.abs(tops[:, None] - tops[None, :]) <= rule.max_top_diff_m)
        & (np.hypot(ex, ey) <= rule.max_size_m)
    )
    # one of the two must be an object on its own (two specks of clutter or mixed pixels
    # joined are not one)
    size = np.diff(bounds)
    cand &= np.maximum(size[:, None], size[None, :]) >= rule.min_anchor_points
    return np.triu(cand, k=1)


def _one_object(
    i: int,
    j: int,
    tops: np.ndarray,
    boxes: np.ndarray,
    hulls: _Hulls,
    camera: _Camera,
    rule: _Rule,
) -> bool:
    """Whether clusters ``i`` and ``j`` (0-based) are the parts of one object: no other
    cluster stands inside their joint hull, and the camera saw through at most
    ``max_seen_through`` of the samples where that hull adds to their own (``tops``, (n,)
    metres; ``boxes``, (n, 4) footprint boxes x0, y0, x1, y1, metres)."""
    import cv2

    cell_m = rule.cell_m
    hi, hj = hulls[i], hulls[j]
    joint = cv2.convexHull(np.concatenate([hi, hj]).reshape(-1, 2))
    x0, y0 = joint.reshape(-1, 2).min(axis=0) - cell_m
    x1, y1 = joint.reshape(-1, 2).max(axis=0) + cell_m
    if _occluder_inside(joint, (x0, y0, x1, y1), boxes, (i, j), hulls, rule.min_inside_area_m2):
        return False
    shape = (int((y1 - y0) / cell_m) + 2, int((x1 - x0) / cell_m) + 2)
    m_joint = _raster(joint, x0, y0, shape, cell_m)
    # shrink by one cell: the hull of noisy points reaches past the object's side
    m_joint = cv2.erode(m_joint.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    new = m_joint & ~_raster(hi, x0, y0, shape, cell_m) & ~_raster(hj, x0, y0, shape, cell_m)
    n_new = int(new.sum())
    # a joint hull that adds no cell to the two clusters' own (footprints touching or
    # overlapping less than merge_overlapping needs) has nothing the camera could have
    # seen through: one object
    seen = 0.0
    if n_new:
        jj, ii = np.nonzero(new)
        top = min(tops[i], tops[j]) - rule.below_top_m
        q = np.c_[x0 + (ii + 0.5) * cell_m, y0 + (jj + 0.5) * cell_m, np.full(len(ii), top)]
        seen = _seen_through(q, top, (i, j), camera, rule)
    return seen <= rule.max_seen_through


def _occluder_inside(
    joint: np.ndarray,
    window: tuple[float, float, float, float],
    boxes: np.ndarray,
    pair: tuple[int, int],
    hulls: _Hulls,
    min_inside_area_m2: float,
) -> bool:
    """Whether another cluster's hull than the ``pair``'s overlaps their joint hull (``joint``,
    (K, 1, 2) float32, metres; within ``window`` x0, y0, x1, y1) by ``min_inside_area_m2``."""
    import cv2

    x0, y0, x1, y1 = window
    # another cluster standing inside the joint hull: an occluder between two objects
    # (objects do not interpenetrate)
    near = ~((boxes[:, 0] > x1) | (boxes[:, 2] < x0) | (boxes[:, 1] > y1) | (boxes[:, 3] < y0))
    near[list(pair)] = False
    return any(
        cv2.intersectConvexConvex(joint, hulls[int(k)])[0] >= min_inside_area_m2
        for k in np.flatnonzero(near)
    )


def _seen_through(
    q: np.ndarray, top: float, pair: tuple[int, int], camera: _Camera, rule: _Rule
) -> float:
    """The share of the samples ``q`` ((M, 3), table frame, metres, at height ``top``) that
    the camera saw through (1.0 when too few of them have a reading that tells), for the
    clusters ``pair`` (0-based)."""
    i, j = pair
    margin_m = rule.margin_m
    h, w = camera.depth_m.shape
    pc = q @ camera.R.T + camera.t
    u = np.round(camera.fx * pc[:, 0] / pc[:, 2] + camera.cx).astype(np.int64)
    v = np.round(camera.fy * pc[:, 1] / pc[:, 2] + camera.cy).astype(np.int64)
    ok = (pc[:, 2] > 0) & (u >= 0) & (u < w) & (v >= 0) & (v < h)
    d_obs = np.full(len(q), np.nan)
    d_obs[ok] = camera.depth_m[v[ok], u[ok]]
    # a reading tells solid from free only where the table behind the sample (along
    # its ray) lies more than twice the margin beyond it: not for samples a few
    # millimetres above the table (low clutter, noise blobs)
    cam_height = camera.height_m
    table_depth = pc[:, 2] * cam_height / max(cam_height - top, 1e-6)
    has = np.isfinite(d_obs) & (table_depth - pc[:, 2] > 2 * margin_m)
    through = has & (d_obs > pc[:, 2] + margin_m)
    # hidden behind one of the two parts themselves: a nearer, taller neighbour hides
    # the gap behind it; only a third surface (the occluder) or the surface itself
    # explains a hidden part of one object
    labels, origin_px = camera.labels, camera.origin_px
    lab_obs = np.zeros(len(q), dtype=np.int64)
    vr, uc = v - origin_px[0], u - origin_px[1]
    inw = ok & (vr >= 0) & (vr < labels.shape[0]) & (uc >= 0) & (uc < labels.shape[1])
    lab_obs[inw] = labels[vr[inw], uc[inw]]
    self_hidden = has & (d_obs < pc[:, 2] - margin_m) & ((lab_obs == i + 1) | (lab_obs == j + 1))
    through |= self_hidden
    # no readings is no evidence (a far background out of range, a sample too low
    # to tell from the table): at least ``min_observed`` of the samples must count
    n_has = int(has.sum())
    return float(through.sum()) / n_has if n_has >= rule.min_observed * len(q) else 1.0


def _raster(
    hull: np.ndarray, x0: float, y0: float, shape: tuple[int, int], cell_m: float
) -> np.ndarray:
    """The cells of a (rows, columns) grid of ``cell_m`` cells from (``x0``, ``y0``) (metres)
    inside ``hull`` ((K, 1, 2) float, metres). (rows, columns) bool."""
    import cv2

    m = np.zeros(shape, np.uint8)
    q = np.round((hull.reshape(-1, 2) - [x0, y0]) / cell_m).astype(np.int32)
    cv2.fillConvexPoly(m, q, 1)
    return m.astype(bool)
