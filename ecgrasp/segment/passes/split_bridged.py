"""Two objects joined only through mixed pixels are cut apart."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from ecgrasp.segment.cluster import (
    UnionFind,
    grid_components,
    relabel_by_size,
)
from ecgrasp.segment.label_boxes import find_objects
from ecgrasp.segment.label_runs import LabelRuns
from ecgrasp.segment.nearest import within_distance
from ecgrasp.segment.passes.box import ClusterBox
from ecgrasp.segment.passes.thresholds import thresholds


class _Limits(NamedTuple):
    """The thresholds of :func:`split_bridged` (as it documents them), for its helpers."""

    min_gap_m: float
    min_points: int
    min_cover: float
    min_share: float
    max_parts: int
    screen_max_spacing_m: float
    max_fill_px: int


def _candidates(
    labels: np.ndarray, flying: np.ndarray, n: int, lim: _Limits
) -> tuple[np.ndarray, np.ndarray | None]:
    """The clusters that a cut may split, and every cluster's pixel count.

    Parameters
    ----------
    labels : ndarray, (H, W) int
        Clusters 1..n (0 = none).
    flying : ndarray, (H, W) bool
        Mixed pixels.
    n : int
        The largest label.

    Returns
    -------
    cand : ndarray, (n + 1,) bool
        Clusters holding mixed pixels whose parts without them can hold ``min_cover`` of the
        cluster and two groups of ``2 min_points`` (entry 0, the background, False).
    n_pix : ndarray, (n + 1,) int64 or None
        Pixels per label; None when no cluster holds a mixed pixel (then none is a candidate).
    """
    hit = np.bincount(labels[flying], minlength=n + 1)
    if not hit[1:].any():
        return np.zeros(n + 1, dtype=bool), None
    # one clustering of every cluster's pixels without the mixed ones (links never cross
    # clusters: different clusters were not linked before either, and fewer pixels link less)
    # a cluster can only be cut when its parts (without the mixed pixels) can hold
    # ``min_cover`` of it and two groups of ``2 min_points``: the others are not clustered again
    n_pix = np.bincount(labels.ravel(), minlength=n + 1)
    cand = (hit <= (1.0 - lim.min_cover) * n_pix) & (n_pix >= 4 * lim.min_points)
    cand[0] = False
    return cand, n_pix


def _screen(
    labels: np.ndarray,
    points_table: np.ndarray,
    flying: np.ndarray,
    cand: np.ndarray,
    n_pix: np.ndarray,
    lim: _Limits,
    component_kw: dict,
    *,
    tolerance_m: float,
) -> np.ndarray:
    """(n + 1,) bool: the candidates that stay candidates after the quick screen (and every
    label that was not screened).

    Quick screen for dense clouds (fine point spacing: many pixels per object, so that
    clustering them again costs tens of milliseconds, and the uncapped link tolerance,
    three spacings, rarely lets mixed pixels bridge a centimetre) on the image grid:
    pixels at a height step or next to another cluster left out, only clusters that fall
    into two parts of ``2 min_points`` there are clustered again with the 3-D tolerance.
    It is a shortcut, not an exact test: two objects of one height bridged across a
    horizontal gap pass as one part, so coarse clusters (mean spacing z/f at least
    ``screen_max_spacing_m``) skip it. Without ``depth_m`` in ``component_kw`` every
    candidate is screened. ``tolerance_m`` is the clustering's link tolerance (metres): a
    height step is more than twice it.
    """
    n = len(n_pix) - 1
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
        screened = cand & (spacing < lim.screen_max_spacing_m)
    if not screened.any():
        return np.ones(n + 1, dtype=bool)
    return ~screened | _two_parts_on_grid(
        labels, points_table, flying, screened, tol=float(tolerance_m), min_points=lim.min_points
    )


def _two_parts_on_grid(
    labels: np.ndarray,
    points_table: np.ndarray,
    flying: np.ndarray,
    screened: np.ndarray,
    *,
    tol: float,
    min_points: int,
) -> np.ndarray:
    """(n + 1,) bool: the screened clusters that fall into two parts of at least
    ``2 min_points`` pixels on the image grid, without their mixed pixels, the pixels at a
    height step (more than ``2 tol`` metres across a 3x3 neighbourhood of the table-frame
    height) and those next to another cluster (8-connected parts)."""
    import cv2

    n = len(screened) - 1
    k3 = np.ones((3, 3), np.uint8)
    z = np.nan_to_num(points_table[..., 2].astype(np.float32), copy=False, nan=0.0)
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
    return np.bincount(oq[bigq], minlength=n + 1)[: n + 1] >= 2


def _groups_apart(xy: list[np.ndarray], min_gap_m: float) -> np.ndarray:
    """(P,) int: the root of each of P parts' group, parts whose footprints come within
    ``min_gap_m`` grouped together; ``xy`` holds each part's (N_i, 2) table-frame x, y,
    metres."""
    lo = np.array([q.min(axis=0) for q in xy])
    hi = np.array([q.max(axis=0) for q in xy])
    parts = UnionFind(len(xy))
    for a in range(len(xy)):
        for b in range(a + 1, len(xy)):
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
    return parts.roots()


def _nearest_group(
    sub: np.ndarray, big: list[int], roots: np.ndarray, groups: list[int], max_fill_px: int
) -> np.ndarray:
    """(h, w) int32 in a cluster's box: for every pixel the group (1..G) of the nearest big
    part in the image, 0 farther than ``max_fill_px`` pixels from any.

    ``sub`` holds the parts' labels in the box, ``big`` the big parts' labels, ``roots``
    their group roots (:func:`_groups_apart`) and ``groups`` the sorted roots.
    """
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
    filled[dist > max_fill_px] = 0  # mixed pixels farther from any part: dropped
    return filled


def _cut_bridges(
    out: np.ndarray,
    labels: np.ndarray,
    points_table: np.ndarray,
    sub_all: np.ndarray,
    m_all: int,
    n_pix: np.ndarray,
    lim: _Limits,
) -> bool:
    """Cut each cluster whose parts without the mixed pixels stand apart; True if any was.

    ``sub_all`` (H, W) int holds the ``m_all`` parts of the candidates (0 = none); ``out``
    (H, W) int32, a copy of ``labels``, is written into: a cut cluster keeps its label for its
    first group, the others take new labels after ``n``.
    """
    n = len(n_pix) - 1
    sizes_all = np.bincount(sub_all.ravel(), minlength=m_all + 1)
    sel = sub_all > 0
    owner = np.zeros(m_all + 1, dtype=np.int64)
    owner[sub_all[sel]] = labels[sel]
    big_all = np.flatnonzero((sizes_all >= lim.min_points) & (np.arange(m_all + 1) > 0))
    n_big = np.bincount(owner[big_all], minlength=n + 1)
    next_label = n + 1
    changed = False
    slices = find_objects(out)  # (out is still the labels, as int32)
    for k in np.flatnonzero(n_big[1:] >= 2) + 1:
        big = [int(j) for j in big_all[owner[big_all] == k]]
        if len(big) > lim.max_parts or sizes_all[big].sum() < lim.min_cover * n_pix[k]:
            continue
        bs = slices[k - 1]
        mine_box = labels[bs] == k
        sub = np.where(mine_box, sub_all[bs], 0)
        px, py = points_table[bs][..., 0], points_table[bs][..., 1]
        roots = _groups_apart([np.c_[px[sub == j], py[sub == j]] for j in big], lim.min_gap_m)
        groups = sorted(set(roots.tolist()))
        if len(groups) < 2:
            continue
        n_mine = int(n_pix[k])
        big_sizes = np.array([sizes_all[j] for j in big])
        group_sizes = [int(big_sizes[roots == g].sum()) for g in groups]
        # the parts must be most of the cluster (on a noisy surface the mixed-pixel test also
        # fires inside one object and shreds it) and each group a sizeable share of it
        if big_sizes.sum() < lim.min_cover * n_mine or min(group_sizes) < max(
            2 * lim.min_points, lim.min_share * n_mine
        ):
            continue
        changed = True
        # every pixel of the cluster goes to the group of the nearest big part in the image
        new = np.where(mine_box, _nearest_group(sub, big, roots, groups, lim.max_fill_px), 0)
        region = out[bs]
        region[mine_box] = 0
        for gi in range(1, len(groups) + 1):
            lab = k if gi == 1 else next_label
            if gi > 1:
                next_label += 1
            region[new == gi] = lab
    return changed


def split_bridged(
    labels: np.ndarray,
    points_table: np.ndarray,
    flying: np.ndarray,
    *,
    min_gap_m: float,
    min_points: int,
    tolerance_m: float,
    min_cover: float = 0.6,
    min_share: float = 0.1,
    max_parts: int = 6,
    screen_max_spacing_m: float = 0.0024,
    max_fill_px: int = 3,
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
    bridge; this also bounds the time on fine-grained real frames). Smaller parts and the
    mixed pixels go to the nearest group in the image (within ``max_fill_px`` pixels) or are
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
    tolerance_m : float
        The clustering's link tolerance, metres, to cluster again with (and the image-grid
        screen's height step is twice it).
    **component_kw
        Passed to :func:`grid_components` with ``tolerance_m`` (``depth_m``, ``focal_px``,
        ``spacing_factor``, ``min_tolerance_m``).

    Returns
    -------
    labels : ndarray, (H, W) int32
        Clusters renumbered 1..k by decreasing size.
    k : int
    """
    n = int(labels.max()) if labels.size else 0
    if n == 0:
        return labels.astype(np.int32), 0
    out = np.array(labels, dtype=np.int32)  # (a copy: it is written into)
    lim = _Limits(
        min_gap_m, min_points, min_cover, min_share, max_parts, screen_max_spacing_m, max_fill_px
    )
    cand, n_pix = _candidates(labels, flying, n, lim)
    if cand.any():
        cand &= _screen(
            labels, points_table, flying, cand, n_pix, lim, component_kw, tolerance_m=tolerance_m
        )
    if not cand.any():
        return out, n
    sub_all, m_all = grid_components(
        points_table, cand.take(labels) & ~flying, tolerance_m=tolerance_m, **component_kw
    )
    if m_all <= n or not _cut_bridges(out, labels, points_table, sub_all, m_all, n_pix, lim):
        return out, n
    merged, sizes = relabel_by_size(out, min_points=1)
    return merged, len(sizes)


@dataclass(frozen=True)
class Params:
    """The gap the two sides must keep without the mixed pixels (``min_gap_m``), and the
    clustering's own tolerance (metres) and size filter (points) to re-cluster with; the
    cut's other thresholds are :func:`split_bridged`'s, with its defaults."""

    min_gap_m: float
    min_points: int
    tolerance_m: float
    spacing_factor: float
    min_tolerance_m: float
    # the parts' share of the cluster, and each group's
    min_cover: float = 0.6
    min_share: float = 0.1
    # more parts of ``min_points`` than this: a shredded cluster, left whole
    max_parts: int = 6
    # clusters of a finer mean point spacing z/f (metres) are screened on the image grid first
    screen_max_spacing_m: float = 0.0024
    # the mixed pixels go to the nearest group within this many pixels (else are dropped)
    max_fill_px: int = 3
    #: one line of meaning per threshold with a default (`ecgrasp config`, [segment.<name>])
    meanings: ClassVar[dict[str, str]] = {
        "min_cover": (
            "the share of a cluster's pixels its min_points parts (no mixed) must hold (share, 0-1)"
        ),
        "min_share": (
            "the share of the cluster's pixels each group of parts must hold for a cut (share, 0-1)"
        ),
        "max_parts": (
            "the most parts of min_points a cluster may fall into and be cut (more: shredded)"
        ),
        "screen_max_spacing_m": (
            "clusters of a finer mean point spacing z/f are screened on the image grid first (m)"
        ),
        "max_fill_px": (
            "how near a group a mixed pixel or small part must lie to join it, else dropped (px)"
        ),
    }
    name: ClassVar[str] = "split_bridged"
    uses_runs: ClassVar[bool] = True

    def run(self, labels: np.ndarray, box: ClusterBox, runs: LabelRuns | None) -> np.ndarray:
        out, _ = split_bridged(
            labels,
            box.points_table_m,
            box.mixed & (labels > 0),
            **thresholds(self),
            depth_m=box.depth_m,
            focal_px=box.focal_px,
        )
        return out
