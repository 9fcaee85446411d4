"""Small fragments cut off by a row of mixed pixels rejoin the cluster they came from."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.segment.cluster import LabelRuns, merge_fragments
from ecgrasp.segment.passes.box import ClusterBox


@dataclass(frozen=True)
class Params:
    """``max_area_m2``: the largest fragment (its seen area); ``min_spacing_m``: the closest
    spacing of readings counted as one surface (0.9 of the clustering's finest link)."""

    max_area_m2: float
    min_spacing_m: float
    name: ClassVar[str] = "merge_fragments"
    uses_runs: ClassVar[bool] = True

    def run(self, labels: np.ndarray, box: ClusterBox, runs: LabelRuns | None) -> np.ndarray:
        out, _ = merge_fragments(
            labels,
            box.points_table_m,
            box.mixed,
            box.depth_m,
            fx=box.intrinsics.fx,
            fy=box.intrinsics.fy,
            max_area_m2=self.max_area_m2,
            min_spacing_m=self.min_spacing_m,
        )
        return out
