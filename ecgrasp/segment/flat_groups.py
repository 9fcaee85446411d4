"""Flat objects the pass-through dropped as table (steps 3 and 4 of ``flat.py``'s module
docstring): groups of free table-level cells that stand out from the table around them in
height and in colour."""

from __future__ import annotations

import numpy as np

from ecgrasp.camera import seen_area_m2
from ecgrasp.segment.flat_cells import Cells
from ecgrasp.segment.flat_rules import FlatRules


def _seed_groups(c: Cells, low: np.ndarray, rules: FlatRules, *, fx, fy):
    """The candidates (with ``min_window_table_share`` of their ``window_px`` box table
    cells, rising above the local table by ``rise_sigmas`` of its noise, of a colour of their
    own) and their 8-connected groups large enough to be an object, or None:
    ``(seeds, comp, sy, sx, s_lab, big)``: (h, w) uint8 candidates and int32 group labels, the
    candidates' cells and labels (K,), and the labels of the groups large enough."""
    import cv2

    h2_, w2_ = c.shape
    enough_table = c.den >= rules.min_window_table_share * rules.window_px**2
    cand = low & enough_table & (c.rise > rules.rise_sigmas * c.sig_r)
    c_idx = np.flatnonzero(cand)
    if len(c_idx) == 0:
        return None
    s_idx = c_idx[c.distinct(c_idx)]
    seeds = np.zeros((h2_, w2_), dtype=np.uint8)
    seeds.ravel()[s_idx] = 1
    n, comp = cv2.connectedComponents(seeds, connectivity=8)  # (5x faster without stats)
    if n <= 1:
        return None
    # seen area: a sample stands for 2x2 pixels, 4 (z/fx)(z/fy)
    sy, sx = np.divmod(s_idx, w2_)
    s_lab = comp.ravel()[s_idx]
    area = np.bincount(s_lab, weights=seen_area_m2(c.depth_at(sy, sx), fx, fy), minlength=n) * 4.0
    count = np.bincount(s_lab, minlength=n)
    big = np.flatnonzero((area[1:] >= rules.min_area_m2) & (count[1:] >= rules.min_samples)) + 1
    if len(big) == 0:
        return None
    return seeds, comp, sy, sx, s_lab, big


def _rises_above_both_sides(h_obj, hb, sb, ring_table, *, min_rise, min_side_rise) -> bool:
    """Whether a group (``sb``, (h, w) bool, in its window's heights ``hb``, metres; its
    median height ``h_obj``) stands above its ring of table (``ring_table``, (h, w) bool) by
    ``min_rise``, and above the higher of the ring's two halves across the group's long axis
    by ``min_side_rise``."""
    # the table on either side of the group's long axis: an object rises above both, a
    # step between two levels of the table (a carpet's edge) above one only
    ys, xs = np.nonzero(sb)
    ry, rx = np.nonzero(ring_table)
    cy, cx = ys.mean(), xs.mean()
    cov = np.cov(np.stack([xs - cx, ys - cy])) if len(xs) > 2 else np.eye(2)
    _, vec = np.linalg.eigh(cov)
    side = (rx - cx) * vec[0, 0] + (ry - cy) * vec[1, 0] > 0
    if side.all() or not side.any():
        return False
    hr = hb[ry, rx]
    ring_top = max(float(np.median(hr[side])), float(np.median(hr[~side])))
    return not (h_obj - float(np.median(hr)) < min_rise or h_obj - ring_top < min_side_rise)


def _stands_out(c: Cells, win, sel, low, seeds, above, rules: FlatRules, *, fx, fy, rises):
    """The group ``sel`` ((h, w) uint8 in the window ``win`` of the grid) grown into the
    colour-distinct table-level cells next to it (within ``grow_cells``), where it is a flat
    object; else None. Its ring of table lies past ``grow_cells`` and within
    ``ring_reach_cells`` (the window's margin) and holds ``min_ring_table_cells`` or more.
    ``rises``: the minimum rises (metres) above the ring and above its higher half."""
    import cv2

    g, m = rules.grow_cells, rules.ring_reach_cells
    k_in, k_out = np.ones((2 * g + 1,) * 2, np.uint8), np.ones((2 * m + 1,) * 2, np.uint8)
    sb = sel.view(bool)
    inner = cv2.dilate(sel, k_in).view(bool)
    ring = cv2.dilate(sel, k_out).view(bool) & ~inner
    ring_table = ring & c.table[win] & ~seeds[win].view(bool)
    n_ring = int(ring.sum())
    if ring_table.sum() < rules.min_ring_table_cells or n_ring == 0:
        return None
    on_table = ring & (low[win] | c.occ2[win])
    if 1.0 - on_table.sum() / n_ring > rules.max_off_table:
        return None  # a table edge: the ring falls off the plane
    hb = c.h2[win]
    h_obj = float(np.median(hb[sb]))
    if h_obj > rules.max_height_m:
        return None
    min_rise, min_side_rise = rises
    if not _rises_above_both_sides(
        h_obj, hb, sb, ring_table, min_rise=min_rise, min_side_rise=min_side_rise
    ):
        return None
    # (within near_m at the group's median depth; the window has m >= r cells of margin)
    by, bx = np.nonzero(sb)
    z_group = float(np.median(c.depth_at(by + win[0].start, bx + win[1].start)))
    r = int(min(rules.near_m * 0.5 * (fx + fy) / (2.0 * z_group), m))
    near = cv2.dilate(above[win], cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1,) * 2))
    if float(np.mean(near.view(bool)[sb])) > rules.max_near_share:
        return None
    # grown into the colour-distinct table-level cells next to it
    y0, x0 = win[0].start, win[1].start
    gy, gx = np.nonzero(inner & low[win] & ~sb)
    grown = sb.copy()
    grown[gy, gx] = c.distinct((gy + y0) * c.shape[1] + (gx + x0))
    return grown


def flat_groups(c: Cells, rules: FlatRules, *, fx, fy, height_min_m):
    """Groups of free table-level cells standing out in height and colour: (cells, 0) list."""
    h2_, w2_ = c.shape
    # free cells at table level: the table, and anything lying flat on it
    low = c.free & (c.h2 < rules.max_height_m) & (c.h2 > -height_min_m)
    found = _seed_groups(c, low, rules, fx=fx, fy=fy)
    if found is None:
        return []
    seeds, comp, sy, sx, s_lab, big = found
    # what stands above the table: the objects found, and readings too high to lie flat that
    # no object took (a wall, an object's part the clustering dropped)
    above = (c.occ2 | (c.v2 & (c.h2 >= rules.max_height_m))).view(np.uint8)
    rises = (
        max(rules.min_rise_m, rules.rise_noise_sigmas * c.sig_r),
        max(rules.min_side_rise_m, rules.side_noise_sigmas * c.sig_r),
    )
    groups = []
    m = rules.ring_reach_cells  # (the window's margin: the ring lies within it)
    for k in big:
        in_k = s_lab == k
        ky, kx = sy[in_k], sx[in_k]
        y0, y1 = max(int(ky.min()) - m, 0), min(int(ky.max()) + 1 + m, h2_)
        x0, x1 = max(int(kx.min()) - m, 0), min(int(kx.max()) + 1 + m, w2_)
        win = (slice(y0, y1), slice(x0, x1))
        sel = (comp[win] == k).view(np.uint8)
        grown = _stands_out(c, win, sel, low, seeds, above, rules, fx=fx, fy=fy, rises=rises)
        if grown is not None:
            groups.append((win, grown, 0))
    return groups
