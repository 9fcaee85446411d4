"""Two objects joined only through mixed pixels are cut apart (``cluster.split_bridged``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.segment.cluster import LabelRuns, split_bridged
from ecgrasp.segment.passes.box import ClusterBox


@dataclass(frozen=True)
class Params:
    """The gap the two sides must keep without the mixed pixels (``min_gap_m``), and the
    clustering's own tolerance (metres) and size filter (points) to re-cluster with."""

    min_gap_m: float
    min_points: int
    tolerance_m: float
    spacing_factor: float
    min_tolerance_m: float
    name: ClassVar[str] = "split_bridged"
    uses_runs: ClassVar[bool] = True

    def run(self, labels: np.ndarray, box: ClusterBox, runs: LabelRuns | None) -> np.ndarray:
        out, _ = split_bridged(
            labels,
            box.points_table_m,
            box.mixed & (labels > 0),
            min_points=self.min_points,
            min_gap_m=self.min_gap_m,
            tolerance_m=self.tolerance_m,
            depth_m=box.depth_m,
            focal_px=box.focal_px,
            spacing_factor=self.spacing_factor,
            min_tolerance_m=self.min_tolerance_m,
        )
        return out
