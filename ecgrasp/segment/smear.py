"""Smears of mixed pixels behind an object's edge: small clusters that are not objects.

Behind the silhouette of an object a depth camera returns readings between the object's edge
and the surface behind it (a time-of-flight pixel mixes the two returns; a stereo or
structured-light camera interpolates across the edge). Where they are not fringe of either
side they cluster on their own: a strip along a cup's far rim, a sliver beside a mug. Three
things give such a smear away, together:

- its readings lie along the camera's rays, so the surface they make contains the line of
  sight: many of its pixels (a quarter or more; a real surface only along its outline) see
  their "surface" edge-on (:func:`grazing_pixels`);
- it reaches down to the table behind the edge;
- its pixels show the colour of what is really there, the table behind or the object whose
  edge it is: its mean colour is the table's around it, or the hue of an object it borders.

A small object's sliver past an occluder may be seen edge-on and reach the table too (the
limb of a sphere), but it shows its own colour; a grey one has no hue to share.
"""

from __future__ import annotations

import numpy as np

from ecgrasp.segment.hue import (
    cielab,
    gap_to_free_surroundings,
    hue_gap_deg,
    neighbour_colours,
    padded_box,
)
from ecgrasp.stats import percentile


def grazing_pixels(
    points_camera_m: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    *,
    max_cos: float = 0.26,
) -> np.ndarray:
    """Which of the pixels (rows, cols) see their surface within acos(``max_cos``) of edge-on.

    The normal at a pixel is the cross product of the central differences of the organized
    cloud along the row and along the column; the pixel grazes when ``|n . r| < max_cos`` for
    the unit ray ``r`` through its point (0.26: more than 75 degrees from facing the camera).
    Pixels on the image border or with a neighbour without a reading are not grazing.

    Parameters
    ----------
    points_camera_m : ndarray, (H, W, 3) float
        Organized cloud in the camera frame, metres; NaN without a reading.
    rows, cols : ndarray, (N,) int
    max_cos : float

    Returns
    -------
    ndarray, (N,) bool
    """
    h, w = points_camera_m.shape[:2]
    rows = np.asarray(rows)
    cols = np.asarray(cols)
    inner = (rows > 0) & (rows < h - 1) & (cols > 0) & (cols < w - 1)
    out = np.zeros(len(rows), dtype=bool)
    r, c = rows[inner], cols[inner]
    if not len(r):
        return out
    p = points_camera_m[r, c].astype(np.float64)
    du = points_camera_m[r, c + 1].astype(np.float64) - points_camera_m[r, c - 1]
    dv = points_camera_m[r + 1, c].astype(np.float64) - points_camera_m[r - 1, c]
    n = np.cross(du, dv)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = np.abs((n * p).sum(axis=1)) / (np.linalg.norm(n, axis=1) * np.linalg.norm(p, axis=1))
        out[inner] = cos < max_cos  # (False where a neighbour has no reading: NaN)
    return out


def is_smear(
    labels: np.ndarray,
    object_id: int,
    points_camera_m: np.ndarray,
    heights_m: np.ndarray,
    rgb: np.ndarray,
    *,
    pixels: tuple[np.ndarray, np.ndarray] | None = None,
    min_grazing: float = 0.25,
    low_m: float = 0.015,
    table_delta_e: float = 8.0,
    same_hue_deg: float = 10.0,
    grey_chroma: float = 8.0,
    ring_px: int = 5,
) -> bool:
    """Whether the cluster ``object_id`` is a smear of mixed pixels behind an object's edge.

    It is when at least ``min_grazing`` of its pixels see their surface edge-on
    (:func:`grazing_pixels`), the lowest 5 % of its heights reach below ``low_m``, and its
    mean CIELAB colour is within ``table_delta_e`` of the median colour of the free pixels
    (no object's) within ``ring_px`` around it, or its hue within ``same_hue_deg`` of that of
    an object it borders (that object's pixels within ``ring_px``; both of chroma at least
    ``grey_chroma``).

    Parameters
    ----------
    labels : ndarray, (H, W) int
        Objects (0 = none), ``object_id`` among them.
    points_camera_m : ndarray, (H, W, 3) float
        Organized cloud in the camera frame, metres; NaN without a reading.
    heights_m : ndarray, (H, W) float
        Height above the table, metres.
    rgb : ndarray, (H, W, 3) uint8
        Registered colour image (RGB order).
    pixels : (rows, cols) of int ndarrays, optional
        The cluster's pixels, where the caller has them (else found in ``labels``).

    Returns
    -------
    bool
    """
    rows, cols = np.nonzero(labels == object_id) if pixels is None else pixels
    if not len(rows):
        return False
    if grazing_pixels(points_camera_m, rows, cols).mean() < min_grazing:
        return False
    if percentile(heights_m[rows, cols], 5) >= low_m:
        return False
    box = padded_box(
        rows.min(), rows.max() + 1, cols.min(), cols.max() + 1, pad=ring_px, shape=labels.shape
    )
    mine = labels[box] == object_id
    if gap_to_free_surroundings(mine, box, labels, rgb, ring_px=ring_px) < table_delta_e:
        return True  # the colour of the table behind (False for NaN: no free pixel)
    ab = cielab(np.asarray(rgb)[rows, cols])[:, 1:].mean(axis=0)
    if np.hypot(*ab) < grey_chroma:
        return False  # grey: no hue to share with the edge
    depth = points_camera_m[..., 2]
    return any(
        np.hypot(*q_ab) >= grey_chroma and hue_gap_deg(ab, q_ab) < same_hue_deg
        for _, q_ab, _ in neighbour_colours(mine, box, labels, rgb, depth, ring_px=ring_px)
    )
