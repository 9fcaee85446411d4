"""Clusters whose footprints overlap on the table are one object (seen in two pieces)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.segment.cluster import LabelRuns, merge_overlapping
from ecgrasp.segment.passes.box import ClusterBox


@dataclass(frozen=True)
class Params:
    """``min_overlap``: the share of the smaller footprint that the larger must cover."""

    min_overlap: float
    name: ClassVar[str] = "merge_overlapping"
    uses_runs: ClassVar[bool] = True

    def run(self, labels: np.ndarray, box: ClusterBox, runs: LabelRuns | None) -> np.ndarray:
        out, _ = merge_overlapping(
            labels, box.points_table_m, min_overlap=self.min_overlap, runs=runs
        )
        return out
