"""The connected clusters as the board's rules read them: the big ones (at least
``min_points`` pixels) grouped by cluster, each one's lowest and highest heights, its *foot*
(its points within ``foot_band_m`` of its lowest) and what the camera sees around the foot."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ecgrasp.segment.board import Board
from ecgrasp.stats import low_and_top, median, sorted_unique


@dataclass
class FootClusters:
    """The big connected clusters of one frame and their feet.

    Attributes
    ----------
    comps : ndarray, (H, W) int
        The connected clusters, 0 = none (labels 1..n).
    n : int
    points_table_m : ndarray, (H, W, 3) float
        Organized cloud in the table frame, metres.
    depth_m : ndarray, (H, W) float
        Camera-frame depth, metres (NaN = none).
    flat : ndarray, (M,) int64
        Flat pixel indices of the big clusters' pixels, row-major.
    labels_flat : ndarray, (M,) int
        Their clusters.
    heights_m : ndarray, (M,) float64
        Their heights above the table.
    counts : ndarray, (n + 1,) int64
        Each cluster's pixel count, 0 for the small ones (and entry 0).
    big : ndarray, (B,) int64
        The big clusters' labels, ascending.
    low_m, top_m : dict of int to float
        Each big cluster's 2nd and 97.5th height percentiles (by rank).
    feet : dict of int to ndarray
        Each big cluster's foot: indices into ``flat``.
    board : Board or None
        The board, once it is built from the clusters that stand (the board's rules read it).
    """

    comps: np.ndarray
    n: int
    points_table_m: np.ndarray
    depth_m: np.ndarray
    flat: np.ndarray
    labels_flat: np.ndarray
    heights_m: np.ndarray
    counts: np.ndarray
    big: np.ndarray
    low_m: dict[int, float]
    top_m: dict[int, float]
    feet: dict[int, np.ndarray]
    _order: np.ndarray = field(repr=False)
    _starts: np.ndarray = field(repr=False)
    board: Board | None = None
    _cache: dict = field(default_factory=dict, repr=False)

    def members(self, k: int) -> np.ndarray:
        """Indices into ``flat`` of cluster ``k``'s pixels."""
        return self._order[self._starts[k] : self._starts[k] + self.counts[k]]

    def rows_cols(self, at: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rows, cols) of the pixels ``flat[at]``."""
        if "rows_cols" not in self._cache:
            self._cache["rows_cols"] = np.divmod(self.flat, self.comps.shape[1])
        rows, cols = self._cache["rows_cols"]
        return rows[at], cols[at]

    def lower(self, plane_threshold_m: float) -> np.ndarray:
        """(H, W) bool: the readings more than ``plane_threshold_m`` below the table plane."""
        key = ("lower", plane_threshold_m)
        if key not in self._cache:
            with np.errstate(invalid="ignore"):
                self._cache[key] = self.points_table_m[..., 2] < -plane_threshold_m
        return self._cache[key]

    def board_distances(self, at: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(distance outside the board, distance inside it to its boundary), each
        (len(at),) float64 metres, of the pixels ``flat[at]``: each pixel's measured once
        (:meth:`ecgrasp.segment.board.Board.distances`)."""
        if "dist" not in self._cache:
            self._cache["dist"] = (np.full(len(self.flat), np.nan), np.full(len(self.flat), np.nan))
        out, inside = self._cache["dist"]
        new = at[np.isnan(out[at])]  # (the clusters' pixels: no index twice in one call)
        if len(new):
            out[new], inside[new] = self.board.distances(self.xy_m(new))
        return out[at], inside[at]

    def xy_m(self, at: np.ndarray) -> np.ndarray:
        """(len(at), 2) float64: the table-frame (x, y) of the pixels ``flat[at]``."""
        x = self.points_table_m[..., 0].ravel().take(self.flat[at])
        y = self.points_table_m[..., 1].ravel().take(self.flat[at])
        return np.stack([x, y], axis=1).astype(np.float64)


def foot_clusters(
    comps: np.ndarray,
    points_table_m: np.ndarray,
    depth_m: np.ndarray,
    *,
    min_points: int,
    foot_band_m: float,
) -> FootClusters | None:
    """The big clusters of ``comps`` (at least ``min_points`` pixels) and their feet; None
    when there are none."""
    sel = comps > 0
    if not sel.any():
        return None
    # the big clusters' pixels only, found from the flat indices of all cluster pixels
    flat = np.flatnonzero(sel.ravel())
    r = comps.ravel().take(flat)
    n = int(r.max())
    counts = np.bincount(r, minlength=n + 1)
    counts[0] = 0
    counts[counts < max(min_points, 1)] = 0
    big_lut = counts > 0
    if not big_lut.any():
        return None
    keep = big_lut.take(r)
    flat, r = flat[keep], r[keep]
    z = points_table_m[..., 2].ravel().take(flat).astype(np.float64)
    # grouped by cluster (a stable sort of 16-bit labels is a radix sort)
    order = np.argsort(r.astype(np.uint16) if n < 65536 else r, kind="stable")
    starts = np.concatenate([[0], np.cumsum(counts)])[:-1]
    big = np.flatnonzero(counts >= max(min_points, 1))
    big = big[big > 0]
    low: dict[int, float] = {}
    top: dict[int, float] = {}
    feet: dict[int, np.ndarray] = {}
    for k in big.tolist():
        idx = order[starts[k] : starts[k] + counts[k]]
        lo, hi = low_and_top(z[idx])
        low[k], top[k] = float(lo), float(hi)
        feet[k] = idx[z[idx] <= lo + foot_band_m]
    return FootClusters(
        comps, n, points_table_m, depth_m, flat, r, z, counts, big, low, top, feet, order, starts
    )


def ring_box(
    foot_rows: np.ndarray, foot_cols: np.ndarray, shape: tuple[int, int], ring_px: int
) -> tuple[int, int, int, int]:
    """(row0, row1, col0, col1), exclusive ends: the foot pixels' box grown by ``ring_px``,
    clipped to the image."""
    h, w = shape
    r0, r1 = max(int(foot_rows.min()) - ring_px, 0), min(int(foot_rows.max()) + ring_px + 1, h)
    c0, c1 = max(int(foot_cols.min()) - ring_px, 0), min(int(foot_cols.max()) + ring_px + 1, w)
    return r0, r1, c0, c1


def lower_near_foot(
    clusters: FootClusters, k: int, *, ring_px: int, plane_threshold_m: float
) -> bool:
    """Whether a reading below the board's plane (by more than ``plane_threshold_m``) lies in
    the box of cluster ``k``'s foot grown by ``ring_px``: where there is none, its ring shows
    no lower surface and need not be looked at."""
    fr, fc = clusters.rows_cols(clusters.feet[k])
    r0, r1, c0, c1 = ring_box(fr, fc, clusters.comps.shape, ring_px)
    return bool(clusters.lower(plane_threshold_m)[r0:r1, c0:c1].any())


def around_foot(
    clusters: FootClusters,
    k: int,
    *,
    ring_px: int,
    height_min_m: float,
    plane_threshold_m: float,
    support_from_m: float,
    min_gap_m: float = 0.02,
) -> tuple[float, float, float, set[int]]:
    """What the camera sees next to cluster ``k``'s foot: of the valid pixels within
    ``ring_px`` of its foot pixels (not its own), the shares (nearer, on, below) that are
    nearer to the camera than the foot by ``min_gap_m`` and above the table (an occluder), on
    the table plane (within ``plane_threshold_m``), and below it (a lower surface beyond a
    depth jump); and the other clusters seen there at least ``support_from_m`` high (what it
    may rest on)."""
    import cv2

    comps, depth_m = clusters.comps, clusters.depth_m
    z_table = clusters.points_table_m[..., 2]
    foot_rows, foot_cols = clusters.rows_cols(clusters.feet[k])
    r0, r1, c0, c1 = ring_box(foot_rows, foot_cols, comps.shape, ring_px)
    f = np.zeros((r1 - r0, c1 - c0), dtype=np.uint8)
    f[foot_rows - r0, foot_cols - c0] = 1
    k2 = 2 * ring_px + 1
    ring = cv2.dilate(f, np.ones((k2, k2), np.uint8)).astype(bool)
    ring &= comps[r0:r1, c0:c1] != k
    d = depth_m[r0:r1, c0:c1]
    zt = z_table[r0:r1, c0:c1]
    with np.errstate(invalid="ignore"):
        ring &= np.isfinite(d)
        n = int(ring.sum())
        if n == 0:
            return 0.0, 0.0, 0.0, set()
        d_foot = float(median(depth_m[foot_rows, foot_cols]))
        nearer = int((ring & (d < d_foot - min_gap_m) & (zt > height_min_m)).sum())
        on = int((ring & (np.abs(zt) <= plane_threshold_m)).sum())
        below = int((ring & (zt < -plane_threshold_m)).sum())
        under = sorted_unique(comps[r0:r1, c0:c1][ring & (zt >= support_from_m)])
    return nearer / n, on / n, below / n, set(under.tolist()) - {0, k}
