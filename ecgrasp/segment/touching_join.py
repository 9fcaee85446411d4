"""Steps 3 and 5 of ``split_touching``: which adjacent parts of a cluster are one object.

Adjacent parts of one colour join, and so do the outside and the inside of a container (their
footprints overlap, their tops are both its rim); two parts that both stand on the table with
tops far apart stay apart whatever their colours (``ecgrasp.segment.touching``'s module
docstring gives the rules and their thresholds).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ecgrasp.segment.chroma import part_chroma
from ecgrasp.segment.touching_inside import give_back_outside, keep_inner_objects_apart
from ecgrasp.stats import percentile, sorted_unique

# a part's top and low: the 97.5th and 2nd percentiles of its heights (interpolated), as
# ``touching``'s module docstring defines them
_TOP_PERCENT, _LOW_PERCENT = 97.5, 2.0
# its footprint and heights are read on every k-th cell of the cluster, about this many in all
# (for speed: a convex hull and two percentiles are settled long before)
_MAX_HEIGHT_POINTS = 4000


class PartHeights(NamedTuple):
    """Sampled points of a cluster's parts, their footprint cells, and each part's top and low.

    ``points_m`` (M, 3) float: the points in the table frame (metres); ``pid`` (M,) int: their
    part (0-based); ``cells`` (M, 2) int32: their footprint cell (x, y) on a grid of ``shape``
    (rows, columns) cells; ``order`` (M,) int and ``bounds`` (n + 1,) int: the points of part
    ``q`` are ``order[bounds[q]:bounds[q + 1]]``; ``tops``, ``lows`` (n,) float: each part's
    97.5th and 2nd percentile of height (metres; -inf and inf for a part without points)."""

    points_m: np.ndarray
    pid: np.ndarray
    cells: np.ndarray
    shape: tuple[int, int]
    order: np.ndarray
    bounds: np.ndarray
    tops: np.ndarray
    lows: np.ndarray


def join_parts(
    parts: np.ndarray,
    n: int,
    lab: np.ndarray,
    points_table: np.ndarray,
    *,
    part_color: float,
    rim_overlap: float,
    rim_top_m: float,
    inside_rise_m: float = 0.0,
    inside_depth_m: float = 0.03,
    inside_top_m: float = 0.01,
    inside_margin_m: float = 0.01,
    hue_sat: float = 0.0,
    hue_sat_share: float = 0.25,
    apart_rise_m: float = 0.0,
    foot_m: float = 0.015,
    cell_m: float = 0.005,
) -> np.ndarray:
    """Step 3: join adjacent parts of one colour, and adjacent parts whose footprints overlap
    by ``rim_overlap`` of the smaller one with tops within ``rim_top_m`` (the inside and the
    outside of a container; footprints rasterised on ``cell_m`` cells). Returns parts 1..k.

    Steps 4 (``inside_rise_m``, ``inside_depth_m``, ``inside_top_m``, ``inside_margin_m``)
    and 5 (``apart_rise_m``, ``foot_m``) and the saturated chroma (``hue_sat``,
    ``hue_sat_share``) as ``split_touching``'s keywords of those names."""
    flat = parts.ravel()
    sel = flat > 0
    pid = flat[sel] - 1
    chroma, med = part_chroma(
        lab.reshape(-1, 3)[sel], pid, n, hue_sat=hue_sat, sat_share=hue_sat_share
    )
    uniq = adjacent_pairs(parts, n)
    if uniq is None:
        return parts
    join = colour_join(chroma, med, uniq, part_color=part_color, hue_sat=hue_sat)
    if (rim_overlap <= 1 and not join.all()) or ((inside_rise_m or apart_rise_m) and join.any()):
        heights = part_heights(points_table, sel, pid, n, cell_m=cell_m)
    if apart_rise_m > 0 and join.any():
        join = keep_side_by_side_apart(
            join, uniq, heights, foot_m=foot_m, apart_rise_m=apart_rise_m
        )
    if rim_overlap <= 1 and not join.all():
        join = join_rims(join, uniq, heights, rim_overlap=rim_overlap, rim_top_m=rim_top_m)
    extra = np.zeros((0, 2), dtype=np.int64)
    if inside_rise_m > 0 and join.any() and len(heights.points_m) >= 3:
        join, extra, cut, top_hulls = keep_inner_objects_apart(
            join,
            uniq,
            heights.tops,
            heights.points_m,
            heights.pid,
            chroma,
            rise_m=inside_rise_m,
            depth_m=inside_depth_m,
            top_band_m=inside_top_m,
            part_color=part_color,
        )
        if cut:
            parts = give_back_outside(parts, points_table, cut, top_hulls, margin_m=inside_margin_m)
    return merge_pairs(parts, n, np.concatenate([uniq[join], extra]))


def adjacent_pairs(parts: np.ndarray, n: int) -> np.ndarray | None:
    """The pairs of parts (0-based, (P, 2) int, each pair once, the smaller first) that touch
    4-connected in ``parts`` ((H, W) int, parts 1..n, 0 = none); None when no two touch."""
    pairs = []
    for a, b in ((parts[:, :-1], parts[:, 1:]), (parts[:-1, :], parts[1:, :])):
        m = (a != b) & (a > 0) & (b > 0)
        if m.any():
            pairs.append(np.minimum(a[m], b[m]) * (n + 1) + np.maximum(a[m], b[m]))
    if not pairs:
        return None
    code = sorted_unique(np.concatenate(pairs))
    return np.stack([code // (n + 1), code % (n + 1)], 1) - 1


def colour_join(
    chroma: np.ndarray, med: np.ndarray, pairs: np.ndarray, *, part_color: float, hue_sat: float
) -> np.ndarray:
    """Whether each pair ((P, 2) int) is of one colour: mean chromas (``chroma``, (n, 2)) or
    saturated medians (``med``, (n, 2), NaN for none; with ``hue_sat`` > 0) within
    ``part_color``. (P,) bool."""
    join = np.linalg.norm(chroma[pairs[:, 0]] - chroma[pairs[:, 1]], axis=1) < part_color
    if hue_sat > 0:
        with np.errstate(invalid="ignore"):
            join |= np.linalg.norm(med[pairs[:, 0]] - med[pairs[:, 1]], axis=1) < part_color
    return join


def part_heights(
    points_table: np.ndarray, sel: np.ndarray, pid: np.ndarray, n: int, *, cell_m: float
) -> PartHeights:
    """Each part's top and low, and the footprint cells of its points (on ``cell_m`` cells),
    from the points (``points_table``, (H, W, 3), table frame, metres) of the cells ``sel``
    ((H * W,) bool) whose parts (0-based) are ``pid``."""
    # every k-th cell's point (_MAX_HEIGHT_POINTS or so) for the footprints and tops
    every = max(1, len(pid) // _MAX_HEIGHT_POINTS)
    pts = points_table.reshape(-1, 3)[sel][::every]
    ok = np.isfinite(pts).all(axis=1)
    pts, pid_ok = pts[ok], pid[::every][ok]
    cells = np.floor((pts[:, :2] - pts[:, :2].min(axis=0)) / cell_m).astype(np.int32)
    gh, gw = int(cells[:, 1].max()) + 1, int(cells[:, 0].max()) + 1
    srt = np.argsort(pid_ok, kind="stable")
    bnds = np.searchsorted(pid_ok[srt], np.arange(n + 1))
    tops, lows = np.array(
        [
            percentile(pts[srt[bnds[i] : bnds[i + 1]], 2], [_TOP_PERCENT, _LOW_PERCENT])
            if bnds[i + 1] > bnds[i]
            else (-np.inf, np.inf)
            for i in range(n)
        ]
    ).T.reshape(2, n)
    return PartHeights(pts, pid_ok, cells, (gh, gw), srt, bnds, tops, lows)


def keep_side_by_side_apart(
    join: np.ndarray,
    pairs: np.ndarray,
    heights: PartHeights,
    *,
    foot_m: float,
    apart_rise_m: float,
) -> np.ndarray:
    """Step 5: a pair ((P, 2) int) whose parts both reach down to ``foot_m`` with tops
    ``apart_rise_m`` or more apart does not join. Returns ``join`` ((P,) bool)."""
    # two parts that both stand on the table (their lowest points at its surface) with
    # tops far apart are two objects side by side, whatever their colours (a box and a
    # drill lying at its foot); one object's parts lean on each other (a handle, a cup's
    # inside, a drill on its battery do not reach down to the table)
    tops, lows = heights.tops, heights.lows
    lo_i, lo_j = lows[pairs[:, 0]], lows[pairs[:, 1]]
    rise = np.abs(tops[pairs[:, 0]] - tops[pairs[:, 1]])
    join &= ~((lo_i <= foot_m) & (lo_j <= foot_m) & (rise >= apart_rise_m))
    return join


def join_rims(
    join: np.ndarray,
    pairs: np.ndarray,
    heights: PartHeights,
    *,
    rim_overlap: float,
    rim_top_m: float,
) -> np.ndarray:
    """The pairs ((P, 2) int) not yet joined whose tops lie within ``rim_top_m`` and whose
    footprints overlap by ``rim_overlap`` of the smaller one join (a container's outside and
    inside). Returns ``join`` ((P,) bool)."""
    tops = heights.tops
    foot = {}
    for e in np.flatnonzero(~join):
        i, j = pairs[e]
        if abs(tops[i] - tops[j]) > rim_top_m:
            continue
        for q in (i, j):
            if q not in foot:
                foot[q] = footprint(heights, q)
        inter = np.count_nonzero(foot[i] & foot[j])
        smaller = min(np.count_nonzero(foot[i]), np.count_nonzero(foot[j]))
        if smaller and inter >= rim_overlap * smaller:
            join[e] = True
    return join


def footprint(heights: PartHeights, q: int) -> np.ndarray:
    """The footprint of part ``q``: the convex hull of its points' cells, (rows, columns)
    bool on the grid of ``heights.shape``."""
    import cv2

    grid = np.zeros(heights.shape, np.uint8)
    c = heights.cells[heights.order[heights.bounds[q] : heights.bounds[q + 1]]]
    grid[c[:, 1], c[:, 0]] = 1
    occ = cv2.findNonZero(grid)
    if occ is not None and len(occ) >= 3:
        cv2.fillConvexPoly(grid, cv2.convexHull(occ), 1)
    return grid.astype(bool)


def merge_pairs(parts: np.ndarray, n: int, pairs: np.ndarray) -> np.ndarray:
    """``parts`` ((H, W) int, parts 1..n, 0 = none) with the parts of each pair ((E, 2) int,
    0-based) one: parts 1..k, numbered by their first part, 0 kept."""
    root = np.arange(n)

    def find(i: int) -> int:
        while root[i] != i:
            i = root[i]
        return i

    for i, j in pairs:
        ri, rj = find(i), find(j)
        root[max(ri, rj)] = min(ri, rj)
    roots = np.array([find(i) for i in range(n)])
    _, dense = np.unique(roots, return_inverse=True)
    lut = np.zeros(n + 1, dtype=np.int32)
    lut[1:] = dense + 1
    return lut.take(parts)
