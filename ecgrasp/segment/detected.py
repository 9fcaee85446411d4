"""Detected objects: the points of a detection box, cleaned down to the object itself.

A detection box also covers the table (removed by the pass-through filter) and bits of the
objects around and behind it. The object is the connected component (see
:mod:`ecgrasp.segment.cluster`) with the most pixels inside the box, plus every other
component lying mostly inside it (an object cut in two by a thin occluder). A component with
most of its pixels inside the box is taken whole (the box may clip the object's rim); the best
one otherwise only with its part inside the box (two touching objects merged into one
component).
"""

from __future__ import annotations

import numpy as np


def box_pixels(box_xyxy_px: np.ndarray, shape: tuple[int, int], *, margin: float = 0.0):
    """Integer ``(r0, r1, c0, c1)`` slice bounds of a box grown by ``margin`` of its size."""
    h, w = shape
    x0, y0, x1, y1 = (float(v) for v in box_xyxy_px)
    mx, my = margin * (x1 - x0), margin * (y1 - y0)
    c0 = int(np.clip(np.floor(x0 - mx), 0, w))
    c1 = int(np.clip(np.ceil(x1 + mx), 0, w))
    r0 = int(np.clip(np.floor(y0 - my), 0, h))
    r1 = int(np.clip(np.ceil(y1 + my), 0, h))
    return r0, r1, c0, c1


def assign_detections(
    components: np.ndarray,
    boxes_xyxy_px: np.ndarray,
    *,
    min_points: int,
    margin: float = 0.05,
    whole_share: float = 0.75,
) -> tuple[list[np.ndarray | None], np.ndarray]:
    """Cut each detection's object out of the component image.

    Parameters
    ----------
    components : ndarray, (H, W) int
        Connected components of the pass-through pixels, 0 = none.
    boxes_xyxy_px : ndarray, (N, 4) float
        Detection boxes in this image's pixels, in the order they are served (best score
        first).
    min_points : int
        A detection whose best component has fewer pixels in the box gets no object.
    margin : float
        The box is grown by this share of its size before cutting.
    whole_share : float
        Take the whole component when at least this share of it is inside the grown box.

    Returns
    -------
    masks : list of (H, W) bool ndarray or None
        The object's pixels for each box (``None``: nothing above the table in it).
    remaining : ndarray, (H, W) int32
        ``components`` without the pixels given to detections (for the clustering).
    """
    remaining = np.array(components, dtype=np.int32, copy=True)
    shape = remaining.shape
    masks: list[np.ndarray | None] = []
    for box in np.asarray(boxes_xyxy_px, dtype=np.float64).reshape(-1, 4):
        r0, r1, c0, c1 = box_pixels(box, shape, margin=margin)
        if r1 <= r0 or c1 <= c0:
            masks.append(None)
            continue
        window = remaining[r0:r1, c0:c1]
        counts = np.bincount(window.ravel())
        counts[0] = 0
        if counts.sum() == 0 or counts.max() < min_points:
            masks.append(None)
            continue
        k = int(np.argmax(counts))
        totals = np.bincount(remaining.ravel(), minlength=len(counts))[: len(counts)]
        # every component of at least min_points lying mostly inside the box is part of the
        # object (an object cut in two by a thin occluder), the best one in any case
        whole = np.flatnonzero((totals >= min_points) & (counts >= whole_share * totals))
        whole = whole[whole > 0]
        mask = np.isin(remaining, whole) if len(whole) else np.zeros(shape, dtype=bool)
        if k not in whole:
            mask[r0:r1, c0:c1] |= window == k
        remaining[mask] = 0
        masks.append(mask)
    return masks, remaining
