"""The table's own far edge: a low strip at the border of the table's extent, of its colour.

The table is one fitted plane; where the real table bends or the camera's depth drifts off
that plane (far from the camera, toward the far edge), a strip of the table reads 1-2 cm
above it, too high for the pass-through and too large (20-75 cm^2 in the `uois` frames) for
the small-cluster rule. It lies at the border of the table's extent, it stays low, and it
shows the table's colour: the table around it, not an object on it.
"""

from __future__ import annotations

import numpy as np

from ecgrasp.segment.convex import inside_depth
from ecgrasp.segment.hue import gap_to_free_surroundings, padded_box


def is_table_edge(
    rows: np.ndarray,
    cols: np.ndarray,
    xy_table_m: np.ndarray,
    labels: np.ndarray,
    object_id: int,
    rgb: np.ndarray,
    table_hull_m: np.ndarray,
    *,
    edge_m: float = 0.01,
    ring_px: int = 8,
    max_delta_e: float = 8.0,
) -> bool:
    """Whether the low cluster ``object_id`` is a strip of the table's own edge.

    It is when some of its points lie within ``edge_m`` of the border of the table's extent
    (or outside it) and its mean CIELAB colour is within ``max_delta_e`` of the median colour
    of the free pixels (no object's) within ``ring_px`` of it. The caller decides what low
    is (its top under ``SegmentParams.small_low_top_m``).

    Parameters
    ----------
    rows, cols : ndarray, (N,) int
        The cluster's pixels.
    xy_table_m : ndarray, (N, 2) float
        Their points in the table plane, metres.
    labels : ndarray, (H, W) int
        Objects (0 = none), ``object_id`` among them.
    object_id : int
    rgb : ndarray, (H, W, 3) uint8
        Registered colour image (RGB order).
    table_hull_m : ndarray, (K, 2) float
        The table's extent in the table plane (convex hull of its inlier pieces), metres.

    Returns
    -------
    bool
    """
    if len(rows) == 0 or len(table_hull_m) < 3:
        return False
    hull = np.asarray(table_hull_m, dtype=np.float32).reshape(-1, 1, 2)
    if float(inside_depth(hull, np.asarray(xy_table_m, dtype=np.float64)).min()) >= edge_m:
        return False
    box = padded_box(
        rows.min(), rows.max() + 1, cols.min(), cols.max() + 1, pad=ring_px, shape=labels.shape
    )
    mine = labels[box] == object_id
    return gap_to_free_surroundings(mine, box, labels, rgb, ring_px=ring_px) < max_delta_e
