"""The two halves of a hollow object (a bowl, a mug) standing on one round rim are one."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.circle_fit import kasa_circle
from ecgrasp.segment.cluster import (
    UnionFind,
    merge_by_roots,
)
from ecgrasp.segment.label_runs import LabelRuns, label_runs
from ecgrasp.segment.passes.box import ClusterBox
from ecgrasp.segment.passes.thresholds import thresholds
from ecgrasp.stats import percentile

#: an arc's span: between these percentiles of its angles about their mean direction (robust to
#: a few stray points beyond its ends)
_ARC_PERCENTILES = (5, 95)


def _arc(xy: np.ndarray, center: np.ndarray) -> tuple[float, float]:
    """Angular span (5th-95th percentile about the mean direction, ``_ARC_PERCENTILES``) and
    mean direction, in radians, of (N, 2) points seen from ``center``."""
    a = np.arctan2(xy[:, 1] - center[1], xy[:, 0] - center[0])
    mean = float(np.angle(np.exp(1j * a).mean()))
    d = np.angle(np.exp(1j * (a - mean)))
    lo, hi = percentile(d, _ARC_PERCENTILES)
    return float(hi - lo), mean


def _rim_points(
    runs: LabelRuns, i: int, j: int, *, rim_band_m: float, rim_share: float
) -> list[np.ndarray]:
    """The highest points of clusters ``i`` and ``j`` (0-based runs), within
    ``max(rim_share * height, rim_band_m)`` of the pair's top: two (N_k, 2) float64 arrays
    of table-frame x, y, metres."""
    bounds, xs, ys, zs = runs.bounds, runs.x, runs.y, runs.z
    top = max(runs.top(i), runs.top(j))
    lo = top - max(rim_share * top, rim_band_m)
    rims = []
    for k in (i, j):
        sl = slice(bounds[k], bounds[k + 1])
        hi = zs[sl] >= lo
        rims.append(np.stack([xs[sl][hi], ys[sl][hi]], axis=1).astype(np.float64))
    return rims


def _one_rim(
    rims: list[np.ndarray],
    *,
    radius_range_m: tuple[float, float],
    min_ring_share: float,
    min_arc_rad: float,
    min_apart_rad: float,
    ring_tolerance: float,
    min_rim_points: int,
) -> bool:
    """Whether two clusters' highest points (:func:`_rim_points`) are the front and the back
    of one round rim: each at least ``min_rim_points``, ``min_ring_share`` of them within
    ``ring_tolerance`` of the radius (a share of it) of the circle fitted to them all, a
    radius in ``radius_range_m`` (metres), each cluster's an arc of at least ``min_arc_rad``,
    their mean directions at least ``min_apart_rad`` apart."""
    if min(len(r) for r in rims) < min_rim_points:
        return False
    xy = np.concatenate(rims)
    c, r = kasa_circle(xy)
    if not radius_range_m[0] <= r <= radius_range_m[1]:
        return False
    share = float((np.abs(np.linalg.norm(xy - c, axis=1) - r) < ring_tolerance * r).mean())
    if share < min_ring_share:
        return False
    # each cluster holds an arc of the rim (not a blob a circle passes through), and
    # the two arcs face each other across the centre (front and back of the rim)
    arcs = [_arc(q, c) for q in rims]
    if min(a[0] for a in arcs) < min_arc_rad:
        return False
    apart = abs(np.angle(np.exp(1j * (arcs[0][1] - arcs[1][1]))))
    return bool(apart >= min_apart_rad)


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
    rim_share: float = 0.2,
    ring_tolerance: float = 0.1,
    min_rim_points: int = 10,
    runs: LabelRuns | None = None,
) -> tuple[np.ndarray, int]:
    """Merge the two halves of a hollow object (bowl, mug) cut apart by its rim.

    A thin rim returns no depth readings (mixed pixels dropped by the sensor), so the inside of
    a bowl or a mug and its outer front wall are two clusters that do not even overlap in
    projection (:func:`merge_overlapping` keeps them apart). What the two have in common is
    the rim: their highest points (within ``max(rim_share * height, rim_band_m)``, 20 % of
    the height or 5 mm, of the top) lie on one circle, the front half of the rim on one cluster
    and the back half on the other. Two solid objects' highest points are their filled top
    faces, which no circle fits. Clusters ``i`` and ``j`` merge when their bounding boxes in
    the table plane are at most ``max_gap_m`` apart, their tops (97.5th percentile of the
    height) differ by at most ``max_top_diff_m``, and at least ``min_ring_share`` of their
    highest points (at least ``min_rim_points`` of each) lie within ``ring_tolerance`` (10 %)
    of the radius of the circle fitted to them all, a radius in ``radius_range_m``, and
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
    top_of = runs.top

    groups = UnionFind(n)

    # bounding-box gaps of all pairs at once; only close pairs are looked at
    close = np.triu(runs.box_gaps() <= max_gap_m, k=1)
    for i, j in zip(*np.nonzero(close), strict=True):
        i, j = int(i), int(j)
        if abs(top_of(i) - top_of(j)) > max_top_diff_m:
            continue
        if _one_rim(
            _rim_points(runs, i, j, rim_band_m=rim_band_m, rim_share=rim_share),
            radius_range_m=radius_range_m,
            min_ring_share=min_ring_share,
            min_arc_rad=min_arc_rad,
            min_apart_rad=min_apart_rad,
            ring_tolerance=ring_tolerance,
            min_rim_points=min_rim_points,
        ):
            groups.union(i, j)
    return merge_by_roots(labels, groups.roots(), sizes_px=np.diff(runs.bounds))


@dataclass(frozen=True)
class Params:
    """No thresholds set from the configuration: the circle test's (gap, top difference,
    rim band, ring share, radius range, arcs), with :func:`merge_rims`' keyword defaults."""

    max_gap_m: float = 0.04
    max_top_diff_m: float = 0.01
    rim_band_m: float = 0.005
    min_ring_share: float = 0.7
    radius_range_m: tuple[float, float] = (0.015, 0.2)
    min_arc_rad: float = np.radians(60.0)
    min_apart_rad: float = np.radians(120.0)
    rim_share: float = 0.2
    ring_tolerance: float = 0.1
    min_rim_points: int = 10
    #: one line of meaning per threshold with a default (`ecgrasp config`, [segment.merge_rims])
    meanings: ClassVar[dict[str, str]] = {
        "max_gap_m": (
            "largest gap between two clusters' boxes in the table plane for them to be tested (m)"
        ),
        "max_top_diff_m": (
            "largest difference of the two clusters' tops (97.5th percentile of the height) (m)"
        ),
        "rim_band_m": (
            "least depth of the band below the pair's top whose points are taken as the rim (m)"
        ),
        "min_ring_share": (
            "share of the rim points that must lie on the circle fitted to them all (share, 0-1)"
        ),
        "radius_range_m": "smallest and largest radius the fitted rim circle may have (m)",
        "min_arc_rad": (
            "smallest arc each cluster's rim points must span around the circle's centre (radians)"
        ),
        "min_apart_rad": (
            "smallest angle between the two arcs' mean directions from the centre (radians)"
        ),
        "rim_share": (
            "depth of the rim band below the pair's top as a share of the top's height (share, 0-1)"
        ),
        "ring_tolerance": (
            "how far off the circle a rim point may lie, as a share of the radius (share, 0-1)"
        ),
        "min_rim_points": "fewest rim points each of the two clusters must have (points)",
    }
    name: ClassVar[str] = "merge_rims"
    uses_runs: ClassVar[bool] = True

    def run(self, labels: np.ndarray, box: ClusterBox, runs: LabelRuns | None) -> np.ndarray:
        out, _ = merge_rims(
            labels,
            box.points_table_m,
            **thresholds(self),
            runs=runs,
        )
        return out
