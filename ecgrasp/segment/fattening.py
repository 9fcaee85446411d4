"""A stereo camera's fattened edges: background pixels that read the nearer object's depth.

A stereo camera matches windows of its two infrared images; a window that straddles a depth
edge is dominated by the nearer surface, so the first one or two background pixels beyond an
object's silhouette read the object's depth (edge fattening). They cluster with the object,
1-2 px all round it: for a small or distant object a fifth of its pixels, and a sliver of them
left beside an object whose own pixels were dropped is a cluster on no object.

Their colour gives them away: the colour image shows the background there. A cluster's pixel
is fattened when

- it lies on the cluster's outline against the free readings, beside a pixel that reads more
  than ``jump_m`` farther, has no reading, or was fattened itself (the next ring out);
- its chromaticity (``chromaticity``: the colour without its brightness, so that a shaded
  face of the object is still the object's colour) lies nearer the free pixels' mean within
  ``window_px`` than the cluster's inner pixels' mean there (two pixels in; one in, for a
  thin cluster without them), by the factor ``closer``;
- the window holds the inner pixels of that cluster only (not of two objects a few pixels
  apart);
- and the mean chromaticities of those free and inner pixels differ by
  ``min_contrast`` or more (an object of the table's colour keeps its outline).

The test runs ``rings`` times, one ring of the outline at a time.
"""

from __future__ import annotations

import numpy as np

from ecgrasp.segment.hue import padded_box

#: the 4-neighbourhood (OpenCV is imported where it is used, as in the other passes)
_CROSS = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=np.uint8)


def chromaticity(rgb: np.ndarray) -> np.ndarray:
    """(..., 3) float32: 100 r / (r + g + b) and likewise for g and b, of RGB pixels (the sum
    floored at 30 of 255, so that the noise of near-black pixels does not swing it): the same
    for a surface in light and in shade."""
    c = np.asarray(rgb, dtype=np.float32)
    return 100.0 * c / np.maximum(c.sum(axis=-1, keepdims=True), 30.0)


def _beside(mask: np.ndarray) -> np.ndarray:
    """(h, w) bool: pixels of ``mask`` or with a 4-neighbour in it."""
    import cv2

    return cv2.dilate(mask.view(np.uint8), _CROSS).view(bool)


def _integral(mask: np.ndarray, rgba: np.ndarray) -> np.ndarray:
    """(h+1, w+1, 4) int32: the integral image of ``rgba`` (RGB and alpha 255, uint8) over the
    pixels of ``mask`` (h, w) bool: one sums the colours and counts the pixels."""
    import cv2

    return cv2.integral(cv2.bitwise_and(rgba, rgba, mask=mask.view(np.uint8)))


def _window_sums(
    integ: np.ndarray, rr: np.ndarray, cc: np.ndarray, window_px: int
) -> tuple[np.ndarray, np.ndarray]:
    """At pixels (rr, cc): over the ``window_px`` window around each (cut at the borders), how
    many pixels of a mask there are, (m,) float32, and their RGB sum (m, 3) float32, from the
    mask's :func:`_integral`."""
    h, w = integ.shape[0] - 1, integ.shape[1] - 1
    r = window_px // 2
    y0, y1 = np.maximum(rr - r, 0), np.minimum(rr + r + 1, h)
    x0, x1 = np.maximum(cc - r, 0), np.minimum(cc + r + 1, w)
    total = (integ[y1, x1] - integ[y0, x1] - integ[y1, x0] + integ[y0, x0]).astype(np.float32)
    return total[:, 3] / 255.0, total[:, :3]


def _inner_pixels(lab: np.ndarray, taken: np.ndarray) -> np.ndarray:
    """(h, w) bool: the clusters' inner pixels, whose every 4-neighbour and theirs are of the
    same cluster (2 px in); for a thin cluster without them, those 1 px in."""
    import cv2

    labf = lab.astype(np.float32)
    inner1 = taken & (cv2.erode(labf, _CROSS) == cv2.dilate(labf, _CROSS))
    inner2 = cv2.erode(inner1.view(np.uint8), _CROSS).view(bool)
    thin = np.bincount(lab[inner2], minlength=int(lab.max()) + 1) == 0
    thin[0] = False
    if not thin.any():
        return inner2
    return inner2 | (inner1 & thin[lab])


def _one_cluster_within(inner: np.ndarray, lab: np.ndarray, window_px: int) -> np.ndarray:
    """(h, w) bool: pixels whose window holds the inner pixels of one cluster at most (where
    it holds two clusters', their mean is neither's: such outline pixels, of two objects a
    few pixels apart, are left as they are)."""
    import cv2

    window = np.ones((window_px, window_px), np.uint8)
    inner_lab = np.where(inner, lab, 0).astype(np.float32)
    lowest = -cv2.dilate(np.where(inner, -inner_lab, -np.inf).astype(np.float32), window)
    return cv2.dilate(inner_lab, window) == lowest


def _work_box(mask: np.ndarray, margin: int) -> tuple[slice, slice]:
    """Where the work lies: the bounding box of ``mask``'s pixels (some), ``margin`` around."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    return padded_box(rows[0], rows[-1] + 1, cols[0], cols[-1] + 1, pad=margin, shape=mask.shape)


def _farther_beside(depth_m: np.ndarray, taken: np.ndarray, jump_m: float) -> np.ndarray:
    """(h, w) bool: the clusters' pixels with a free 4-neighbour that reads ``jump_m`` farther
    than they do, or nothing."""
    import cv2

    far = np.nan_to_num(depth_m, nan=np.inf, posinf=np.inf)
    far[taken] = -np.inf
    with np.errstate(invalid="ignore"):
        return taken & (cv2.dilate(far, _CROSS) > depth_m + jump_m)


def fattened_pixels(
    labels: np.ndarray,
    depth_m: np.ndarray,
    rgb: np.ndarray,
    *,
    jump_m: float = 0.02,
    rings: int = 2,
    window_px: int = 7,
    closer: float = 0.5,
    min_contrast: float = 12.0,
) -> np.ndarray:
    """The clusters' fattened pixels (the module docstring's rules).

    Parameters
    ----------
    labels : ndarray, (H, W) int
        Clusters 1..n, 0 = none (the free pixels: the background a cluster may fatten into).
    depth_m : ndarray, (H, W) float32
        Camera-frame depth, metres (NaN = none).
    rgb : ndarray, (H, W, 3) uint8
        The registered colour image.
    jump_m, rings, window_px, closer, min_contrast
        See the module docstring.

    Returns
    -------
    ndarray, (H, W) bool
        The clusters' pixels that are their fattened edges.
    """
    import cv2

    out = np.zeros(np.shape(labels), dtype=bool)
    taken_all = np.asarray(labels) > 0
    if rings <= 0 or not taken_all.any():
        return out
    box = _work_box(taken_all, window_px // 2 + rings + 1)
    lab = np.asarray(labels)[box]
    taken = taken_all[box]
    depth = np.ascontiguousarray(np.asarray(depth_m)[box], dtype=np.float32)
    colour = np.ascontiguousarray(np.asarray(rgb)[box], dtype=np.uint8)
    rgba = cv2.cvtColor(colour, cv2.COLOR_RGB2RGBA)  # alpha 255: the count, times 255
    inner = _inner_pixels(lab, taken)
    one_cluster = _one_cluster_within(inner, lab, window_px)
    free = ~taken
    farther = _farther_beside(depth, taken, jump_m)
    integ_in = _integral(inner, rgba)
    cluster = taken.copy()
    edge_of = free.copy()
    fat = np.zeros(free.shape, dtype=bool)
    for _ in range(rings):
        # (the inner pixels, the clusters' reference, stay: no cluster is emptied)
        rr, cc = np.nonzero(
            cluster & ~inner & _beside(edge_of) & (farther | _beside(fat)) & one_cluster
        )
        if not len(rr):
            break
        bg = edge_of & ~_beside(cluster)  # the background beyond the outlines' own pixels
        n_i, sum_in = _window_sums(integ_in, rr, cc, window_px)
        n_o, sum_out = _window_sums(_integral(bg, rgba), rr, cc, window_px)
        c_in = chromaticity(sum_in / np.maximum(n_i, 1.0)[:, None])
        c_out = chromaticity(sum_out / np.maximum(n_o, 1.0)[:, None])
        px = chromaticity(colour[rr, cc])
        d_in = np.linalg.norm(px - c_in, axis=1)
        d_out = np.linalg.norm(px - c_out, axis=1)
        contrast = np.linalg.norm(c_in - c_out, axis=1)
        hit = (n_i > 0) & (n_o > 0) & (contrast >= min_contrast) & (d_out < closer * d_in)
        if not hit.any():
            break
        fat[rr[hit], cc[hit]] = True
        cluster[rr[hit], cc[hit]] = False
        edge_of[rr[hit], cc[hit]] = True
    out[box] = fat
    return out


def trim_fattened(
    labels: np.ndarray,
    n: int,
    depth_m: np.ndarray,
    rgb: np.ndarray,
    **options,
) -> int:
    """Free every cluster's fattened pixels (:func:`fattened_pixels`), in place.

    Parameters
    ----------
    labels : ndarray, (H, W) int32
        Clusters 1..n, 0 = none; the fattened pixels are set to 0.
    n : int
    depth_m : ndarray, (H, W) float32
        Camera-frame depth, metres (NaN = none).
    rgb : ndarray, (H, W, 3) uint8
        The registered colour image.
    **options
        Thresholds of :func:`fattened_pixels`.

    Returns
    -------
    int
        How many pixels were freed.
    """
    if n <= 0:
        return 0
    fat = fattened_pixels(labels, depth_m, rgb, **options)
    labels[fat] = 0
    return int(fat.sum())
