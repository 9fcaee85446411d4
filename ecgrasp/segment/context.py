"""One frame's arrays after the fixed stages (plane, board, pass-through, components), as the
passes that look at the whole frame read them."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ecgrasp.camera import CameraIntrinsics

if TYPE_CHECKING:
    from ecgrasp.segment.board import Board


@dataclass(frozen=True)
class FrameContext:
    """What the find passes read (the frame, the table, what the pass-through kept).

    Attributes
    ----------
    points_table_m : ndarray, (H, W, 3) float32
        Organized cloud in the table frame, metres (NaN = no reading).
    points_camera_m : ndarray, (H, W, 3) float32
        The same in the camera frame.
    rgb : ndarray, (H, W, 3) uint8 or None
        The registered colour image.
    intrinsics : CameraIntrinsics
    on_table : ndarray, (H, W) bool
        Readings on the table plane (within its threshold).
    keep : ndarray, (H, W) bool
        What the pass-through kept (above the table, in the workspace), less the rejected
        clusters.
    height_min_m : float
        The pass-through's height threshold (what counts as above the table).
    workspace_m : ndarray, (4,) float64
        The pass-through's rectangle (``xy_m``'s frame).
    xy_m : ndarray, (H, W, 2) or None
        The points' (x, y) in the frame ``workspace_m`` is in, when not the table frame.
    hull_m : ndarray, (K, 2) float64
        The table's convex hull in the table frame (empty when a workspace was given).
    T_table_from_camera : ndarray, (4, 4) float64
        The table frame (z up the plane's normal, origin on it) from the camera's.
    plane_rms_m : float
        The table plane's RMS residual over its inliers, metres (its noise).
    board : Board or None
        The board the objects stand on (``board.py``), once it is found (None before, or
        when there is none).

    The derived products have one home each, and the passes compute them on the pixels they
    read: the seen area of a pixel (``ecgrasp.camera.seen_area_m2``), the colour as CIELAB
    (``segment/hue.py: lab8``, ``cielab``), the robust noise (``ecgrasp.stats.robust_sigma``).
    A frame-wide cache of them would cost more than those subsets (a whole frame's CIELAB
    2.9 ms, all of a frame's conversions 0.4 ms). What several passes share is cached where
    they share it: the label runs (``label_runs.py``), the mixed pixels
    (``passes/box.py: ClusterBox.mixed``), the clusters' counts, heights and seen areas for
    the size rules (``passes/reject.py: Clusters``).
    """

    points_table_m: np.ndarray
    points_camera_m: np.ndarray
    rgb: np.ndarray | None
    intrinsics: CameraIntrinsics
    on_table: np.ndarray
    keep: np.ndarray
    height_min_m: float
    workspace_m: np.ndarray
    xy_m: np.ndarray | None
    hull_m: np.ndarray
    T_table_from_camera: np.ndarray
    plane_rms_m: float
    board: Board | None = None

    @property
    def depth_m(self) -> np.ndarray:
        """(H, W) float32: the camera-frame depth, metres (NaN = none); a view."""
        return self.points_camera_m[..., 2]

    @property
    def polygon_m(self) -> np.ndarray | None:
        """The hull as the pass-through's polygon (None: no hull, the rectangle alone)."""
        return self.hull_m if len(self.hull_m) >= 3 else None
