"""Thin objects lying flat on the table (a marker, a pen): found by height and colour together.

A marker 1.5 cm thick lying on the table reads only 2-6 mm above the fitted plane in a
structured-light / stereo depth image at 0.7-1 m (the sensor's smoothing flattens anything a
few pixels wide), which is inside the pass-through's lower bound (``height_min_m``, raised to a
few plane RMS on noisy tables): most of its pixels are dropped as table. Height alone cannot
tell it from the table's own noise (blobs of +-3 mm, 1-3 cm wide), colour alone cannot tell it
from a shadow, wood grain or a printed pattern. A pixel is a candidate only where both stand
out, and a group of candidates is an object only where its height also stands out against the
table around it:

1. **Grid.** Every other pixel of every other row (the colour as 2x2 means), within the
   bounding box of the table's pixels: 4x fewer pixels; a marker is still 4 cells wide at 1 m.
2. **The table's own models**, from its cells (neither occupied nor ``height_min_m`` off the
   plane): the local table height and colour, as box means over ``window_px`` cells of table
   cells only (the plane is fitted globally; the table warps and the depth drifts by
   millimetres over it), and the robust noise (1.4826 MAD over the table) of the rise
   ``r = h_3x3 - local height`` and of each colour channel's residual (YCrCb: luma and two
   colour differences).
3. **Candidates:** free cells at table level (``-height_min_m < h < max_height_m``) with
   enough table around, whose rise exceeds ``rise_sigmas`` of its noise and whose colour
   differs from the local table colour by more than ``colour_sigmas`` (diagonal Mahalanobis
   distance over the three channels).
4. **Objects:** 8-connected groups of candidates of at least ``min_samples`` cells and
   ``min_area_m2`` of seen surface (sum of (z/fx)(z/fy)) whose median height is at most
   ``max_height_m`` and stands above a ring of table around them (2-8 cells away): above
   its median by ``min_rise_m`` and ``rise_noise_sigmas`` of the rise noise, and above the
   higher of its two halves across the group's long axis by ``min_side_rise_m`` and
   ``side_noise_sigmas`` (a step between two levels of the floor rises above one side
   only); whose ring lies on the table (at most ``max_off_table`` of it without a reading
   or off the table level: no table edges); and with at most ``max_near_share`` of their
   cells within ``near_m`` of an object already found or of readings too high to lie flat
   (the feet of standing objects, where the depth smears a wall into the table, read a few
   millimetres high and differ in colour too). Each object is grown into the
   colour-distinct table-level cells next to it (the rise is blurred, and the depth is not
   exactly registered to the colour) and returned at full resolution.
5. **Peeling** (with ``clusters`` and ``peel_outside_m`` > 0): a flat object touching a
   taller one (a marker at a box's foot) is linked to it by the clustering. A cluster's
   cells below ``max_height_m`` lying more than ``peel_outside_m`` outside the convex hull,
   in the table plane, of its taller cells (at least ``peel_tall_share`` of it), thick (a
   core survives a 3x3 erosion; the smear of a standing object's silhouette does not), on
   the table (table cells in at least 30 % of a ring around the core; the low floor of a
   bowl has none), of at least ``min_samples`` cells and ``min_area_m2``, and mostly
   colour-distinct from the table become an object of their own.

Without a colour image the pass is not run: the colour test is part of every decision.
"""

from __future__ import annotations

import numpy as np

from ecgrasp.segment.convex import inside_depth
from ecgrasp.segment.passthrough import passthrough_mask
from ecgrasp.stats import MAD_TO_SIGMA, median, median_columns, percentile


def _robust_sigma(x: np.ndarray, *, max_samples: int = 2000) -> float:
    """1.4826 x the median absolute deviation of ``x`` (1-D), on a regular subsample."""
    if len(x) > max_samples:
        x = x[:: len(x) // max_samples + 1]
    if len(x) == 0:
        return float("nan")
    med = median(x)
    return MAD_TO_SIGMA * float(median(np.abs(x - med)))


class _Cells:
    """The sampled grid (every other pixel of every other row, within the table's bounding
    box) with the table's local models; ``oy, ox`` = the box's first cell."""

    def __init__(self, **kw):
        self.__dict__.update(kw)

    def colour_residual(self, idx: np.ndarray) -> np.ndarray:
        """(K, 3) colour minus the local table colour at flat cell indices ``idx``."""
        return self.ycc_f[idx] - self.num_f[idx] * self.inv_f[idx, None]

    def distinct(self, idx: np.ndarray) -> np.ndarray:
        """(K,) bool: the colour at ``idx`` differs from the table's by > colour_sigmas."""
        return ((self.colour_residual(idx) * self.inv_sig) ** 2).sum(axis=1) > self.thr2


def _cells(points_table_m, depth_m, occupied, rgb, *, height_min_m, colour_sigmas, window_px):
    """The grid and the table's models (:class:`_Cells`), or None (too little table)."""
    import cv2

    H, W = occupied.shape
    h2_, w2_ = H // 2, W // 2
    if h2_ < window_px or w2_ < window_px:
        return None
    # every other pixel of every other row (a view: no full-resolution arithmetic)
    h2 = np.ascontiguousarray(points_table_m[: 2 * h2_ : 2, : 2 * w2_ : 2, 2])
    v2 = np.isfinite(h2)
    h2[~v2] = 0.0
    # an object one pixel wide may fall between the samples: grow the occupied cells by one
    occ2 = cv2.dilate(
        (occupied[: 2 * h2_ : 2, : 2 * w2_ : 2] != 0).view(np.uint8),
        np.ones((3, 3), np.uint8),
    ).view(bool)
    free = v2 & ~occ2
    table = free & (np.abs(h2) < height_min_m)
    rows = np.flatnonzero(table.any(axis=1))
    cols = np.flatnonzero(table.any(axis=0))
    if len(rows) < window_px or len(cols) < window_px:
        return None
    # from here on, the table's bounding box only
    oy, ox = int(rows[0]), int(cols[0])
    box = (slice(oy, int(rows[-1]) + 1), slice(ox, int(cols[-1]) + 1))
    h2, v2, occ2, free, table = h2[box], v2[box], occ2[box], free[box], table[box]
    h2_, w2_ = h2.shape
    if table.sum() < 100:
        return None
    # the depth of the samples, read where needed
    d2 = depth_m[2 * oy : 2 * (oy + h2_) : 2, 2 * ox : 2 * (ox + w2_) : 2]
    small = cv2.resize(
        rgb[2 * oy : 2 * (oy + h2_), 2 * ox : 2 * (ox + w2_)],
        (w2_, h2_),
        interpolation=cv2.INTER_AREA,
    )  # 2x2 means
    # luma and two colour differences (linear, 10x cheaper than CIELAB)
    ycc = cv2.cvtColor(small, cv2.COLOR_RGB2YCrCb)
    tu = table.view(np.uint8)
    # the table's local height and colour: box means over its own cells
    k2 = (window_px, window_px)
    num_h = cv2.boxFilter(h2 * tu, -1, k2, normalize=False)
    num_c = cv2.boxFilter(cv2.bitwise_and(ycc, ycc, mask=tu), cv2.CV_32F, k2, normalize=False)
    den = cv2.boxFilter(tu, cv2.CV_32F, k2, normalize=False)
    inv = 1.0 / np.maximum(den, np.float32(1e-6))
    ff = free.view(np.uint8).astype(np.float32)
    hs = cv2.boxFilter(h2 * ff, -1, (3, 3), normalize=False)
    hs /= np.maximum(cv2.boxFilter(ff, -1, (3, 3), normalize=False), np.float32(1e-6))
    rise = hs - num_h * inv
    t_idx = np.flatnonzero(table)
    t_idx = t_idx[:: len(t_idx) // 1500 + 1]  # a regular subsample for the noise estimates
    z_t = d2.ravel()[t_idx] if d2.flags.c_contiguous else d2[np.divmod(t_idx, w2_)]
    c = _Cells(
        h2=h2,
        v2=v2,
        occ2=occ2,
        free=free,
        table=table,
        d2=d2,
        den=den,
        rise=rise,
        oy=oy,
        ox=ox,
        z_far=float(percentile(z_t, 95)),
        shape=(h2_, w2_),
        sig_r=_robust_sigma(rise.ravel()[t_idx]),
        num_f=num_c.reshape(-1, 3),
        inv_f=inv.ravel(),
        ycc_f=ycc.reshape(-1, 3),
        thr2=np.float32(colour_sigmas**2),
        inv_sig=np.ones(3, np.float32),
    )
    res_t = np.ascontiguousarray(c.colour_residual(t_idx).T)  # (3, K): rows contiguous
    mad = median_columns(np.abs(res_t - median_columns(res_t.T)[:, None]).T)
    c.inv_sig = 1.0 / np.maximum(MAD_TO_SIGMA * mad, 1.0)
    return c


def _peeled_parts(
    c,
    points_table_m,
    clusters,
    *,
    fx,
    fy,
    max_height_m,
    min_area_m2,
    min_samples,
    outside_m,
    tall_share,
):
    """Flat parts of clusters lying on the table outside the footprint of the cluster's tall
    part: a marker touching a box, linked to it by the clustering. (cells, cluster id) list."""
    import cv2

    h2_, w2_ = c.shape
    oy, ox = c.oy, c.ox
    r2 = np.ascontiguousarray(clusters[2 * oy : 2 * (oy + h2_) : 2, 2 * ox : 2 * (ox + w2_) : 2])
    on = r2 > 0
    if not on.any():
        return []
    low = on & (c.h2 < max_height_m)
    # a flat part is thick: a core of it survives a 3x3 erosion (the smear of a standing
    # object's silhouette into the table, a few cells wide, does not)
    core = cv2.erode(low.view(np.uint8), np.ones((3, 3), np.uint8)).view(bool)
    # ... and lies away from every tall part in the image too (a quick bound, with a margin,
    # before the footprint test): half of outside_m at the cell's depth
    r = max(int(0.5 * outside_m * 0.5 * (fx + fy) / (2.0 * c.z_far)), 1)
    core &= ~cv2.dilate(
        (on & ~low).view(np.uint8),
        cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)),
    ).view(bool)
    n = int(r2.max())
    n_core = np.bincount(r2[core], minlength=n + 1)
    if n_core[1:].max(initial=0) < min_samples // 2:
        return []
    n_low = np.bincount(r2[low], minlength=n + 1)
    n_all = np.bincount(r2[on], minlength=n + 1)
    ok = (
        (n_core >= min_samples // 2)
        & (n_low >= min_samples)
        & (n_all - n_low >= tall_share * n_all)
    )
    ok[0] = False
    if not ok.any():
        return []
    # ... and lies on the table: table cells around most of it (the floor of a bowl, low,
    # thick and away from the bowl's tall walls in the image, has none)
    core &= ok[r2]
    n_g, groups = cv2.connectedComponents(core.view(np.uint8), connectivity=8)
    gy, gx = np.nonzero(core)
    g_lab = groups[gy, gx]
    ok[:] = False
    k_ring = np.ones((7, 7), np.uint8)
    for j in np.flatnonzero(np.bincount(g_lab, minlength=n_g) >= min_samples // 2):
        if j == 0:
            continue
        jy, jx = gy[g_lab == j], gx[g_lab == j]
        y0, y1 = max(int(jy.min()) - 4, 0), min(int(jy.max()) + 5, h2_)
        x0, x1 = max(int(jx.min()) - 4, 0), min(int(jx.max()) + 5, w2_)
        sel = (groups[y0:y1, x0:x1] == j).view(np.uint8)
        ring = cv2.dilate(sel, k_ring).view(bool) & ~on[y0:y1, x0:x1]
        if ring.any() and c.table[y0:y1, x0:x1][ring].mean() >= 0.3:
            ok[int(np.bincount(r2[jy, jx]).argmax())] = True
    if not ok.any():
        return []
    idx = np.flatnonzero(ok[r2])  # the cells of those clusters
    iy, ix = np.divmod(idx, w2_)
    lab = r2[iy, ix]
    is_low = low[iy, ix]
    X = points_table_m[..., 0][2 * (iy + oy), 2 * (ix + ox)].astype(np.float64)
    Y = points_table_m[..., 1][2 * (iy + oy), 2 * (ix + ox)].astype(np.float64)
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
    if not marked.any():
        return []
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
            or float((c.d2[ys, xs] ** 2).sum()) * 4.0 / (fx * fy) < min_area_m2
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


def _flat_groups(
    c,
    *,
    fx,
    fy,
    height_min_m,
    min_area_m2,
    min_samples,
    max_height_m,
    rise_sigmas,
    min_rise_m,
    rise_noise_sigmas,
    min_side_rise_m,
    side_noise_sigmas,
    near_m,
    max_near_share,
    max_off_table,
    window_px,
):
    """Groups of free table-level cells standing out in height and colour: (cells, 0) list."""
    import cv2

    h2, v2, occ2, table, d2 = c.h2, c.v2, c.occ2, c.table, c.d2
    h2_, w2_ = c.shape
    # free cells at table level: the table, and anything lying flat on it
    low = c.free & (h2 < max_height_m) & (h2 > -height_min_m)
    cand = low & (c.den >= 0.3 * window_px**2) & (c.rise > rise_sigmas * c.sig_r)
    c_idx = np.flatnonzero(cand)
    if len(c_idx) == 0:
        return []
    s_idx = c_idx[c.distinct(c_idx)]
    seeds = np.zeros((h2_, w2_), dtype=np.uint8)
    seeds.ravel()[s_idx] = 1
    n, comp = cv2.connectedComponents(seeds, connectivity=8)  # (5x faster without stats)
    if n <= 1:
        return []
    # seen area: a sample stands for 2x2 pixels, 4 (z/fx)(z/fy)
    sy, sx = np.divmod(s_idx, w2_)
    s_lab = comp.ravel()[s_idx]
    area = np.bincount(s_lab, weights=d2[sy, sx] ** 2, minlength=n) * (4.0 / (fx * fy))
    count = np.bincount(s_lab, minlength=n)
    big = np.flatnonzero((area[1:] >= min_area_m2) & (count[1:] >= min_samples)) + 1
    if len(big) == 0:
        return []
    # what stands above the table: the objects found, and readings too high to lie flat that
    # no object took (a wall, an object's part the clustering dropped)
    above = (occ2 | (v2 & (h2 >= max_height_m))).view(np.uint8)
    k_in, k_out = np.ones((5, 5), np.uint8), np.ones((17, 17), np.uint8)
    min_rise = max(min_rise_m, rise_noise_sigmas * c.sig_r)
    min_side_rise = max(min_side_rise_m, side_noise_sigmas * c.sig_r)
    groups = []
    m = 8
    for k in big:
        in_k = s_lab == k
        ky, kx = sy[in_k], sx[in_k]
        y0, y1 = max(int(ky.min()) - m, 0), min(int(ky.max()) + 1 + m, h2_)
        x0, x1 = max(int(kx.min()) - m, 0), min(int(kx.max()) + 1 + m, w2_)
        win = (slice(y0, y1), slice(x0, x1))
        sel = (comp[win] == k).view(np.uint8)
        sb = sel.view(bool)
        inner = cv2.dilate(sel, k_in).view(bool)
        ring = cv2.dilate(sel, k_out).view(bool) & ~inner
        ring_table = ring & table[win] & ~seeds[win].view(bool)
        n_ring = int(ring.sum())
        if ring_table.sum() < 20 or n_ring == 0:
            continue
        on_table = ring & (low[win] | occ2[win])
        if 1.0 - on_table.sum() / n_ring > max_off_table:
            continue  # a table edge: the ring falls off the plane
        hb = h2[win]
        h_obj = float(np.median(hb[sb]))
        if h_obj > max_height_m:
            continue
        # the table on either side of the group's long axis: an object rises above both, a
        # step between two levels of the table (a carpet's edge) above one only
        ys, xs = np.nonzero(sb)
        ry, rx = np.nonzero(ring_table)
        cy, cx = ys.mean(), xs.mean()
        cov = np.cov(np.stack([xs - cx, ys - cy])) if len(xs) > 2 else np.eye(2)
        _, vec = np.linalg.eigh(cov)
        side = (rx - cx) * vec[0, 0] + (ry - cy) * vec[1, 0] > 0
        if side.all() or not side.any():
            continue
        hr = hb[ry, rx]
        ring_top = max(float(np.median(hr[side])), float(np.median(hr[~side])))
        if h_obj - float(np.median(hr)) < min_rise or h_obj - ring_top < min_side_rise:
            continue
        # (within near_m at the group's median depth; the window has m >= r cells of margin)
        r = int(min(near_m * 0.5 * (fx + fy) / (2.0 * float(np.median(d2[win][sb]))), m))
        near = cv2.dilate(
            above[win], cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1,) * 2)
        )
        if float(np.mean(near.view(bool)[sb])) > max_near_share:
            continue
        # grown into the colour-distinct table-level cells next to it
        gy, gx = np.nonzero(inner & low[win] & ~sb)
        grown = sb.copy()
        grown[gy, gx] = c.distinct((gy + y0) * w2_ + (gx + x0))
        groups.append((win, grown, 0))
    return groups


def flat_objects(
    points_table_m: np.ndarray,
    depth_m: np.ndarray,
    occupied: np.ndarray,
    rgb: np.ndarray,
    *,
    min_area_m2: float,
    peel_outside_m: float,
    fx: float,
    fy: float,
    height_min_m: float,
    clusters: np.ndarray | None = None,
    min_samples: int = 25,
    max_height_m: float = 0.015,
    colour_sigmas: float = 7.0,
    rise_sigmas: float = 1.0,
    min_rise_m: float = 0.003,
    rise_noise_sigmas: float = 2.5,
    min_side_rise_m: float = 0.0025,
    side_noise_sigmas: float = 1.5,
    near_m: float = 0.01,
    max_near_share: float = 0.15,
    max_off_table: float = 0.2,
    window_px: int = 21,
    peel_tall_share: float = 0.5,
    workspace_m: np.ndarray | None = None,
    xy_m: np.ndarray | None = None,
    polygon_m: np.ndarray | None = None,
) -> tuple[np.ndarray, int]:
    """Thin objects lying on the table that the pass-through dropped as table, or that the
    clustering joined to a taller object they touch.

    Parameters
    ----------
    points_table_m : ndarray, (H, W, 3) float32
        Organized cloud in the table frame (z = height above the table), metres; NaN = none.
    depth_m : ndarray, (H, W) float32
        Depth of each pixel (camera z), metres; NaN = none.
    occupied : ndarray, (H, W) bool or int
        Nonzero: pixels of the objects already found (never taken, except peeled parts of
        ``clusters``; groups near them are left out), e.g. a label image.
    rgb : ndarray, (H, W, 3) uint8
        Colour image registered to the depth image (RGB order).
    fx, fy : float
        Focal lengths (pixels).
    height_min_m : float
        The pass-through's lower height bound (the table's pixels lie below it).
    clusters : ndarray, (H, W) int, optional
        Label image of the clustered objects (0 = none): a flat part of one lying outside the
        footprint of its part taller than ``max_height_m`` (by ``peel_outside_m``; the tall
        part at least ``peel_tall_share`` of it), thick, colour-distinct from the table and of
        at least ``min_samples`` cells and ``min_area_m2`` is returned as an object of its own
        (its pixels leave the cluster). None or ``peel_outside_m`` 0: no peeling.
    min_area_m2, min_samples, max_height_m, colour_sigmas, rise_sigmas, min_rise_m,
    rise_noise_sigmas, min_side_rise_m, side_noise_sigmas, near_m, max_near_share,
    max_off_table, window_px
        See the module docstring (metres, m^2; ``min_samples`` and ``window_px`` (odd) in
        cells of 2x2 pixels).
    workspace_m, xy_m, polygon_m
        The pass-through's workspace (see
        :func:`ecgrasp.segment.passthrough.passthrough_mask`): objects keep only their pixels
        inside it.

    Returns
    -------
    labels : ndarray, (H, W) int32
        0 = none, k = the k-th object found (1..n): the flat groups, then the peeled parts.
    n : int
    """
    H, W = occupied.shape
    out = np.zeros((H, W), dtype=np.int32)
    c = _cells(
        points_table_m,
        depth_m,
        occupied,
        rgb,
        height_min_m=height_min_m,
        colour_sigmas=colour_sigmas,
        window_px=window_px,
    )
    if c is None:
        return out, 0
    parts = _flat_groups(
        c,
        fx=fx,
        fy=fy,
        height_min_m=height_min_m,
        min_area_m2=min_area_m2,
        min_samples=min_samples,
        max_height_m=max_height_m,
        rise_sigmas=rise_sigmas,
        min_rise_m=min_rise_m,
        rise_noise_sigmas=rise_noise_sigmas,
        min_side_rise_m=min_side_rise_m,
        side_noise_sigmas=side_noise_sigmas,
        near_m=near_m,
        max_near_share=max_near_share,
        max_off_table=max_off_table,
        window_px=window_px,
    )
    if clusters is not None and peel_outside_m > 0:
        parts += _peeled_parts(
            c,
            points_table_m,
            clusters,
            fx=fx,
            fy=fy,
            max_height_m=max_height_m,
            min_area_m2=min_area_m2,
            min_samples=min_samples,
            outside_m=peel_outside_m,
            tall_share=peel_tall_share,
        )
    n_found = 0
    z = points_table_m[..., 2]
    for (rows_w, cols_w), mask, k in parts:
        full = np.repeat(np.repeat(mask, 2, axis=0), 2, axis=1)
        fy0, fx0 = 2 * (rows_w.start + c.oy), 2 * (cols_w.start + c.ox)
        win = (slice(fy0, fy0 + full.shape[0]), slice(fx0, fx0 + full.shape[1]))
        full = full[: H - fy0, : W - fx0] & (out[win] == 0)
        if k == 0:  # a flat group: free pixels with a reading
            full &= np.isfinite(z[win]) & (occupied[win] == 0)
        else:  # a peeled part: its cluster's low pixels
            with np.errstate(invalid="ignore"):
                full &= (clusters[win] == k) & (z[win] < max_height_m)
        if workspace_m is not None or polygon_m is not None:
            full &= passthrough_mask(
                points_table_m[win],
                height_min_m=-np.inf,
                height_max_m=np.inf,
                workspace_m=workspace_m,
                xy_m=None if xy_m is None else xy_m[win],
                polygon_m=polygon_m,
            )
        if not full.any():
            continue
        n_found += 1
        out[win][full] = n_found
    return out, n_found
