"""Steps 1-2 of ``split_touching``: the concave creases of a cluster, and the cores between them.

Where two objects meet, the surface the camera sees has a concave crease; the pixels left when
the creases and the cluster's outside are grown are the cores, and the big ones seed the parts
(``ecgrasp.segment.touching``'s module docstring gives the rule and its thresholds).
"""

from __future__ import annotations

import numpy as np

from ecgrasp.segment.cell_grid import MIN_COVER, cell_mean, pad_to
from ecgrasp.stats import robust_sigma

# the four image directions (with their opposites, the 8-neighbourhood)
_DIRS = ((0, 1), (1, 0), (1, 1), (1, -1))
# the sags' spread is measured on every k-th sag, about this many of each direction's (for
# speed: a median absolute deviation of some 4000 values is settled)
_NOISE_SAGS_PER_DIRECTION = 1000
# and only from this many finite sags on: the spread of fewer is no noise level
_MIN_NOISE_SAGS = 20


def _triples(h: int, w: int, dy: int, dx: int):
    """Slices (before, centre, after) of the pixel triples ``a - d, a, a + d``."""
    ay, ax = abs(dy), abs(dx)
    c = (slice(ay, h - ay), slice(ax, w - ax))
    a = (slice(0, h - 2 * ay), slice(ax - dx, w - ax - dx))
    b = (slice(2 * ay, h), slice(ax + dx, w - ax + dx))
    return a, c, b


def crease_pixels(
    depth_m: np.ndarray, step_px: int, *, crease_m: float, noise_sigmas: float = 0.0
) -> np.ndarray:
    """Pixels at the bottom of a concave crease.

    Parameters
    ----------
    depth_m : ndarray, (H, W) float32
        Depth (metres) of one cluster, NaN outside it.
    step_px : int
        Pixel step ``s`` of the triples ``a - s, a, a + s``.
    crease_m : float
        How far behind the chord of its two neighbours a pixel must lie (metres).
    noise_sigmas : float
        And at least this many robust standard deviations (1.4826 x the median absolute
        deviation) of that distance over the cluster's triples: on a noisy cloud (a
        time-of-flight camera at 1 m) the noise alone sags by millimetres, and its noise is
        correlated over a few pixels (the sag between neighbouring pixels misses it). On a
        small curved object the spread of its shape raises the threshold too (fewer cuts).

    Returns
    -------
    ndarray, (H, W) bool
    """
    h, w = depth_m.shape
    out = np.zeros((h, w), dtype=bool)
    if h <= 2 * step_px and w <= 2 * step_px:
        return out
    sags = []
    with np.errstate(invalid="ignore", divide="ignore"):
        q = np.float32(1.0) / depth_m
        z2 = depth_m * depth_m
        for dy, dx in _DIRS:
            if (dy and h <= 2 * step_px) or (dx and w <= 2 * step_px):
                continue
            a, c, b = _triples(h, w, dy * step_px, dx * step_px)
            sag = np.add(q[a], q[b])
            sag *= np.float32(0.5)
            sag -= q[c]
            sag *= z2[c]
            sags.append((c, sag))
    thr = crease_m
    if noise_sigmas > 0:
        # the median absolute deviation of (at most ~4000 of) the sags
        every = max(1, sags[0][1].size // _NOISE_SAGS_PER_DIRECTION)
        v = np.concatenate([sag.ravel()[::every] for _, sag in sags])
        v = v[np.isfinite(v)]
        if len(v) >= _MIN_NOISE_SAGS:
            thr = max(thr, noise_sigmas * robust_sigma(v))
    with np.errstate(invalid="ignore"):
        for c, sag in sags:
            out[c] |= sag > thr  # NaN (outside the cluster) is False
    return out


def crease_parts(
    mine: np.ndarray,
    depth: np.ndarray,
    sub: int,
    step_c: int,
    r_c: int,
    *,
    inv_ff: float,
    crease_m: float,
    noise_sigmas: float,
    min_part_area_m2: float,
) -> tuple[np.ndarray, int]:
    """Steps 1-2 for one cluster on the grid of ``sub`` x ``sub`` cells.

    Parameters
    ----------
    mine : ndarray, (H, W) bool
        The cluster's pixels.
    depth : ndarray, (H, W) float32
        Their depth (metres), 0 elsewhere.
    sub : int
        Cell side (pixels).
    step_c, r_c : int
        The crease test's step and the closing radius (cells).
    inv_ff : float
        ``1 / (fx fy)`` (1 / pixels^2): a pixel at depth z sees (z^2 inv_ff) m^2.
    crease_m, noise_sigmas, min_part_area_m2 : float
        See :func:`crease_pixels` and ``ecgrasp.segment.touching``.

    Returns
    -------
    parts : ndarray, (ceil(H / sub), ceil(W / sub)) int32
        Each cell holding a pixel of the cluster: its part 1..k (the nearest big core).
    k : int
        Number of parts (1 when the cluster does not split).
    """
    import cv2

    mine, depth = pad_to(mine, sub), pad_to(depth, sub)
    cnt = cell_mean(mine.astype(np.float32), sub)
    zs = cell_mean(depth, sub)
    area_c = cell_mean(depth * depth, sub)
    cell = cnt > 0
    # 3x3 mean of the cluster's depth over the cells, NaN outside the cluster
    num = cv2.boxFilter(zs, -1, (3, 3), normalize=False, borderType=cv2.BORDER_CONSTANT)
    den = cv2.boxFilter(cnt, -1, (3, 3), normalize=False, borderType=cv2.BORDER_CONSTANT)
    zm = np.where(cell, num / np.maximum(den, MIN_COVER), np.float32(np.nan))
    bnd = crease_pixels(zm, step_c, crease_m=crease_m, noise_sigmas=noise_sigmas)
    if not bnd.any():
        return cell.astype(np.int32), 1
    grown = cv2.dilate(
        (bnd | ~cell).astype(np.uint8),
        np.ones((2 * r_c + 1, 2 * r_c + 1), np.uint8),
        borderType=cv2.BORDER_CONSTANT,
        borderValue=1,
    )
    core = (cell & (grown == 0)).astype(np.uint8)
    n_core, core_lab = cv2.connectedComponents(core, connectivity=4)
    if n_core < 3:
        return cell.astype(np.int32), 1
    core_area = np.bincount(core_lab.ravel(), weights=area_c.ravel(), minlength=n_core)
    core_area *= inv_ff * sub * sub
    big = np.flatnonzero(core_area[1:] >= min_part_area_m2) + 1
    if len(big) < 2:
        return cell.astype(np.int32), 1
    lut = np.zeros(n_core, dtype=np.int32)
    lut[big] = np.arange(1, len(big) + 1, dtype=np.int32)
    return grow_to_nearest(lut.take(core_lab), cell), len(big)


def grow_to_nearest(seeds: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Every pixel of ``mask`` takes the label of its nearest seed pixel (image distance)."""
    import cv2

    free = (seeds == 0).astype(np.uint8)
    _, idx = cv2.distanceTransformWithLabels(free, cv2.DIST_L2, 3, labelType=cv2.DIST_LABEL_PIXEL)
    # DIST_LABEL_PIXEL numbers the zero (seed) pixels 1.. in raster order
    seed_vals = seeds.ravel()[free.ravel() == 0]
    lut = np.zeros(len(seed_vals) + 1, dtype=np.int32)
    lut[1:] = seed_vals
    return np.where(mask, lut.take(idx), 0)
