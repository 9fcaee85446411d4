"""Clusters whose footprints overlap on the table are one object (seen in two pieces)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.segment.cluster import (
    UnionFind,
    merge_by_roots,
)
from ecgrasp.segment.label_runs import LabelRuns, label_runs
from ecgrasp.segment.passes.box import ClusterBox


def merge_overlapping(
    labels: np.ndarray,
    points_table: np.ndarray,
    *,
    min_overlap: float,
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


@dataclass(frozen=True)
class Params:
    """``min_overlap``: the share of the smaller footprint that the larger must cover."""

    min_overlap: float
    name: ClassVar[str] = "merge_overlapping"
    uses_runs: ClassVar[bool] = True

    def run(self, labels: np.ndarray, box: ClusterBox, runs: LabelRuns | None) -> np.ndarray:
        out, _ = merge_overlapping(
            labels, box.points_table_m, min_overlap=self.min_overlap, runs=runs
        )
        return out
