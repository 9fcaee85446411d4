"""Flat parts peeled off the clusters (step 5 of ``flat.py``'s module docstring): a marker
touching a box, linked to it by the clustering, lies on the table outside the footprint of the
box's tall part and becomes an object of its own."""

from __future__ import annotations

import numpy as np

from ecgrasp.camera import seen_area_m2
from ecgrasp.segment.convex import inside_depth
from ecgrasp.segment.flat_cells import Cells, block_any, block_means_at
from ecgrasp.segment.flat_rules import FlatRules


def _thick_low_clusters(c: Cells, r2, on, low, rules: FlatRules, *, fx, fy):
    """The thick cores of the clusters' low parts away from their tall cells in the image, in
    clusters of at least ``min_samples`` low cells whose tall part is at least
    ``peel_tall_share`` of them: (h, w) bool, or None. ``r2``: (h, w) cluster ids on the grid
    (0 = none; three of a cell's four pixels), ``on``: the cells with a pixel of a cluster,
    ``low``: those of them with no pixel at or above ``max_height_m``."""
    import cv2

    min_samples = rules.min_samples
    # a flat part is thick: a core of it survives a 3x3 erosion (the smear of a standing
    # object's silhouette into the table, a few cells wide, does not)
    core = cv2.erode(low.view(np.uint8), np.ones((3, 3), np.uint8)).view(bool)
    # ... and lies away from every tall part in the image too (a quick bound, with a margin,
    # before the footprint test): half of outside_m at the cell's depth
    r = max(int(0.5 * rules.peel_outside_m * 0.5 * (fx + fy) / (2.0 * c.z_far)), 1)
    core &= ~cv2.dilate(
        (on & ~low).view(np.uint8),
        cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)),
    ).view(bool)
    n = int(r2.max())
    n_core = np.bincount(r2[core], minlength=n + 1)
    if n_core[1:].max(initial=0) < min_samples // 2:
        return None
    n_low = np.bincount(r2[low], minlength=n + 1)
    n_all = np.bincount(r2[on], minlength=n + 1)
    ok = (
        (n_core >= min_samples // 2)
        & (n_low >= min_samples)
        & (n_all - n_low >= rules.peel_tall_share * n_all)
    )
    ok[0] = False
    if not ok.any():
        return None
    core &= ok[r2]
    return core


def _on_table(c: Cells, core, on, r2, rules: FlatRules) -> np.ndarray:
    """(n + 1,) bool by cluster id: the clusters with a core (a group of ``core``, (h, w)
    bool, of at least half ``min_samples`` cells) that lies on the table, with table cells in
    at least ``peel_table_share`` of a ring ``peel_ring_cells`` wide around it."""
    import cv2

    h2_, w2_ = c.shape
    min_samples, rw = rules.min_samples, rules.peel_ring_cells
    # ... and lies on the table: table cells around most of it (the floor of a bowl, low,
    # thick and away from the bowl's tall walls in the image, has none)
    n_g, groups = cv2.connectedComponents(core.view(np.uint8), connectivity=8)
    gy, gx = np.nonzero(core)
    g_lab = groups[gy, gx]
    ok = np.zeros(int(r2.max()) + 1, dtype=bool)
    k_ring = np.ones((2 * rw + 1, 2 * rw + 1), np.uint8)
    m = rw + 1  # the window's margin: it holds the ring whole, with a cell to spare
    for j in np.flatnonzero(np.bincount(g_lab, minlength=n_g) >= min_samples // 2):
        if j == 0:
            continue
        jy, jx = gy[g_lab == j], gx[g_lab == j]
        y0, y1 = max(int(jy.min()) - m, 0), min(int(jy.max()) + 1 + m, h2_)
        x0, x1 = max(int(jx.min()) - m, 0), min(int(jx.max()) + 1 + m, w2_)
        sel = (groups[y0:y1, x0:x1] == j).view(np.uint8)
        ring = cv2.dilate(sel, k_ring).view(bool) & ~on[y0:y1, x0:x1]
        if ring.any() and c.table[y0:y1, x0:x1][ring].mean() >= rules.peel_table_share:
            ok[int(np.bincount(r2[jy, jx]).argmax())] = True
    return ok


def _outside_hull(c: Cells, points_table_m, r2, low, ok, *, outside_m):
    """The low cells of the clusters ``ok`` ((n + 1,) bool) lying more than ``outside_m``
    outside the convex hull, in the table plane, of their cluster's tall cells: ``(marked,
    owner)``, (h, w) uint8 (1 = such a cell) and int32 (its cluster id)."""
    import cv2

    h2_, w2_ = c.shape
    oy, ox = c.oy, c.ox
    idx = np.flatnonzero(ok[r2])  # the cells of those clusters
    iy, ix = np.divmod(idx, w2_)
    lab = r2[iy, ix]
    is_low = low[iy, ix]
    # each cell's position: the mean of its block's readings
    X, Y = (
        block_means_at(points_table_m[..., k], iy + oy, ix + ox).astype(np.float64) for k in (0, 1)
    )
    marked = np.zeros((h2_, w2_), np.uint8)
    owner = np.zeros((h2_, w2_), np.int32)
    for k in np.flatnonzero(ok):
        mk = lab == k
        tk, lk = mk & ~is_low, mk & is_low
        tall = np.stack([X[tk], Y[tk]], axis=1).astype(np.float32)
        # all the tall cells: a subsample loses the extreme points
        hull = cv2.convexHull(tall).reshape(-1, 2).astype(np.float64)
        if len(hull) < 3:
            continue
        # more than outside_m past one of the hull's edges (at most the distance to it)
        far = inside_depth(hull, np.stack([X[lk], Y[lk]], axis=1)) < -outside_m
        fy_, fx_ = iy[lk][far], ix[lk][far]
        marked[fy_, fx_] = 1
        owner[fy_, fx_] = k
    return marked, owner


def _parts(c: Cells, marked, owner, rules: FlatRules, *, fx, fy):
    """The 8-connected groups of ``marked`` ((h, w) uint8) of at least ``min_samples`` cells
    and ``min_area_m2``, thick and mostly colour-distinct from the table: (cells, cluster id)
    list, ``cells`` = (window of the grid, (h, w) bool mask in it)."""
    import cv2

    w2_ = c.shape[1]
    min_samples = rules.min_samples
    n_c, comp = cv2.connectedComponents(marked, connectivity=8)
    core = cv2.erode(marked, np.ones((3, 3), np.uint8))
    my, mx = np.nonzero(marked)
    m_lab = comp[my, mx]
    order = np.argsort(m_lab, kind="stable")
    bounds = np.searchsorted(m_lab[order], np.arange(1, n_c + 1))
    parts = []
    for j in range(1, n_c):
        sel = order[bounds[j - 1] : bounds[j]]
        ys, xs = my[sel], mx[sel]
        if (
            len(ys) < min_samples
            or 4.0 * float(seen_area_m2(c.depth_at(ys, xs), fx, fy).sum()) < rules.min_area_m2
        ):
            continue
        if int(core[ys, xs].sum()) < min_samples // 2:
            continue
        # an object, not the table: its colour differs from the table's
        if c.distinct(ys * w2_ + xs).mean() < 0.5:
            continue
        k = int(np.bincount(owner[ys, xs]).argmax())
        y0, x0 = int(ys.min()), int(xs.min())
        mask = np.zeros((int(ys.max()) + 1 - y0, int(xs.max()) + 1 - x0), dtype=bool)
        mask[ys - y0, xs - x0] = True
        parts.append(((slice(y0, y0 + mask.shape[0]), slice(x0, x0 + mask.shape[1])), mask, k))
    return parts


def _cells_of_clusters(c: Cells, points_table_m, clusters, max_height_m):
    """The clusters on the grid: ``(r2, on, low)``, (h, w) int32 and bool. A cell is a
    cluster's (``r2``, 0 = none) when three of its block's four pixels are, on the clusters
    (``on``) when one is, and low (``low``, of those on them) when no pixel of its block
    reads ``max_height_m`` or more (one that does belongs to the tall part's footprint): the
    same for the block wherever it lies in the image. Read at the cells on the clusters
    only."""
    h2_, w2_ = c.shape
    box = clusters[2 * c.oy : 2 * (c.oy + h2_), 2 * c.ox : 2 * (c.ox + w2_)]
    on = block_any(box > 0)
    cells = np.flatnonzero(on)
    r2 = np.zeros((h2_, w2_), np.int32)
    low = np.zeros((h2_, w2_), bool)
    if not len(cells):
        return r2, on, low
    # each cell's four pixels, as flat indices into the (H, W) images
    W = clusters.shape[1]
    iy, ix = np.divmod(cells, w2_)
    first = 2 * (iy + c.oy) * W + 2 * (ix + c.ox)
    quad = (first, first + W, first + 1, first + W + 1)
    flat = np.ascontiguousarray(clusters).ravel()
    q0, q1, q2, q3 = (flat.take(i) for i in quad)
    e01, e02, e03 = q0 == q1, q0 == q2, q0 == q3
    # three equal pixels are q0 and two others, or q1, q2 and q3
    with_q0 = (e01 & (e02 | e03)) | (e02 & e03)
    r2.ravel()[cells] = np.where(with_q0, q0, np.where((q1 == q2) & (q1 == q3), q1, 0))
    z = np.ascontiguousarray(points_table_m[..., 2]).ravel()
    with np.errstate(invalid="ignore"):  # (NaN: no reading, not tall)
        tall = z.take(quad[0]) >= max_height_m
        for i in quad[1:]:
            tall |= z.take(i) >= max_height_m
    low.ravel()[cells] = ~tall
    return r2, on, low


def peeled_parts(c: Cells, points_table_m, clusters, rules: FlatRules, *, fx, fy):
    """Flat parts of clusters lying on the table outside the footprint of the cluster's tall
    part: a marker touching a box, linked to it by the clustering. (cells, cluster id) list."""
    r2, on, low = _cells_of_clusters(c, points_table_m, clusters, rules.max_height_m)
    if not (r2 > 0).any():
        return []
    core = _thick_low_clusters(c, r2, on, low, rules, fx=fx, fy=fy)
    if core is None:
        return []
    ok = _on_table(c, core, on, r2, rules)
    if not ok.any():
        return []
    marked, owner = _outside_hull(c, points_table_m, r2, low, ok, outside_m=rules.peel_outside_m)
    if not marked.any():
        return []
    return _parts(c, marked, owner, rules, fx=fx, fy=fy)
