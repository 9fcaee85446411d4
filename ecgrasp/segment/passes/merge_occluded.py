"""An object seen in two parts on either side of a nearer one is one (``occlusion.py``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.segment.label_runs import LabelRuns
from ecgrasp.segment.occlusion import merge_occluded
from ecgrasp.segment.passes.box import ClusterBox


@dataclass(frozen=True)
class Params:
    """``max_seen_through``: the share of the gap between the parts where the table is seen
    (not hidden by the occluder) that still joins them."""

    max_seen_through: float
    name: ClassVar[str] = "merge_occluded"
    uses_runs: ClassVar[bool] = True

    def run(self, labels: np.ndarray, box: ClusterBox, runs: LabelRuns | None) -> np.ndarray:
        K = box.intrinsics
        out, _ = merge_occluded(
            labels,
            box.points_table_m,
            box.frame_depth_m,
            T_camera_from_table=np.linalg.inv(box.T_table_from_camera),
            fx=K.fx,
            fy=K.fy,
            cx=K.cx,
            cy=K.cy,
            origin_px=box.origin_px,
            max_seen_through=self.max_seen_through,
            runs=runs,
        )
        return out
