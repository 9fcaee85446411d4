"""An object's fringe: readings next to an object, in the image and in 3-D, that belong to it.

Where a depth edge or a shaded side leaves readings of an object outside its cluster (mixed
pixels, a dark face that reads sparsely), they lie next to the object's pixels in the image
and within a couple of centimetres of its points. A pass that makes new objects out of
leftover readings (dark.py, coloured.py) must not count them.
"""

from __future__ import annotations

import numpy as np

from ecgrasp.segment.nearest import within_distance


def fringe_readings(
    readings: np.ndarray,
    labels: np.ndarray,
    points_m: np.ndarray,
    *,
    near_px: int,
    near_m: float,
) -> np.ndarray:
    """Readings within ``near_m`` in 3-D of an object pixel within ``near_px`` in the image.

    Parameters
    ----------
    readings : ndarray, (H, W) bool
        The readings to test.
    labels : ndarray, (H, W) int
        Objects (0 = none).
    points_m : ndarray, (H, W, 3) float
        Organized cloud (any frame), metres; NaN where there is no reading.
    near_px, near_m : int, float

    Returns
    -------
    ndarray, (H, W) bool
        The fringe: a subset of ``readings``.
    """
    import cv2

    out = np.zeros(readings.shape, dtype=bool)
    kernel = np.ones((2 * near_px + 1, 2 * near_px + 1), np.uint8)
    obj_near = (cv2.dilate(readings.astype(np.uint8), kernel) > 0) & (labels > 0)
    obj_near &= np.isfinite(points_m[..., 2])
    rr, cc = np.nonzero(readings & (cv2.dilate(obj_near.astype(np.uint8), kernel) > 0))
    if len(rr):
        near = within_distance(points_m[obj_near], points_m[rr, cc], distance=near_m)
        out[rr[near], cc[near]] = True
    return out
