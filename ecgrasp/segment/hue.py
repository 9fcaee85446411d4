"""Colour comparisons of image regions: CIELAB, hue angles, the colours of the objects around.

The passes that judge a region by its colour against the table and the objects next to it
(coloured.py, smear.py) share these.
"""

from __future__ import annotations

import numpy as np

from ecgrasp.stats import median_columns, sorted_unique


def lab8(rgb: np.ndarray) -> np.ndarray:
    """(..., 3) uint8 CIELAB in OpenCV's 8-bit encoding (L x 255 / 100; a and b offset by
    128) of uint8 RGB pixels (..., 3): the one colour conversion the passes read, on the
    pixels each one looks at (a whole frame's costs 2.9 ms, more than all of a frame's
    conversions of the pixels the passes read, 0.4 ms)."""
    import cv2

    shape = np.shape(rgb)
    lab = cv2.cvtColor(np.ascontiguousarray(rgb).reshape(-1, 1, 3), cv2.COLOR_RGB2LAB)
    return lab.reshape(shape)


def cielab(rgb: np.ndarray) -> np.ndarray:
    """(..., 3) float32 CIELAB (L in 0..100, a and b signed) of uint8 RGB pixels."""
    lab = lab8(rgb).astype(np.float32)
    lab[..., 0] *= 100.0 / 255.0
    lab[..., 1:] -= 128.0
    return lab


def hue_gap_deg(ab: np.ndarray, ab_other: np.ndarray) -> np.ndarray:
    """Absolute difference, degrees in [0, 180], of the hue angles atan2(b, a)."""
    d = np.degrees(
        np.arctan2(ab[..., 1], ab[..., 0]) - np.arctan2(ab_other[..., 1], ab_other[..., 0])
    )
    return np.abs((d + 180.0) % 360.0 - 180.0)


def padded_box(
    y0: int, y1: int, x0: int, x1: int, *, pad: int, shape: tuple[int, int]
) -> tuple[slice, slice]:
    """Rows y0..y1-1 and columns x0..x1-1 of an image of ``shape``, with ``pad`` of margin."""
    return (
        slice(max(y0 - pad, 0), min(y1 + pad, shape[0])),
        slice(max(x0 - pad, 0), min(x1 + pad, shape[1])),
    )


def neighbour_colours(
    mine: np.ndarray,
    box: tuple[slice, slice],
    labels: np.ndarray,
    rgb: np.ndarray,
    depth_m: np.ndarray,
    *,
    ring_px: int,
) -> list[tuple[int, np.ndarray, float]]:
    """The objects with pixels within ``ring_px`` of the pixels ``mine`` (a boolean image of
    the image's ``box``, which leaves ``ring_px`` of margin around them): (object, median
    CIELAB (a, b) of its pixels there, their median depth in metres or NaN)."""
    import cv2

    kernel = np.ones((2 * ring_px + 1, 2 * ring_px + 1), np.uint8)
    ring = (cv2.dilate(mine.astype(np.uint8), kernel) > 0) & ~mine
    nb_lab = labels[box][ring]
    nb_ab = cielab(rgb[box][ring])[:, 1:]
    nb_z = depth_m[box][ring]
    found = []
    for q in sorted_unique(nb_lab[nb_lab > 0]):
        of_q = nb_lab == q
        q_z = nb_z[of_q]
        q_z = q_z[q_z > 0]  # (False for NaN)
        depth = float(np.median(q_z)) if len(q_z) else float("nan")
        found.append((int(q), median_columns(nb_ab[of_q]), depth))
    return found


def gap_to_free_surroundings(
    mine: np.ndarray, box: tuple[slice, slice], labels: np.ndarray, rgb: np.ndarray, *, ring_px: int
) -> float:
    """CIELAB distance of the mean colour of the pixels ``mine`` (a boolean image of the
    image's ``box``) from the median colour of the free pixels (no object's) within
    ``ring_px`` of them; NaN when there are none."""
    import cv2

    kernel = np.ones((2 * ring_px + 1, 2 * ring_px + 1), np.uint8)
    free = (cv2.dilate(mine.astype(np.uint8), kernel) > 0) & ~mine & (labels[box] == 0)
    if not free.any():
        return float("nan")
    lab = cielab(np.asarray(rgb)[box][mine]).mean(axis=0)
    around = median_columns(cielab(np.asarray(rgb)[box][free]))
    return float(np.linalg.norm(lab - around))
