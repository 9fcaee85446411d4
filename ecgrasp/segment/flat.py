"""Thin objects lying flat on the table (a marker, a pen): found by height and colour together.

A marker 1.5 cm thick lying on the table reads only 2-6 mm above the fitted plane in a
structured-light / stereo depth image at 0.7-1 m (the sensor's smoothing flattens anything a
few pixels wide), which is inside the pass-through's lower bound (``height_min_m``, raised to a
few plane RMS on noisy tables): most of its pixels are dropped as table. Height alone cannot
tell it from the table's own noise (blobs of +-3 mm, 1-3 cm wide), colour alone cannot tell it
from a shadow, wood grain or a printed pattern. A pixel is a candidate only where both stand
out, and a group of candidates is an object only where its height also stands out against the
table around it:

1. **Grid.** Cells of 2x2 pixels within the bounding box of the table's pixels, each with the
   means of its block's heights, depths and colours: 4x fewer pixels; a marker is still 4
   cells wide at 1 m. A block stays a block when the image is mirrored or turned by 90
   degrees (every other pixel, the grid until this round, does not: turned by 180 degrees,
   two `uois` frames each gained an object). A cell is occupied when a pixel of its block
   is; in step 5 a cell is a cluster's when three of its four pixels are, and low when none
   reads ``max_height_m`` or more. With fewer than ``min_table_cells`` table cells the pass
   finds nothing.
2. **The table's own models**, from its cells (neither occupied nor ``height_min_m`` off the
   plane): the local table height and colour, as box means over ``window_px`` cells of table
   cells only (the plane is fitted globally; the table warps and the depth drifts by
   millimetres over it), and the robust noise (1.4826 MAD over the table) of the rise
   ``r = h_3x3 - local height`` and of each colour channel's residual (YCrCb: luma and two
   colour differences).
3. **Candidates:** free cells at table level (``-height_min_m < h < max_height_m``) with
   enough table around (at least ``min_window_table_share`` of their ``window_px`` box
   table cells), whose rise exceeds ``rise_sigmas`` of its noise and whose colour
   differs from the local table colour by more than ``colour_sigmas`` (diagonal Mahalanobis
   distance over the three channels).
4. **Objects:** 8-connected groups of candidates of at least ``min_samples`` cells and
   ``min_area_m2`` of seen surface (sum of (z/fx)(z/fy)) whose median height is at most
   ``max_height_m`` and stands above a ring of table around them (past ``grow_cells`` and
   within ``ring_reach_cells`` of them, at least ``min_ring_table_cells`` table cells): above
   its median by ``min_rise_m`` and ``rise_noise_sigmas`` of the rise noise, and above the
   higher of its two halves across the group's long axis by ``min_side_rise_m`` and
   ``side_noise_sigmas`` (a step between two levels of the floor rises above one side
   only); whose ring lies on the table (at most ``max_off_table`` of it without a reading
   or off the table level: no table edges); and with at most ``max_near_share`` of their
   cells within ``near_m`` of an object already found or of readings too high to lie flat
   (the feet of standing objects, where the depth smears a wall into the table, read a few
   millimetres high and differ in colour too). Each object is grown into the
   colour-distinct table-level cells within ``grow_cells`` of it (the rise is blurred, and
   the depth is not exactly registered to the colour) and returned at full resolution.
5. **Peeling** (with ``clusters`` and ``peel_outside_m`` > 0): a flat object touching a
   taller one (a marker at a box's foot) is linked to it by the clustering. A cluster's
   cells below ``max_height_m`` lying more than ``peel_outside_m`` outside the convex hull,
   in the table plane, of its taller cells (at least ``peel_tall_share`` of it), thick (a
   core survives a 3x3 erosion; the smear of a standing object's silhouette does not), on
   the table (table cells in at least ``peel_table_share`` of a ring ``peel_ring_cells``
   wide around the core; the low floor of a bowl has none), of at least ``min_samples``
   cells and ``min_area_m2``, and mostly colour-distinct from the table become an object of
   their own.

Without a colour image the pass is not run: the colour test is part of every decision.

Steps 1-2 are ``flat_cells.py``, 3-4 ``flat_groups.py``, 5 ``flat_peel.py``; their thresholds
travel as one :class:`~ecgrasp.segment.flat_rules.FlatRules`.
"""

from __future__ import annotations

import numpy as np

from ecgrasp.segment.flat_cells import Cells, table_cells
from ecgrasp.segment.flat_groups import flat_groups
from ecgrasp.segment.flat_peel import peeled_parts
from ecgrasp.segment.flat_rules import FlatRules
from ecgrasp.segment.passthrough import passthrough_mask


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
    min_table_cells: int = 100,
    min_window_table_share: float = 0.3,
    grow_cells: int = 2,
    ring_reach_cells: int = 8,
    min_ring_table_cells: int = 20,
    peel_ring_cells: int = 3,
    peel_table_share: float = 0.3,
    workspace_m: np.ndarray | None = None,
    xy_m: np.ndarray | None = None,
    polygon_m: np.ndarray | None = None,
) -> tuple[np.ndarray, int]:
    """Thin objects lying on the table that the pass-through or the clustering missed.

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
    fx, fy, height_min_m : float
        Focal lengths (pixels); the pass-through's lower height bound (the table lies below).
    clusters : ndarray, (H, W) int, optional
        Label image of the clustered objects (0 = none), whose flat parts are peeled off
        (step 5 of the module docstring). None or ``peel_outside_m`` 0: no peeling.
    min_area_m2, peel_outside_m, min_samples, max_height_m, colour_sigmas, rise_sigmas, min_rise_m,
    rise_noise_sigmas, min_side_rise_m, side_noise_sigmas, near_m, max_near_share, max_off_table,
    window_px, peel_tall_share, min_table_cells, min_window_table_share, grow_cells,
    ring_reach_cells, min_ring_table_cells, peel_ring_cells, peel_table_share
        The thresholds: see the module docstring (metres, m^2, shares 0-1; ``min_samples``,
        ``window_px`` (odd) and the ``..._cells`` in cells of 2x2 pixels).
    workspace_m, xy_m, polygon_m
        The pass-through's workspace (:func:`~ecgrasp.segment.passthrough.passthrough_mask`):
        objects keep only their pixels inside it.

    Returns
    -------
    labels : ndarray, (H, W) int32
        0 = none, k = the k-th object found (1..n): the flat groups, then the peeled parts.
    n : int
    """
    rules = FlatRules.among(locals())  # (locals(): the arguments alone, by name, here)
    c = table_cells(points_table_m, depth_m, occupied, rgb, rules, height_min_m=height_min_m)
    if c is None:
        return np.zeros(occupied.shape, dtype=np.int32), 0
    parts = flat_groups(c, rules, fx=fx, fy=fy, height_min_m=height_min_m)
    if clusters is not None and peel_outside_m > 0:
        parts += peeled_parts(c, points_table_m, clusters, rules, fx=fx, fy=fy)
    return _labels(
        parts, c, points_table_m, occupied, clusters, max_height_m, workspace_m, xy_m, polygon_m
    )


def _labels(
    parts, c: Cells, points_table_m, occupied, clusters, max_height_m, workspace_m, xy_m, polygon_m
):
    """The label image of ``parts`` ((cells, k) list: the flat groups, k = 0, then the peeled
    parts, k = their cluster's id) at full resolution: (H, W) int32 (1..n, 0 = none), and n.
    A group keeps the free pixels with a reading, a peeled part its cluster's pixels below
    ``max_height_m``; both only those inside the pass-through's workspace (``workspace_m,
    xy_m, polygon_m``)."""
    H, W = occupied.shape
    out = np.zeros((H, W), dtype=np.int32)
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
