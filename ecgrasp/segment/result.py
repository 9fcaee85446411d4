"""What one frame's segmentation found (``segment_frame``'s value)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ecgrasp.segment.board import Board
from ecgrasp.segment.naming import Naming
from ecgrasp.segment.rejected import Rejected


@dataclass
class SegmentResult:
    """What :func:`segment_frame` found in one frame.

    Attributes
    ----------
    status, reason : str, str or None
        ``"ok"``, or ``"failed"`` with why (no valid depth, no plane).
    plane_camera : ndarray, (4,) float64
        ``[nx, ny, nz, d]``, camera frame, unit normal towards the camera.
    T_table_from_camera : ndarray, (4, 4) float64
    T_base_from_table : ndarray, (4, 4) float64 or None
    workspace_table_m : ndarray, (4,) float64
        The workspace rectangle in the table frame (its bounding box when given in the base
        frame); by default the bounding box of ``workspace_polygon_table_m`` (the board's
        extent shrunk by ``board_clearance_m`` when the board has no polygon workspace).
    workspace_polygon_table_m : ndarray, (K, 2) float64 or None
        The default workspace: the board's outline shrunk by ``board_clearance_m``
        (:func:`ecgrasp.segment.board.workspace_polygon_of`), counter-clockwise, table frame;
        None when a workspace was given (a rectangle), on a failed frame, or when the board is
        too narrow.
    labels : ndarray, (H, W) int32
        Instance label image: 0 = table/background, k = object id.
    ids, sources, object_labels, scores, point_counts : ndarrays, (N,)
        Per-object records: int32 id (1..N), "detected"/"clustered", class label or
        "unknown", float32 score (NaN for clustered), int32 pixel count.
    detection_index : ndarray, (N,) int32
        Row of the detection that names each object (-1 for clustered objects). An object
        named by a detection has source "detected", the detection's label and score.
    points_table_m : ndarray, (M, 3) float32
        Every object's points in the table frame, concatenated in id order.
    point_object_id : ndarray, (M,) int32
        The object id of each point.
    plane_inliers : int
    plane_rms_m : float
    table_hull_table_m : ndarray, (K, 2) float64
        The table's convex hull (the default workspace), counter-clockwise; (0, 2) when a
        workspace was given.
    height_min_m : float
        The height threshold used (``height_min_m``, raised on noisy tables).
    clipped_ids : ndarray, (K,) int32
        Objects cut by ``height_max_m``: readings above the cap stand over their footprint
        (the object goes on above the cap; its height reads as the cap).
    timings_ms : dict of str to float
    board : Board or None
        The support surface (:mod:`ecgrasp.segment.board`); None on a failed frame.
    rejected : Rejected or None
        The connected clusters dropped for not standing on the board, with their reasons
        and points (:mod:`ecgrasp.segment.standing`); None with ``board_reject=False``.
    naming : Naming or None
        Per detection: the object id it names or -1, and the reason
        (:class:`ecgrasp.segment.naming.Naming`); None without boxes or on a failed frame.
    """

    status: str
    reason: str | None
    plane_camera: np.ndarray
    T_table_from_camera: np.ndarray
    T_base_from_table: np.ndarray | None
    workspace_table_m: np.ndarray
    labels: np.ndarray
    ids: np.ndarray
    sources: np.ndarray
    object_labels: np.ndarray
    scores: np.ndarray
    point_counts: np.ndarray
    detection_index: np.ndarray
    points_table_m: np.ndarray
    point_object_id: np.ndarray
    plane_inliers: int = 0
    plane_rms_m: float = float("nan")
    table_hull_table_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    height_min_m: float = float("nan")
    clipped_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    timings_ms: dict[str, float] = field(default_factory=dict)
    naming: Naming | None = None
    board: Board | None = None
    rejected: Rejected | None = None
    workspace_polygon_table_m: np.ndarray | None = None

    def points_of(self, object_id: int) -> np.ndarray:
        """(K, 3) float32 table-frame points of one object."""
        return self.points_table_m[self.point_object_id == object_id]
