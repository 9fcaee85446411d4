"""The grid of the flat-object search and the table's own models on it (steps 1 and 2 of
``flat.py``'s module docstring): cells of 2x2 pixels within the table's bounding box, the
local table height and colour, and the robust noise of the rise and of the colour residual."""

from __future__ import annotations

import numpy as np

from ecgrasp.segment.flat_rules import FlatRules
from ecgrasp.stats import percentile, robust_sigma, robust_sigma_columns

#: a floor under the box filters' cell counts (float32, as they are): no division by zero
#: where a box holds no cell
_TINY = np.float32(1e-6)
#: about this many table cells, a regular subsample, estimate the noise (for speed)
_NOISE_SAMPLES = 1500
#: the table's far depth is its cells' 95th percentile (a robust maximum)
_FAR_PERCENTILE = 95


def block_means(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The mean of the finite values of each 2x2 block of ``x`` ((H, W) float; an odd last
    row or column is left out) and their count: ((H // 2, W // 2) float32, 0 where the
    count is 0; (H // 2, W // 2) uint8, 0-4). A block is the same block when the image is
    mirrored or turned by a multiple of 90 degrees (an even height and width), where every
    other pixel would not be."""
    import cv2

    h, w = x.shape[0] // 2, x.shape[1] // 2
    x0 = np.array(x[: 2 * h, : 2 * w], dtype=np.float32)  # (a contiguous copy)
    ok = np.isfinite(x0)
    cv2.patchNaNs(x0, 0.0)  # (10x faster than np.where)
    if np.isinf(x0).any():  # (an infinite value is no reading either)
        x0[~ok] = 0.0
    ok = ok.view(np.uint8)
    # the four pixels of each block in one order: (0, 0), (0, 1), (1, 0), (1, 1)
    total = x0[0::2, 0::2] + x0[0::2, 1::2]
    total += x0[1::2, 0::2]
    total += x0[1::2, 1::2]
    count = ok[0::2, 0::2] + ok[0::2, 1::2]
    count += ok[1::2, 0::2]
    count += ok[1::2, 1::2]
    return total / np.maximum(count, 1), count  # (a block without a reading has total 0)


def block_means_at(x: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """``block_means(x)[0][rows, cols]`` without the other blocks: (K,) float32, the mean of
    the finite values of the 2x2 blocks (rows, cols) ((K,) int, in blocks) of ``x`` ((H, W)
    float), the same numbers (the same order of sums)."""
    W = x.shape[1]
    flat = np.ascontiguousarray(x).ravel()
    first = 2 * np.asarray(rows) * W + 2 * np.asarray(cols)
    total = count = None
    for i in (first, first + 1, first + W, first + W + 1):  # (0, 0), (0, 1), (1, 0), (1, 1)
        v = flat.take(i).astype(np.float32, copy=False)
        ok = np.isfinite(v)
        v = np.where(ok, v, np.float32(0.0))
        total = v if total is None else total + v
        count = ok.view(np.uint8) if count is None else count + ok.view(np.uint8)
    return total / np.maximum(count, 1)


def block_any(mask: np.ndarray) -> np.ndarray:
    """(H // 2, W // 2) bool: a pixel of the 2x2 block is set in ``mask`` ((H, W) bool)."""
    h, w = mask.shape[0] // 2, mask.shape[1] // 2
    return (
        mask[0 : 2 * h : 2, 0 : 2 * w : 2]
        | mask[1 : 2 * h : 2, 0 : 2 * w : 2]
        | mask[0 : 2 * h : 2, 1 : 2 * w : 2]
        | mask[1 : 2 * h : 2, 1 : 2 * w : 2]
    )


def _robust_sigma(x: np.ndarray, *, max_samples: int = 2000) -> float:
    """1.4826 x the median absolute deviation of ``x`` (1-D), on a regular subsample."""
    if len(x) > max_samples:
        x = x[:: len(x) // max_samples + 1]
    return robust_sigma(x)


class Cells:
    """The grid (cells of 2x2 pixels: their mean height, depth and colour, within the table's
    bounding box) with the table's local models; ``oy, ox`` = the box's first cell."""

    def __init__(self, **kw):
        self.__dict__.update(kw)

    def depth_at(self, iy: np.ndarray, ix: np.ndarray) -> np.ndarray:
        """(K,) float32: the mean depth (metres) of the cells (iy, ix) ((K,) int) of the grid
        (read where needed: a few groups' cells)."""
        return block_means_at(self.depth_m, np.asarray(iy) + self.oy, np.asarray(ix) + self.ox)

    def colour_residual(self, idx: np.ndarray) -> np.ndarray:
        """(K, 3) colour minus the local table colour at flat cell indices ``idx``."""
        return self.ycc_f[idx] - self.num_f[idx] * self.inv_f[idx, None]

    def distinct(self, idx: np.ndarray) -> np.ndarray:
        """(K,) bool: the colour at ``idx`` differs from the table's by > colour_sigmas."""
        return ((self.colour_residual(idx) * self.inv_sig) ** 2).sum(axis=1) > self.thr2


def _table_grid(points_table_m, occupied, *, height_min_m, window_px, min_table_cells):
    """The cells' heights within the table's bounding box, or None (too little table: a box
    narrower than ``window_px`` or fewer than ``min_table_cells`` table cells):
    ``(h2, v2, occ2, free, table, oy, ox)``, (h, w) views (heights float32, metres, 0 where
    ``v2`` says no reading; the rest bool) and the box's first cell."""
    import cv2

    H, W = occupied.shape
    h2_, w2_ = H // 2, W // 2
    if h2_ < window_px or w2_ < window_px:
        return None
    # each cell is a 2x2 block of pixels: its height the mean of the block's readings
    h2, n2 = block_means(points_table_m[..., 2])
    v2 = n2 > 0
    # a cell is occupied when a pixel of its block is, and grown by one cell: the depth and
    # the colour are not exactly registered at an object's edge
    occ2 = cv2.dilate(block_any(occupied != 0).view(np.uint8), np.ones((3, 3), np.uint8)).view(bool)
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
    if table.sum() < min_table_cells:
        return None
    return h2, v2, occ2, free, table, oy, ox


def table_cells(points_table_m, depth_m, occupied, rgb, rules: FlatRules, *, height_min_m):
    """The grid and the table's models (:class:`Cells`), or None (too little table)."""
    import cv2

    window_px = rules.window_px
    grid = _table_grid(
        points_table_m,
        occupied,
        height_min_m=height_min_m,
        window_px=window_px,
        min_table_cells=rules.min_table_cells,
    )
    if grid is None:
        return None
    h2, v2, occ2, free, table, oy, ox = grid
    h2_, w2_ = h2.shape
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
    inv = 1.0 / np.maximum(den, _TINY)
    ff = free.view(np.uint8).astype(np.float32)
    hs = cv2.boxFilter(h2 * ff, -1, (3, 3), normalize=False)
    hs /= np.maximum(cv2.boxFilter(ff, -1, (3, 3), normalize=False), _TINY)
    rise = hs - num_h * inv
    t_idx = np.flatnonzero(table)
    t_idx = t_idx[:: len(t_idx) // _NOISE_SAMPLES + 1]  # (a regular subsample)
    z_t = block_means_at(depth_m, t_idx // w2_ + oy, t_idx % w2_ + ox)
    c = Cells(
        h2=h2,
        v2=v2,
        occ2=occ2,
        free=free,
        table=table,
        depth_m=depth_m,
        den=den,
        rise=rise,
        oy=oy,
        ox=ox,
        z_far=float(percentile(z_t, _FAR_PERCENTILE)),
        shape=(h2_, w2_),
        sig_r=_robust_sigma(rise.ravel()[t_idx]),
        num_f=num_c.reshape(-1, 3),
        inv_f=inv.ravel(),
        ycc_f=ycc.reshape(-1, 3),
        thr2=np.float32(rules.colour_sigmas**2),
        inv_sig=np.ones(3, np.float32),
    )
    res_t = np.ascontiguousarray(c.colour_residual(t_idx).T)  # (3, K): rows contiguous
    c.inv_sig = 1.0 / np.maximum(robust_sigma_columns(res_t.T), 1.0)
    return c
