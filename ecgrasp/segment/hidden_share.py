"""How much of an object's outline in the image a nearer surface hides.

An object standing behind a nearer one shows the camera only the part the nearer one leaves
free: its footprint is what is seen, and the object may reach further behind the occluder. Along
its outline in the image, the pixels just outside it then read nearer than the object (the
occluder's face) instead of farther (the table or what stands behind it).
"""

from __future__ import annotations

import numpy as np

from ecgrasp.segment.hue import padded_box


def hidden_outline_share(
    labels: np.ndarray,
    depth_m: np.ndarray,
    object_id: int,
    *,
    ring_px: int = 2,
    nearer_m: float = 0.02,
) -> float:
    """The share of the ring of pixels around an object's pixels (``ring_px`` wide) that read
    more than ``nearer_m`` nearer than the object's nearest reading beside them: the part of
    its outline behind a nearer surface. NaN when the object has no pixels or no ring pixel
    has a reading.

    Parameters
    ----------
    labels : ndarray, (H, W) int
        Objects 1..n, 0 = none (the segment artifact's label image).
    depth_m : ndarray, (H, W) float
        The registered depth, metres (NaN or 0 = no reading).
    object_id : int
        The object (its label).

    Returns
    -------
    float in [0, 1], or NaN
    """
    import cv2

    mine = labels == object_id
    if not mine.any():
        return float("nan")
    ys, xs = np.nonzero(mine)
    box = padded_box(
        int(ys.min()), int(ys.max()) + 1, int(xs.min()), int(xs.max()) + 1,
        pad=ring_px + 1, shape=labels.shape,
    )  # fmt: skip
    m = mine[box].astype(np.uint8)
    d = np.asarray(depth_m[box], dtype=np.float64)
    d = np.where(np.isfinite(d) & (d > 0), d, np.nan)
    kernel = np.ones((2 * ring_px + 1, 2 * ring_px + 1), np.uint8)
    ring = cv2.dilate(m, kernel).astype(bool) & ~m.astype(bool)
    # the object's nearest reading within the ring's reach of each ring pixel (an erosion of
    # the depth, the object's pixels only: elsewhere +inf)
    own = np.where(m.astype(bool) & np.isfinite(d), d, np.inf).astype(np.float32)
    near_own = cv2.erode(own, kernel)
    seen = ring & np.isfinite(d) & np.isfinite(near_own)
    n = int(np.count_nonzero(seen))
    if n == 0:
        return float("nan")
    nearer = seen & (d < near_own - nearer_m)
    return float(np.count_nonzero(nearer)) / n
