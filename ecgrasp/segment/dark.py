"""Dark objects: a black object under a time-of-flight camera returns few depth readings.

A black surface reflects too little of the camera's infrared for most of its pixels to get a
depth reading (7-20 % of them have one on the simulated Kinect v2), and those few are noisy.
The grid clustering links no two of them, and the sparse pass
(:func:`ecgrasp.segment.passes.find_sparse.sparse_clusters`) drops their group when it comes
within a centimetre of a neighbour's footprint. The colour image still shows the object
whole: a grey region far darker than the table. Each such region that holds enough readings
well above the table, which no object took, is an object; its readings are its points.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ecgrasp.segment.fringe import fringe_readings
from ecgrasp.segment.hue import lab8


def dark_objects(
    labels: np.ndarray,
    points_table_m: np.ndarray,
    leftover: np.ndarray,
    rgb: np.ndarray,
    table_px: np.ndarray,
    *,
    max_luma_ratio: float,
    min_region_px: int = 150,
    min_readings: int = 20,
    high_m: float = 0.02,
    min_high_share: float = 0.5,
    max_read_share: float = 0.35,
    max_chroma: float = 6.0,
    near_px: int = 3,
    near_m: float = 0.02,
    max_dark_neighbour_share: float = 0.5,
    window_margin_px: int = 48,
    sample_stride: int = 4,
) -> tuple[np.ndarray, int]:
    """New objects on the depth readings of dark image regions that no object took.

    A region is an 8-connected set of free pixels (no object's) darker than
    ``max_luma_ratio`` x the table's median luminance (8-bit grey), within the window of
    the dark readings ``high_m`` above the table (``window_margin_px`` around them). It is an
    object when all of these hold:

    - it has at least ``min_region_px`` pixels;
    - it holds at least ``min_readings`` leftover readings, at least ``min_high_share`` of
      them ``high_m`` or more above the table (a shadow's readings lie on the table);
    - at most ``max_read_share`` of its pixels have a reading (a black surface returns few;
      the shaded face of a bright object most);
    - its mean CIELAB chroma is at most ``max_chroma`` (black is grey; a shaded face keeps
      its object's hue).

    A region is left alone when more than ``max_dark_neighbour_share`` of the object pixels
    along its border belong to objects that are dark themselves (mean luminance under the
    threshold): it is the unread part of an object found (most of a black object may read).
    Readings within ``near_m`` in 3-D of an object's pixel that lies within ``near_px`` of
    the region's readings in the image are that object's fringe (a bright object's shaded
    side): they neither count nor join the new object.

    Parameters
    ----------
    labels : ndarray, (H, W) int
        Objects found so far (0 = none).
    points_table_m : ndarray, (H, W, 3) float
        Organized cloud in the table frame, metres.
    leftover : ndarray, (H, W) bool
        Pass-through pixels (readings in the height band and the workspace) no object took.
    rgb : ndarray, (H, W, 3) uint8
        Registered colour image (RGB order).
    table_px : ndarray, (H, W) bool
        Pixels on the table plane: the median luminance of every ``sample_stride``-th is the
        table's.

    Returns
    -------
    labels : ndarray, (H, W) int32
        New objects 1..k on their readings (0 elsewhere).
    k : int
    """
    rules = DarkRules.among(locals())  # (locals(): the arguments alone, by name, here)
    return _dark(labels, points_table_m, leftover, rgb, table_px, rules)


@dataclass(frozen=True)
class DarkRules:
    """The thresholds of :func:`dark_objects` (their meaning and defaults there)."""

    max_luma_ratio: float
    min_region_px: int
    min_readings: int
    high_m: float
    min_high_share: float
    max_read_share: float
    max_chroma: float
    near_px: int
    near_m: float
    max_dark_neighbour_share: float
    window_margin_px: int
    sample_stride: int

    @classmethod
    def among(cls, args: Mapping[str, Any]) -> DarkRules:
        """The thresholds among ``args`` (``dark_objects``' arguments by name; its arrays are
        left out)."""
        return cls(**{f.name: args[f.name] for f in fields(cls)})


def _dark(labels, points_table_m, leftover, rgb, table_px, rules: DarkRules):
    """:func:`dark_objects`, its thresholds in ``rules``."""
    import cv2

    h, w = labels.shape
    out = np.zeros((h, w), dtype=np.int32)
    tab = table_px.ravel()[:: rules.sample_stride]
    if not leftover.any() or not tab.any():
        return out, 0
    grey = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)
    # the table's (lower) median grey level, from its histogram
    hist = np.cumsum(np.bincount(grey.ravel()[:: rules.sample_stride][tab], minlength=256))
    thr = rules.max_luma_ratio * float(np.searchsorted(hist, (hist[-1] + 1) // 2))
    z = points_table_m[..., 2]
    with np.errstate(invalid="ignore"):
        seeds = leftover & (grey < thr) & (z >= rules.high_m)
    if np.count_nonzero(seeds) < rules.min_high_share * rules.min_readings:
        return out, 0
    # the window of the dark readings well above the table
    m = rules.window_margin_px
    rows, cols = np.flatnonzero(seeds.any(axis=1)), np.flatnonzero(seeds.any(axis=0))
    r0, r1 = max(rows[0] - m, 0), min(rows[-1] + m + 1, h)
    c0, c1 = max(cols[0] - m, 0), min(cols[-1] + m + 1, w)
    lab = np.asarray(labels)[r0:r1, c0:c1]
    pts = points_table_m[r0:r1, c0:c1]
    dark = (grey[r0:r1, c0:c1] < thr) & (lab == 0)
    n, comp, stats, _ = cv2.connectedComponentsWithStats(
        dark.astype(np.uint8), connectivity=8, ltype=cv2.CV_32S
    )
    found = _read_regions(comp, stats, n, dark, leftover[r0:r1, c0:c1] & dark, lab, pts, rules)
    if found is None:
        return out, 0
    good, sel, k_sel = found
    # objects found dark (most of a black object may read, and its cluster be found; a
    # bright object's shaded side): a region along one is its unread part, not a new object
    _drop_along_dark_objects(good, comp, stats, lab, grey[r0:r1, c0:c1], thr, rules)
    _drop_chromatic(good, comp, stats, rgb[r0:r1, c0:c1], rules)
    if not good.any():
        return out, 0
    lut = np.zeros(n, dtype=np.int32)
    lut[good] = np.arange(1, int(good.sum()) + 1, dtype=np.int32)
    out[r0:r1, c0:c1][sel] = lut.take(k_sel)
    return out, int(good.sum())


def _read_regions(comp, stats, n, dark, sel, lab, pts, rules: DarkRules):
    """The dark regions (``comp``, (h, w) int32 labels of ``dark``, (h, w) bool; their ``n``
    rows of ``stats``) large enough, holding enough leftover readings (``sel``, (h, w) bool)
    high enough, few enough of their pixels read, or None: ``(good, sel, k_sel)``, (n,) bool
    by region, the readings that count ((h, w) bool: not an object's fringe) and their
    regions ((K,) int32). ``lab``, ``pts``: the window's object labels and table-frame cloud."""
    import cv2

    high_m, min_readings, min_high_share = rules.high_m, rules.min_readings, rules.min_high_share
    area = stats[:, cv2.CC_STAT_AREA]
    with np.errstate(invalid="ignore"):
        n_high = np.bincount(comp[sel & (pts[..., 2] >= high_m)], minlength=n)
    cand = (area >= rules.min_region_px) & (n_high >= min_high_share * min_readings)
    cand[0] = False
    if not cand.any():
        return None
    sel &= cand.take(comp)
    # an object's fringe: its shaded side reads in the dark region next to it
    sel &= ~fringe_readings(sel, lab, pts, near_px=rules.near_px, near_m=rules.near_m)
    k_sel = comp[sel]
    readings = np.bincount(k_sel, minlength=n)
    high = np.bincount(k_sel, weights=(pts[..., 2][sel] >= high_m).astype(np.float64), minlength=n)
    good = cand & (readings >= min_readings) & (high >= min_high_share * np.maximum(readings, 1))
    valid_dark = np.isfinite(pts[..., 2]) & dark
    good &= np.bincount(comp[valid_dark], minlength=n) <= rules.max_read_share * area
    return good, sel, k_sel


def _drop_along_dark_objects(good, comp, stats, lab, grey, thr, rules: DarkRules) -> None:
    """Clears ``good[j]`` ((n,) bool by region of ``comp``) where more than
    ``max_dark_neighbour_share`` of the object pixels along region ``j``'s border (``lab``,
    the window's labels) belong to objects whose mean grey level (``grey``, (h, w) uint8) is
    under ``thr``."""
    import cv2

    hh, ww = lab.shape
    n_lab = int(lab.max())
    obj = lab > 0
    luma = np.bincount(lab[obj], weights=grey[obj], minlength=n_lab + 1)
    dark_obj = luma < thr * np.maximum(np.bincount(lab[obj], minlength=n_lab + 1), 1)
    dark_obj[0] = False
    for j in np.flatnonzero(good):
        x, y, bw, bh = stats[j, :4]
        ya, yb, xa, xb = max(y - 1, 0), min(y + bh + 1, hh), max(x - 1, 0), min(x + bw + 1, ww)
        mine = (comp[ya:yb, xa:xb] == j).astype(np.uint8)
        ring = cv2.dilate(mine, np.ones((3, 3), np.uint8)) > mine
        nb = lab[ya:yb, xa:xb][ring]
        nb = nb[nb > 0]
        if len(nb) and dark_obj.take(nb).mean() > rules.max_dark_neighbour_share:
            good[j] = False


def _drop_chromatic(good, comp, stats, rgb, rules: DarkRules) -> None:
    """Clears ``good[j]`` ((n,) bool by region of ``comp``) where the region's mean CIELAB
    chroma (of ``rgb``, the window's (h, w, 3) uint8 colours) is over ``max_chroma``: black
    is grey, a shaded face keeps its object's hue."""

    for j in np.flatnonzero(good):
        # mean chroma (8-bit CIELAB: a and b are offset by 128) of the region's pixels
        x, y, bw, bh = stats[j, :4]
        mine = comp[y : y + bh, x : x + bw] == j
        px = rgb[y : y + bh, x : x + bw][mine]
        ab = lab8(px)[:, 1:].astype(np.float64)
        if np.hypot(*(ab.mean(axis=0) - 128.0)) > rules.max_chroma:
            good[j] = False
