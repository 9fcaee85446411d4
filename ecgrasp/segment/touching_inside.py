"""Step 4 of ``split_touching``: an object standing inside another of a like colour stays apart.

A can standing in a bowl of its colour would join the bowl by colour; its top rises above the
bowl's rim, well inside the hull of the bowl's footprint, where a container's own inside never
reaches (``ecgrasp.segment.touching``'s module docstring gives the rule and its thresholds).
"""

from __future__ import annotations

import numpy as np

from ecgrasp.segment.convex import inside_depth


def keep_inner_objects_apart(
    join: np.ndarray,
    pairs: np.ndarray,
    tops_m: np.ndarray,
    points_m: np.ndarray,
    pid: np.ndarray,
    chroma: np.ndarray,
    *,
    rise_m: float,
    depth_m: float,
    top_band_m: float,
    part_color: float,
) -> tuple[np.ndarray, np.ndarray, dict[int, list[int]], dict[int, np.ndarray]]:
    """Undo the colour join of a part that stands inside the others (a can in a bowl).

    A part whose top lies ``rise_m`` above the top of a neighbour it was joined to, with its
    highest points (within ``top_band_m`` of its top) a median ``depth_m`` or more inside the
    convex hull of the whole cluster's footprint, stands inside or on the rest: the inside of
    a container rises only to the container's own rim, on the hull's border. The neighbours
    that such a part separates in the image (the two halves of a bowl either side of a can)
    join again when they are of one colour.

    Parameters
    ----------
    join : ndarray, (P,) bool
        Whether each adjacent pair joins.
    pairs : ndarray, (P, 2) int
        The pairs' parts (0-based).
    tops_m : ndarray, (n,) float
        Each part's top (97.5th percentile of its height, metres).
    points_m, pid : ndarray, (M, 3) float and (M,) int
        Sampled points of the cluster in the table frame (metres) and their part.
    chroma : ndarray, (n, 2) float
        Each part's mean CIELAB chroma.
    rise_m, depth_m, top_band_m, part_color : float
        The rule's rise, depth and band of highest points (metres), and the chroma distance
        below which two parts it separates are of one colour (CIELAB units).

    Returns
    -------
    join : ndarray, (P,) bool
    extra : ndarray, (E, 2) int
        Pairs of parts to join that are not adjacent in the image.
    cut : dict
        Each inner part (0-based): the parts it was cut from.
    top_hulls : dict
        Each inner part: the (K, 1, 2) float32 hull of its highest points (table frame, metres).
    """
    import cv2

    # each part's colour-joined neighbours that it rises above
    lower: dict[int, list[tuple[int, int]]] = {}
    for e in np.flatnonzero(join):
        for i, j in (pairs[e], pairs[e][::-1]):
            if tops_m[i] - tops_m[j] >= rise_m:
                lower.setdefault(int(i), []).append((int(j), int(e)))
    join = join.copy()
    cut: dict[int, list[int]] = {}
    top_hulls: dict[int, np.ndarray] = {}
    for i, around in lower.items():
        rest = points_m[np.isin(pid, [j for j, _ in around]), :2]
        top = points_m[pid == i]
        top = top[top[:, 2] >= tops_m[i] - top_band_m]
        if len(rest) < 3 or not len(top):
            continue
        d = inside_depth(cv2.convexHull(rest.astype(np.float32)), top[:, :2])
        if float(np.median(d)) >= depth_m:
            join[[e for _, e in around]] = False
            cut[i] = [j for j, _ in around]
            top_hulls[i] = cv2.convexHull(top[:, :2].astype(np.float32))
    extra = []
    for around in cut.values():
        for a in range(len(around)):
            for b in range(a + 1, len(around)):
                i, j = around[a], around[b]
                if np.linalg.norm(chroma[i] - chroma[j]) < part_color:
                    extra.append((i, j))
    return join, np.asarray(extra, dtype=np.int64).reshape(-1, 2), cut, top_hulls


def give_back_outside(
    parts: np.ndarray,
    points_table: np.ndarray,
    cut: dict[int, list[int]],
    top_hulls: dict[int, np.ndarray],
    *,
    margin_m: float,
    cell_m: float = 0.002,
) -> np.ndarray:
    """Cells of an inner object's part whose point stands ``margin_m`` or more outside the
    footprint of its top (the hull of its highest points) belong to the object around it:
    the front wall of a bowl, seen below the can standing in it, has no crease to the can
    (the can's foot is hidden behind the wall). They go to the first part the inner one was
    cut from (distances on a grid of ``cell_m`` cells). ``parts`` holds parts 1..n; ``cut``
    and ``top_hulls`` are 0-based."""
    import cv2

    parts = parts.copy()
    for i, hull in top_hulls.items():
        rr, cc = np.nonzero(parts == i + 1)
        xy = points_table[rr, cc, :2]
        ok = np.isfinite(xy).all(axis=1)
        if not ok.any():
            continue
        # the distance outside the hull on a grid of cell_m cells (cv2's distance transform)
        lo = np.minimum(xy[ok].min(axis=0), hull.reshape(-1, 2).min(axis=0))
        ij = np.zeros((len(rr), 2), dtype=np.int64)
        ij[ok] = np.floor((xy[ok] - lo) / cell_m)
        hv = np.round((hull.reshape(-1, 2) - lo) / cell_m).astype(np.int32)
        gw = int(max(ij[ok, 0].max(), hv[:, 0].max())) + 2
        gh = int(max(ij[ok, 1].max(), hv[:, 1].max())) + 2
        grid = np.ones((gh, gw), np.uint8)
        cv2.fillConvexPoly(grid, hv, 0)
        dist = cv2.distanceTransform(grid, cv2.DIST_L2, 3) * cell_m
        out = np.zeros(len(rr), dtype=bool)
        out[ok] = dist[ij[ok, 1], ij[ok, 0]] >= margin_m
        parts[rr[out], cc[out]] = cut[i][0] + 1
    return parts
