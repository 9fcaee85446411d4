"""The two halves of a hollow object (a bowl, a mug) standing on one round rim are one."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.segment.cluster import LabelRuns, merge_rims
from ecgrasp.segment.passes.box import ClusterBox


@dataclass(frozen=True)
class Params:
    """No thresholds set from the configuration: the circle test's (gap, top difference,
    rim band, ring share, radius range, arc) are ``cluster.merge_rims``' keyword defaults."""

    name: ClassVar[str] = "merge_rims"
    uses_runs: ClassVar[bool] = True

    def run(self, labels: np.ndarray, box: ClusterBox, runs: LabelRuns | None) -> np.ndarray:
        out, _ = merge_rims(labels, box.points_table_m, runs=runs)
        return out
