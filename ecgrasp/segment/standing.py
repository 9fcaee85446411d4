"""Which connected clusters stand on the board, and why the others are no objects.

An object stands on the support surface (ecgrasp/segment/board.py): its lowest points lie near
the table plane, over the board. The rule is applied to the connected clusters of the
pass-through's points, before any split or merge, so that an object standing on another
(stacked, one connected cluster until ``split_stacked`` cuts it) counts with the one it stands
on. Its *foot* is its points within ``foot_band_m`` of its lowest (2nd percentile of its
heights); the *ring* the valid pixels within ``ring_px`` of the foot's pixels, not its own. A
cluster that fails the rule is dropped with a reason:

- ``hanging``: its lowest point is more than ``max_foot_m`` above the table, nothing nearer to
  the camera hides its foot (``occluded_share`` of the ring: a tall object behind a nearer
  one is kept) and it rests on no standing cluster (none seen in the ring rises to within
  ``support_gap_m`` of its lowest point: the top face of a box cut off its sides is kept);
  an arm, a gripper over the board;
- ``beyond the board's edge: it stands below the board's plane``: it reaches down to the
  plane, but the ring shows a lower surface (``below_share`` of it below the plane, more than
  on it): a depth jump, an object on the floor beside a raised board;
- ``beyond the board's edge``: it reaches down to the plane and its foot lies more than
  ``beyond_m`` outside the board (the median point): another coplanar table;
- ``the board's rim``: it stays low (97.5th percentile of its heights under ``rim_top_m``) and
  lies along the board's boundary (at least ``rim_share`` of its points within ``rim_m`` of it
  or outside the board).

The board itself is built from the table's readings and the footprints of the clusters that
reach down to the plane (the table's far part, read 1-6 cm off the fitted plane in the
``uois`` frames, comes as such clusters or with the objects standing on it).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ecgrasp.segment.board import Board, support_surface
from ecgrasp.segment.feet import FootClusters, foot_clusters
from ecgrasp.segment.pass_knobs import tuned
from ecgrasp.segment.passes import reject_below, reject_beyond, reject_hanging, reject_rim
from ecgrasp.segment.rejected import Rejected, rejected_of


def board_rules(
    *,
    max_foot_m: float,
    beyond_m: float,
    rim_top_m: float,
    plane_threshold_m: float,
    height_min_m: float,
    tuning: tuple[tuple[str, str, Any], ...] = (),
) -> tuple[list, list]:
    """The board's reject passes (``segment/passes/reject_*.py``) in order: those on the
    clusters' feet, run before the board is built from what they leave standing
    (``reject_below``, ``reject_hanging``), and those that read the board (``reject_beyond``,
    ``reject_rim``); each with its own thresholds as ``tuning`` sets them
    (``SegmentParams.tuning``), else its defaults."""
    on_plane = {
        "max_foot_m": max_foot_m,
        "plane_threshold_m": plane_threshold_m,
        "height_min_m": height_min_m,
    }
    feet = [reject_below.Params(**on_plane), reject_hanging.Params(**on_plane)]
    on_board = [
        reject_beyond.Params(max_foot_m=max_foot_m, beyond_m=beyond_m),
        reject_rim.Params(rim_top_m=rim_top_m),
    ]
    return [tuned(s, tuning) for s in feet], [tuned(s, tuning) for s in on_board]


def _run(passes: list, clusters: FootClusters, ok: np.ndarray, dropped: dict) -> None:
    """Run the passes in order on the clusters still ``ok`` (in place), recording each drop
    in ``dropped`` ({k: (pass name, reason)})."""
    for step in passes:
        for k, why in step.run(clusters, ok).items():
            ok[k - 1] = False
            dropped[k] = (step.name, why)


def not_standing(
    comps: np.ndarray,
    pts_table: np.ndarray,
    depth_m: np.ndarray,
    surface: np.ndarray,
    *,
    min_points: int,
    foot_band_m: float = 0.01,
    **rules: Any,
) -> tuple[Rejected, Board | None]:
    """The board, and the connected clusters of ``comps`` (at least ``min_points`` pixels)
    that do not stand on it (see the module docstring; ``rules``: the keywords of
    :func:`board_rules`).

    The board (:func:`ecgrasp.segment.board.support_surface`) is built from ``surface`` and
    the pixels of the big clusters the foot rules leave standing (what stands on the table
    hides it; the table's far part, read 1-6 cm off the fitted plane in the ``uois`` frames,
    comes as such clusters): a cluster that stands on the table out of the board's one piece
    stands beyond its edge.

    Parameters
    ----------
    comps : ndarray, (H, W) int
        Connected clusters, 0 = none.
    pts_table : ndarray, (H, W, 3) float
        Organized cloud in the table frame, metres.
    depth_m : ndarray, (H, W) float
        Camera-frame depth, metres (NaN = none).
    surface : ndarray, (H, W) bool
        The readings of the table itself (near its plane).
    min_points : int
        Smaller clusters are left alone (the size filter drops them).

    Returns
    -------
    Rejected
        Each cluster's rule is the pass that dropped it.
    Board or None
        None when there is no surface at all.
    """
    none = Rejected(np.zeros(comps.shape, np.int32), np.zeros(0, "<U1"), np.zeros(0), np.zeros(0))
    clusters = foot_clusters(
        comps, pts_table, depth_m, min_points=min_points, foot_band_m=foot_band_m
    )
    if clusters is None or len(clusters.big) == 0:
        return none, support_surface(pts_table, surface)
    feet_rules, board_rules_ = board_rules(**rules)
    ok = np.ones(clusters.n, dtype=bool)
    dropped: dict[int, tuple[str, str]] = {}
    _run(feet_rules, clusters, ok, dropped)
    # the board: the table's readings and the footprints of the big clusters left standing
    standing = np.concatenate([[False], ok]) & (clusters.counts > 0)
    r = clusters.labels_flat
    on_board = surface.copy()
    on_board.ravel()[clusters.flat[standing[r]]] = True
    clusters.board = support_surface(pts_table, on_board)
    if clusters.board is None:
        return none, None
    _run(board_rules_, clusters, ok, dropped)
    pixels = (clusters.flat, clusters.labels_flat)
    return rejected_of(pixels, dropped, pts_table), clusters.board
