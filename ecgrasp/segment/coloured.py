"""Objects of their own hue that the depth left in pieces: small, far, or seen past an occluder.

A small object standing behind a nearer one shows a few hundred pixels, often in two parts
(left and right of the occluder), and reads depth on a fraction of them; the readings it
has are noisy (mixed with the occluder's edge and the table behind) and scatter by
centimetres, so the clustering links them into groups smaller than ``min_points``, which
are dropped. The colour image still shows it: a region of a hue that neither the table nor
any object next to it has. Each such region that holds enough readings well above the
table, which no object took and which are not an object's fringe, is an object, and parts
of one hue on both sides of one nearer object are one object.

A hue is compared, not a colour: the shaded side of an object keeps its hue under a white
light but not its lightness (a cereal box's dark face differs from its lit face by 20-35 in
CIELAB but by under 20 degrees of hue), so a region next to an object of a hue within
``min_hue_deg`` of its own is that object's unread part and is left alone. Grey regions
have no hue to compare; black ones are dark.py's.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ecgrasp.segment.coloured_sides import ObjectColours, drop_other_sides, joined_sides
from ecgrasp.segment.fringe import fringe_readings
from ecgrasp.segment.hue import cielab, hue_gap_deg, padded_box
from ecgrasp.stats import median_columns


def coloured_objects(
    labels: np.ndarray,
    points_table_m: np.ndarray,
    depth_m: np.ndarray,
    leftover: np.ndarray,
    rgb: np.ndarray,
    table_px: np.ndarray,
    *,
    min_hue_deg: float,
    min_chroma: float = 20.0,
    min_table_delta_e: float = 25.0,
    min_region_px: int = 40,
    min_readings: int = 15,
    high_m: float = 0.02,
    near_px: int = 5,
    near_m: float = 0.02,
    ring_px: int = 5,
    grey_chroma: float = 8.0,
    join_hue_deg: float = 30.0,
    join_nearer_m: float = 0.05,
    reach_px: int = 12,
    sample_stride: int = 4,
    max_table_samples: int = 1024,
) -> tuple[np.ndarray, int]:
    """New objects on the readings of free image regions of a hue of their own.

    The readings that may make one are the leftover readings ``high_m`` or more above the
    table on pixels of a colour of their own: CIELAB chroma at least ``min_chroma`` and at
    least ``min_table_delta_e`` from the table's median colour. A region is an 8-connected
    set of free pixels (no object's) of such a colour within ``reach_px`` of those readings.
    It is an object when:

    - it has at least ``min_region_px`` pixels;
    - it holds at least ``min_readings`` of the readings that are not an object's fringe
      (within ``near_m`` in 3-D of an object pixel within ``near_px`` in the image);
    - the hue of its mean colour differs by at least ``min_hue_deg`` from that of every
      object it borders (their pixels within ``ring_px`` of it; an object whose pixels
      there are grey, chroma under ``grey_chroma``, differs from any hue).

    Two such regions within ``join_hue_deg`` of each other's hue that both border one
    object whose pixels there lie at least ``join_nearer_m`` nearer the camera than both
    regions' readings (median depths) are the two sides of one object seen past that
    occluder: one object. A region whose occluder also borders an object of its hue (within
    ``join_hue_deg``) that lies ``join_nearer_m`` or more behind the occluder is that
    object's other side, and left alone.

    Parameters
    ----------
    labels : ndarray, (H, W) int
        Objects found so far (0 = none).
    points_table_m : ndarray, (H, W, 3) float
        Organized cloud in the table frame, metres (NaN without a reading).
    depth_m : ndarray, (H, W) float
        Camera-frame depth z, metres (NaN or 0 without a reading).
    leftover : ndarray, (H, W) bool
        Pass-through pixels (readings in the height band and the workspace) no object took.
    rgb : ndarray, (H, W, 3) uint8
        Registered colour image (RGB order).
    table_px : ndarray, (H, W) bool
        Pixels on the table plane: the median colour of every ``sample_stride``-th (at most
        ``max_table_samples`` of them) is the table's.

    Returns
    -------
    labels : ndarray, (H, W) int32
        New objects 1..k on their readings (0 elsewhere).
    k : int
    """
    rules = ColouredRules.among(locals())  # (locals(): the arguments alone, by name, here)
    return _coloured(labels, points_table_m, depth_m, leftover, rgb, table_px, rules)


@dataclass(frozen=True)
class ColouredRules:
    """The thresholds of :func:`coloured_objects` (their meaning and defaults there)."""

    min_hue_deg: float
    min_chroma: float
    min_table_delta_e: float
    min_region_px: int
    min_readings: int
    high_m: float
    near_px: int
    near_m: float
    ring_px: int
    grey_chroma: float
    join_hue_deg: float
    join_nearer_m: float
    reach_px: int
    sample_stride: int
    max_table_samples: int

    @classmethod
    def among(cls, args: Mapping[str, Any]) -> ColouredRules:
        """The thresholds among ``args`` (``coloured_objects``' arguments by name; its arrays
        are left out)."""
        return cls(**{f.name: args[f.name] for f in fields(cls)})


@dataclass
class _Regions:
    """The candidate regions in the window ``win`` (rows from ``r0``, columns from ``c0``) of
    the image: ``comp`` (h, w) int32 region labels, their ``n`` rows of
    ``cv2.connectedComponentsWithStats`` ``stats`` and ``cand`` (n,) bool (still candidates);
    ``lab`` and ``pts`` the window of the objects' labels and of the table-frame cloud."""

    win: tuple[slice, slice]
    r0: int
    c0: int
    lab: np.ndarray
    pts: np.ndarray
    comp: np.ndarray
    stats: np.ndarray
    n: int
    cand: np.ndarray


def _coloured(labels, points_table_m, depth_m, leftover, rgb, table_px, rules: ColouredRules):
    """:func:`coloured_objects`, its thresholds in ``rules``."""
    all_labels, all_rgb = np.asarray(labels), np.asarray(rgb)
    out = np.zeros(all_labels.shape, dtype=np.int32)
    found = _own_readings(points_table_m, leftover, all_rgb, table_px, rules)
    if found is None:
        return out, 0
    sr, sc, table_lab = found
    rg = _regions(all_labels, points_table_m, all_rgb, sr, sc, table_lab, rules)
    if rg is None:
        return out, 0
    sel = _unfringed_readings(rg, sr, sc, rules)
    if not rg.cand.any():
        return out, 0
    colours = ObjectColours(
        all_labels,
        all_rgb,
        depth_m,
        ring_px=rules.ring_px,
        grey_chroma=rules.grey_chroma,
        join_nearer_m=rules.join_nearer_m,
    )
    hue_ab, nearer, region_depth = _apart_in_hue(rg, sel, colours, depth_m, rules)
    if not rg.cand.any():
        return out, 0
    sel &= rg.cand.take(rg.comp)
    # an object seen on both sides of a nearer one may have been found on one side only:
    # a region of its hue past the same occluder is its other side, not a new object
    join = {"join_hue_deg": rules.join_hue_deg, "join_nearer_m": rules.join_nearer_m}
    drop_other_sides(rg.cand, hue_ab, nearer, region_depth, colours, **join)
    if not rg.cand.any():
        return out, 0
    # the two sides of one object seen past a nearer one
    lut, k = joined_sides(rg.cand, hue_ab, nearer, region_depth, **join)
    out[rg.win][sel] = lut.take(rg.comp[sel])
    return out, k


def _distinct_colour(lab_px: np.ndarray, table_lab: np.ndarray, rules: ColouredRules):
    """(N,) bool: chromatic and unlike the table (``table_lab``, (3,)), for (N, 3) CIELAB
    pixels."""
    chroma2 = lab_px[:, 1] ** 2 + lab_px[:, 2] ** 2
    de2 = ((lab_px - table_lab) ** 2).sum(axis=1)
    return (chroma2 >= rules.min_chroma**2) & (de2 >= rules.min_table_delta_e**2)


def _own_readings(points_table_m, leftover, all_rgb, table_px, rules: ColouredRules):
    """The leftover readings ``high_m`` or more above the table on pixels of a colour of their
    own, and the table's median colour: ``(sr, sc, table_lab)``, (K,) rows and columns and
    (3,) CIELAB; or None (fewer than ``min_readings``, or no table)."""
    w = leftover.shape[1]
    z = points_table_m[..., 2]
    with np.errstate(invalid="ignore"):
        seeds = leftover & (z >= rules.high_m)
    tab = np.flatnonzero(table_px.ravel()[:: rules.sample_stride]) * rules.sample_stride
    if np.count_nonzero(seeds) < rules.min_readings or not len(tab):
        return None
    flat_rgb = all_rgb.reshape(-1, 3)
    table_lab = median_columns(cielab(flat_rgb[tab[:: len(tab) // rules.max_table_samples + 1]]))
    # the readings on pixels of a colour of their own (most leftover readings are mixed
    # pixels of the table's colour); the regions are searched within reach_px of them
    sr, sc = np.divmod(np.flatnonzero(seeds), w)
    own = _distinct_colour(cielab(flat_rgb[sr * w + sc]), table_lab, rules)
    if np.count_nonzero(own) < rules.min_readings:
        return None
    return sr[own], sc[own], table_lab


def _regions(all_labels, points_table_m, all_rgb, sr, sc, table_lab, rules: ColouredRules):
    """The 8-connected regions of free pixels of a colour of their own within ``reach_px`` of
    the readings ``sr, sc`` ((K,) rows and columns), candidates where they have at least
    ``min_region_px`` pixels and ``min_readings`` of the readings (:class:`_Regions`); or
    None (no candidate)."""
    import cv2

    h, w = all_labels.shape
    reach_px = rules.reach_px
    r0, r1 = max(sr.min() - reach_px, 0), min(sr.max() + reach_px + 1, h)
    c0, c1 = max(sc.min() - reach_px, 0), min(sc.max() + reach_px + 1, w)
    hh, ww = r1 - r0, c1 - c0
    lab = all_labels[r0:r1, c0:c1]
    rgb_win = all_rgb[r0:r1, c0:c1]
    seeds = np.zeros((hh, ww), dtype=bool)
    seeds[sr - r0, sc - c0] = True
    reach = cv2.dilate(
        seeds.astype(np.uint8), np.ones((2 * reach_px + 1, 2 * reach_px + 1), np.uint8)
    )
    fr, fc = np.nonzero((reach > 0) & (lab == 0))
    distinct = np.zeros((hh, ww), dtype=np.uint8)
    distinct[fr, fc] = _distinct_colour(cielab(rgb_win[fr, fc]), table_lab, rules)
    n, comp, stats, _ = cv2.connectedComponentsWithStats(distinct, connectivity=8, ltype=cv2.CV_32S)
    cand = (stats[:, cv2.CC_STAT_AREA] >= rules.min_region_px) & (
        np.bincount(comp[sr - r0, sc - c0], minlength=n) >= rules.min_readings
    )
    cand[0] = False
    if not cand.any():
        return None
    win = (slice(r0, r1), slice(c0, c1))
    return _Regions(win, r0, c0, lab, points_table_m[win], comp, stats, n, cand)


def _unfringed_readings(rg: _Regions, sr, sc, rules: ColouredRules) -> np.ndarray:
    """(h, w) bool in the window: the candidate regions' readings (``sr, sc``, (K,) rows and
    columns of the image) less their neighbours' fringe; the regions left with fewer than
    ``min_readings`` of them are no longer candidates (``rg.cand``)."""
    comp, cand = rg.comp, rg.cand
    # the readings that count: the regions', less the neighbours' fringe (region by region:
    # their boxes cover far less than the box around them all)
    keep_seed = cand.take(comp[sr - rg.r0, sc - rg.c0])
    sr, sc = sr[keep_seed] - rg.r0, sc[keep_seed] - rg.c0
    sel = np.zeros(comp.shape, dtype=bool)
    sel[sr, sc] = True
    near_px = rules.near_px
    m = 2 * near_px
    for j in np.flatnonzero(cand):
        x, y, bw, bh = rg.stats[j, :4]
        box = (slice(max(y - m, 0), y + bh + m), slice(max(x - m, 0), x + bw + m))
        mine = sel[box] & (comp[box] == j)
        sel[box] &= ~fringe_readings(
            mine, rg.lab[box], rg.pts[box], near_px=near_px, near_m=rules.near_m
        )
    cand &= np.bincount(comp[sel], minlength=rg.n) >= rules.min_readings
    return sel


def _apart_in_hue(rg: _Regions, sel, colours: ObjectColours, depth_m, rules: ColouredRules):
    """The candidates whose hue lies ``min_hue_deg`` or more from that of every chromatic
    object they border (the others, an object's unread part, are no longer candidates,
    ``rg.cand``): ``(hue_ab, nearer, region_depth)``, by region: its mean CIELAB (a, b), its
    neighbours' median depths ({object: metres}) and its readings' median depth (metres)."""
    all_rgb, shape, ring_px = colours.rgb, colours.labels.shape, rules.ring_px
    comp, cand, r0, c0 = rg.comp, rg.cand, rg.r0, rg.c0
    hue_ab: dict[int, np.ndarray] = {}
    nearer: dict[int, dict[int, float]] = {}  # region -> {neighbour: its median depth}
    region_depth: dict[int, float] = {}
    for j in np.flatnonzero(cand):
        x, y, bw, bh = rg.stats[j, :4]
        box = padded_box(r0 + y, r0 + y + bh, c0 + x, c0 + x + bw, pad=ring_px, shape=shape)
        # the region and its readings in the padded box (which may reach past the window)
        mine = np.zeros((box[0].stop - box[0].start, box[1].stop - box[1].start), bool)
        own = np.zeros_like(mine)
        oy, ox = r0 + y - box[0].start, c0 + x - box[1].start
        mine[oy : oy + bh, ox : ox + bw] = comp[y : y + bh, x : x + bw] == j
        own[oy : oy + bh, ox : ox + bw] = sel[y : y + bh, x : x + bw]
        own &= mine
        ab = cielab(all_rgb[box][mine])[:, 1:].mean(axis=0)
        depths: dict[int, float] = {}
        for q, q_ab, q_z in colours.neighbours(mine, box):
            if np.hypot(*q_ab) >= rules.grey_chroma and hue_gap_deg(ab, q_ab) < rules.min_hue_deg:
                cand[j] = False  # the unread part of an object of its hue
                break
            if np.isfinite(q_z):
                depths[q] = q_z
        if cand[j]:
            hue_ab[int(j)], nearer[int(j)] = ab, depths
            region_depth[int(j)] = float(np.median(depth_m[box][own]))
    return hue_ab, nearer, region_depth
