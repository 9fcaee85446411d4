"""Touching objects of different colours are cut along the concave crease between them
(``touching.py``; needs the colour image)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.segment.label_runs import LabelRuns
from ecgrasp.segment.passes.box import ClusterBox
from ecgrasp.segment.touching import split_touching


@dataclass(frozen=True)
class Params:
    """``min_part_area_m2``: the smallest part (seen area) a cut may leave."""

    min_part_area_m2: float
    name: ClassVar[str] = "touching"
    uses_runs: ClassVar[bool] = False

    def run(self, labels: np.ndarray, box: ClusterBox, runs: LabelRuns | None) -> np.ndarray:
        out, _ = split_touching(
            labels,
            box.points_table_m,
            box.depth_m,
            box.rgb,
            fx=box.intrinsics.fx,
            fy=box.intrinsics.fy,
            min_part_area_m2=self.min_part_area_m2,
        )
        return out
