"""An object standing on another's top face is cut off it (``stacked.py``; needs colour)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.segment.label_runs import LabelRuns
from ecgrasp.segment.passes.box import ClusterBox
from ecgrasp.segment.stacked import split_stacked


@dataclass(frozen=True)
class Params:
    """``min_face_area_m2``: the smallest top face (seen area) another object may stand on."""

    min_face_area_m2: float
    name: ClassVar[str] = "stacked"
    uses_runs: ClassVar[bool] = False

    def run(self, labels: np.ndarray, box: ClusterBox, runs: LabelRuns | None) -> np.ndarray:
        out, _ = split_stacked(
            labels,
            box.points_table_m,
            box.depth_m,
            box.rgb,
            fx=box.intrinsics.fx,
            fy=box.intrinsics.fy,
            min_face_area_m2=self.min_face_area_m2,
        )
        return out
