"""The grid of ``sub`` x ``sub`` pixel cells on which ``split_touching`` looks at a cluster.

A cluster seen from near covers many pixels for the same geometry; its depth, colour and points
are averaged (or sampled) over square cells so that the crease test's pixel step is a few cells
at any depth (``ecgrasp.segment.touching``).
"""

from __future__ import annotations

import numpy as np

from ecgrasp.segment.hue import lab8

#: the least share of a cell's pixels a cluster's mean over cells divides by: a guard against
#: 0 / 0 in the cells without a pixel of it (a cell with one covers 1 / sub^2)
MIN_COVER = np.float32(1e-6)


def cell_colour_points(
    mine: np.ndarray, rgb: np.ndarray, points_table: np.ndarray, sub: int
) -> tuple[np.ndarray, np.ndarray]:
    """Mean CIELAB colour (8-bit encoding) of each cell's cluster pixels, and the table-frame
    point of its middle pixel (NaN where that pixel is not the cluster's).

    Parameters
    ----------
    mine : ndarray, (H, W) bool
        The cluster's pixels.
    rgb : ndarray, (H, W, 3) uint8
        Colour image (RGB order) of the same pixels.
    points_table : ndarray, (H, W, 3) float
        The organized cloud in the table frame (metres).
    sub : int
        Cell side (pixels).

    Returns
    -------
    lab : ndarray, (ceil(H / sub), ceil(W / sub), 3) uint8
    points : ndarray, (ceil(H / sub), ceil(W / sub), 3) float
    """
    import cv2

    m8 = pad_to(mine.astype(np.uint8), sub)
    hh, ww = m8.shape[0] // sub, m8.shape[1] // sub
    rgb_m = pad_to(rgb * mine[..., None], sub).astype(np.float32)
    if sub > 1:
        # INTER_AREA at a whole factor: the mean over each cell
        rgb_c = cv2.resize(rgb_m, (ww, hh), interpolation=cv2.INTER_AREA)
        frac = cv2.resize(m8.astype(np.float32), (ww, hh), interpolation=cv2.INTER_AREA)
        rgb_c /= np.maximum(frac, MIN_COVER)[..., None]
    else:
        rgb_c = rgb_m
    lab_c = lab8(np.clip(rgb_c + 0.5, 0, 255).astype(np.uint8))
    o = sub // 2
    pts_c = pad_to(points_table, sub)[o::sub, o::sub]
    pts_c = np.where(m8[o::sub, o::sub, None] > 0, pts_c, np.float32(np.nan))
    return lab_c, pts_c


def cell_mean(a: np.ndarray, sub: int) -> np.ndarray:
    """Mean of each ``sub`` x ``sub`` cell of a float32 image whose sides are multiples of
    ``sub`` (``cv2.INTER_AREA`` at a whole factor)."""
    import cv2

    if sub == 1:
        return a
    return cv2.resize(a, (a.shape[1] // sub, a.shape[0] // sub), interpolation=cv2.INTER_AREA)


def pad_to(a: np.ndarray, sub: int, value=0) -> np.ndarray:
    """``a`` padded at the bottom and right to multiples of ``sub`` rows and columns."""
    h, w = a.shape[:2]
    ph, pw = -h % sub, -w % sub
    if not (ph or pw):
        return a
    # (np.pad's result, without its overhead: 20 vs 5 us per call)
    out = np.empty((h + ph, w + pw, *a.shape[2:]), dtype=a.dtype)
    out[:h, :w] = a
    out[h:] = value
    out[:h, w:] = value
    return out


def cells_to_pixels(cells: np.ndarray, sub: int, mine: np.ndarray) -> np.ndarray:
    """Back on the pixel grid: each pixel of ``mine`` ((H, W) bool) takes its cell's value
    (``cells``, (ceil(H / sub), ceil(W / sub)) int); 0 elsewhere."""
    h, w = mine.shape
    up = np.repeat(np.repeat(cells, sub, axis=0), sub, axis=1)
    return np.where(mine, up[:h, :w], 0)
