"""Where the rewrite passes work: the clusters' bounding box of one frame, and the interface
they share."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, ClassVar, Protocol

import numpy as np

from ecgrasp.camera import CameraIntrinsics

if TYPE_CHECKING:
    from ecgrasp.segment.label_runs import LabelRuns


@dataclass
class ClusterBox:
    """The clusters' bounding box (a 1-pixel margin) and what the passes read there.

    Attributes
    ----------
    slices : (slice, slice)
        Rows and columns of the box in the frame.
    points_table_m : ndarray, (h, w, 3) float32
        Organized cloud in the table frame, metres (a view of the frame's).
    frame_depth_m : ndarray, (H, W) float32
        The whole frame's camera-frame depth, metres (NaN = none): what lies in front of the
        box too; ``depth_m`` is its view in the box.
    rgb : ndarray, (h, w, 3) uint8 or None
        The registered colour image in the box.
    intrinsics : CameraIntrinsics
    T_table_from_camera : ndarray, (4, 4) float64
    """

    slices: tuple[slice, slice]
    points_table_m: np.ndarray
    frame_depth_m: np.ndarray
    rgb: np.ndarray | None
    intrinsics: CameraIntrinsics
    T_table_from_camera: np.ndarray
    _mixed: np.ndarray | None = field(default=None, repr=False)

    @property
    def depth_m(self) -> np.ndarray:
        """(h, w) float32: the depth in the box, metres (a view of ``frame_depth_m``)."""
        return self.frame_depth_m[self.slices]

    @property
    def origin_px(self) -> tuple[int, int]:
        """(row, column) of the box's corner in the frame."""
        return int(self.slices[0].start), int(self.slices[1].start)

    @property
    def focal_px(self) -> float:
        """The mean focal length, pixels (the clustering's point spacing z / f)."""
        return 0.5 * (self.intrinsics.fx + self.intrinsics.fy)

    @property
    def mixed(self) -> np.ndarray:
        """(h, w) bool: the mixed ("flying") pixels of the box, found once when a pass asks."""
        if self._mixed is None:
            from ecgrasp.segment.flying import flying_pixels

            self._mixed = flying_pixels(self.depth_m)
        return self._mixed

    @property
    def mixed_if_found(self) -> np.ndarray | None:
        """The mixed pixels when a pass has asked for them, else None."""
        return self._mixed


class RewritePass(Protocol):
    """A pass that rewrites the box's cluster labels (the frozen ``Params`` of its module)."""

    #: the key of its time in ``SegmentResult.timings_ms``
    name: ClassVar[str]
    #: whether it reads the label runs (the driver keeps them up to date for it)
    uses_runs: ClassVar[bool]

    def run(self, labels: np.ndarray, box: ClusterBox, runs: LabelRuns | None) -> np.ndarray:
        """(h, w) int32 labels in, (h, w) int32 labels out (0 = none)."""
        ...
