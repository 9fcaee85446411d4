"""Small fragments cut off by a row of mixed pixels rejoin the cluster they came from."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.camera import seen_area_m2
from ecgrasp.segment.label_boxes import find_objects
from ecgrasp.segment.label_runs import LabelRuns
from ecgrasp.segment.nearest import nearest_distances
from ecgrasp.segment.passes.box import ClusterBox
from ecgrasp.segment.passes.thresholds import thresholds
from ecgrasp.stats import median, percentile, sorted_unique

#: a cluster's top: the 97.5th percentile of its heights (its few stray readings lie above it)
_TOP_PERCENTILE = 97.5
#: the quick area screen's margin over ``max_area_m2``: its bincount sums the areas in another
#: order than the exact test's ``np.sum``, so that rounding drops no cluster that test keeps
_AREA_SCREEN_MARGIN = 1.001
#: the nearest depth (m) at which a fragment's window is grown by the gap in pixels: nearer than
#: any camera reads, it keeps a zero depth from making the window unbounded
_MIN_WINDOW_DEPTH_M = 0.1


def _small_clusters(
    labels: np.ndarray,
    depth_m: np.ndarray,
    n: int,
    *,
    max_area_m2: float,
    min_spacing_m: float,
    fx: float,
    fy: float,
    screen_share: float,
) -> tuple[np.ndarray, np.ndarray | None]:
    """The clusters that may be fragments, screened cheaply (the exact tests follow on their
    pixels in :func:`_fragment_parents`), and every label's pixel count.

    Parameters
    ----------
    labels : ndarray, (H, W) int32
        Clusters 1..n (0 = none).
    depth_m : ndarray, (H, W) float
        Depth of each pixel, metres.
    n : int
        The largest label.
    screen_share : float
        With ``min_spacing_m``: the frame's deepest reading (every 4th pixel) and then each
        cluster's mean depth, as a spacing z/f, must reach this share of ``min_spacing_m``
        (the exact test on the fragment's median follows; 0 screens nothing out).

    Returns
    -------
    small : ndarray, (S,) int64
        Labels of the clusters to test (empty when none may be a fragment).
    counts : ndarray, (n + 1,) int64
        Pixels per label, 0 for the background (None when the frame is screened out).
    """
    if min_spacing_m > 0:
        # screen on every 4th pixel: a fragment's larger neighbour stands at its depth
        lab4 = labels[::4, ::4]
        z4 = np.asarray(depth_m)[::4, ::4][lab4 > 0]
        if len(z4) == 0 or float(np.max(z4)) / np.sqrt(fx * fy) < screen_share * min_spacing_m:
            return np.zeros(0, dtype=np.int64), None
    counts = np.bincount(labels.ravel(), minlength=n + 1)
    counts[0] = 0
    max_points = max_area_m2 / min_spacing_m**2 if min_spacing_m > 0 else np.inf
    small = np.flatnonzero((counts > 0) & (counts <= max_points))
    if len(small) == 0:
        return small, counts
    flat = labels.ravel()
    sel = flat > 0
    z_sel = np.asarray(depth_m, dtype=np.float64).ravel()[sel]
    if min_spacing_m > 0:
        # quick screen on the clusters' mean depth (the exact tests follow on their pixels)
        z_mean = np.bincount(flat[sel], weights=z_sel, minlength=n + 1)[small] / counts[small]
        small = small[z_mean / np.sqrt(fx * fy) >= screen_share * min_spacing_m]
    else:
        # on the clusters' seen area (the exact test follows on their pixels)
        area = np.bincount(flat[sel], weights=seen_area_m2(z_sel, fx, fy), minlength=n + 1)
        small = small[area[small] <= _AREA_SCREEN_MARGIN * max_area_m2]
    return small, counts


class _Clusters:
    """The clusters of one label image, with each one's footprint and top computed once,
    when first asked.

    Parameters
    ----------
    labels : ndarray, (H, W) int32
        Clusters 1..n (0 = none).
    points_table : ndarray, (H, W, 3) float
        Organized cloud in the table frame, metres.
    mixed : ndarray, (H, W) bool
        Mixed pixels, left out of the footprints.
    local : bool
        As :func:`merge_fragments`: a larger cluster's top is then found without its
        footprint.
    """

    def __init__(
        self, labels: np.ndarray, points_table: np.ndarray, mixed: np.ndarray, *, local: bool
    ) -> None:
        self.labels = labels
        self.points_table = points_table
        self.mixed = mixed
        self.local = local
        self.slices = find_objects(labels)
        self._info: dict[int, tuple[np.ndarray, float]] = {}  # k -> (xy of non-mixed, top)
        self._tops: dict[int, float] = {}

    def info(self, k: int) -> tuple[np.ndarray, float]:
        """Cluster ``k``'s (N, 2) float64 table-frame x, y of its non-mixed points, metres,
        and its top (97.5th percentile of its height, ``_TOP_PERCENTILE``), metres."""
        if k not in self._info:
            sl = self.slices[k - 1]
            m = self.labels[sl] == k
            p = self.points_table[sl][m].astype(np.float64)
            self._info[k] = (p[~self.mixed[sl][m], :2], float(percentile(p[:, 2], _TOP_PERCENTILE)))
        return self._info[k]

    def top(self, k: int) -> float:
        """A larger cluster's top; with ``local`` without its footprint, which is not needed."""
        if not self.local:
            return self.info(k)[1]
        if k not in self._tops:
            sl = self.slices[k - 1]
            m = self.labels[sl] == k
            self._tops[k] = float(percentile(self.points_table[sl][..., 2][m], _TOP_PERCENTILE))
        return self._tops[k]


def _fragment_parents(
    clusters: _Clusters,
    depth_m: np.ndarray,
    small: np.ndarray,
    counts: np.ndarray,
    *,
    max_area_m2: float,
    min_spacing_m: float,
    fx: float,
    fy: float,
    max_gap_m: float,
    max_top_diff_m: float,
) -> np.ndarray:
    """(n + 1,) int64: for each label the larger cluster its fragment joins, else itself.

    The fragments are tested in the order of ``small``; a cluster that has joined another is
    no longer a cluster to join. ``counts`` (n + 1,) are the clusters' pixel counts.
    """
    labels, slices = clusters.labels, clusters.slices
    h, w = labels.shape
    z_img = np.asarray(depth_m)
    parent = np.arange(len(counts))
    for s in small:
        s = int(s)
        sl = slices[s - 1]
        m = labels[sl] == s
        z = z_img[sl][m].astype(np.float64)
        if seen_area_m2(z, fx, fy).sum() > max_area_m2:
            continue
        if min_spacing_m > 0 and median(z) / np.sqrt(fx * fy) < min_spacing_m:
            continue
        xy_s, top_s = clusters.info(s)
        if len(xy_s) == 0:
            continue
        # candidates: the clusters in the fragment's image box grown by the gap in pixels
        r = int(np.ceil(max_gap_m * max(fx, fy) / max(float(np.min(z)), _MIN_WINDOW_DEPTH_M))) + 1
        win_sl = (
            slice(max(sl[0].start - r, 0), min(sl[0].stop + r, h)),
            slice(max(sl[1].start - r, 0), min(sl[1].stop + r, w)),
        )
        best = _nearest_larger(
            clusters,
            s,
            xy_s,
            top_s,
            win_sl,
            counts,
            parent,
            max_gap_m=max_gap_m,
            max_top_diff_m=max_top_diff_m,
        )
        if best:
            parent[s] = best
    return parent


def _nearest_larger(
    clusters: _Clusters,
    s: int,
    xy_s: np.ndarray,
    top_s: float,
    win_sl: tuple[slice, slice],
    counts: np.ndarray,
    parent: np.ndarray,
    *,
    max_gap_m: float,
    max_top_diff_m: float,
) -> int:
    """The larger cluster in the image window ``win_sl`` nearest to fragment ``s`` (its
    (N, 2) footprint ``xy_s`` and top ``top_s``, metres) within ``max_gap_m`` in the table
    plane, its top within ``max_top_diff_m`` of the fragment's; 0 for none. A cluster that
    has joined another (``parent[k] != k``) is none."""
    labels, points_table, mixed = clusters.labels, clusters.points_table, clusters.mixed
    local = clusters.local
    win = labels[win_sl]
    best, best_gap = 0, max_gap_m
    for k in sorted_unique(win):
        k = int(k)
        if k in (0, s) or counts[k] <= counts[s] or parent[k] != k:
            continue
        if not abs(clusters.top(k) - top_s) <= max_top_diff_m:
            continue
        if not local and len(clusters.info(k)[0]) == 0:
            continue
        if local:
            near_k = (win == k) & ~mixed[win_sl]
            if not near_k.any():
                continue
            ref = points_table[win_sl][near_k][:, :2].astype(np.float64)
        else:
            ref = clusters.info(k)[0]
        gap = float(nearest_distances(ref, xy_s, upper_bound=best_gap).min())
        if gap <= best_gap:
            best, best_gap = k, gap
    return best


def _merge_into_parents(labels: np.ndarray, parent: np.ndarray) -> tuple[np.ndarray, int]:
    """(H, W) int32 labels with each cluster replaced by its ``parent`` (followed to the end),
    renumbered 1..k by decreasing size, and k."""
    n = len(parent) - 1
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


def merge_fragments(
    labels: np.ndarray,
    points_table: np.ndarray,
    mixed: np.ndarray,
    depth_m: np.ndarray,
    *,
    max_area_m2: float,
    min_spacing_m: float,
    fx: float,
    fy: float,
    max_gap_m: float = 0.011,
    max_top_diff_m: float = 0.005,
    screen_share: float = 0.9,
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
    such frames are left unchanged; 0 tests every fragment). Quick screens come first: the
    frame's deepest reading (every 4th pixel), then each cluster's mean depth, as z/f, must
    reach ``screen_share`` of ``min_spacing_m``.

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
    kw = {"max_area_m2": max_area_m2, "min_spacing_m": min_spacing_m, "fx": fx, "fy": fy}
    small, counts = _small_clusters(labels, depth_m, n, screen_share=screen_share, **kw)
    if len(small) == 0:
        return labels, n
    parent = _fragment_parents(
        _Clusters(labels, points_table, mixed, local=local),
        depth_m,
        small,
        counts,
        max_gap_m=max_gap_m,
        max_top_diff_m=max_top_diff_m,
        **kw,
    )
    if np.all(parent == np.arange(n + 1)):
        return labels, n
    return _merge_into_parents(labels, parent)


@dataclass(frozen=True)
class Params:
    """``max_area_m2``: the largest fragment (its seen area); ``min_spacing_m``: the closest
    spacing of readings counted as one surface (``SegmentParams.merge_fragments_spacing_m``,
    a share of the clustering's finest link); the footprints' gap, the tops' difference and
    the screens' share are :func:`merge_fragments`' defaults."""

    max_area_m2: float
    min_spacing_m: float
    max_gap_m: float = 0.011
    max_top_diff_m: float = 0.005
    screen_share: float = 0.9
    #: one line of meaning per threshold with a default (`ecgrasp config`, [segment.<name>])
    meanings: ClassVar[dict[str, str]] = {
        "max_gap_m": (
            "how near a fragment's footprint must come to a larger cluster's in the table plane (m)"
        ),
        "max_top_diff_m": (
            "how far the fragment's top may lie from the larger cluster's (97.5th percentiles) (m)"
        ),
        "screen_share": (
            "the share of min_spacing_m the quick screens' deepest and mean depth z/f must "
            "reach (share)"
        ),
    }
    name: ClassVar[str] = "merge_fragments"
    uses_runs: ClassVar[bool] = True

    def run(self, labels: np.ndarray, box: ClusterBox, runs: LabelRuns | None) -> np.ndarray:
        out, _ = merge_fragments(
            labels,
            box.points_table_m,
            box.mixed,
            box.depth_m,
            fx=box.intrinsics.fx,
            fy=box.intrinsics.fy,
            **thresholds(self),
        )
        return out
