"""A small cluster that stays low is a blob of the table's noise or a fringe of mixed pixels
at an object's foot: its top (97.5 % of its heights by rank) must rise to ``min_top_m``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.segment.cluster import top_height
from ecgrasp.segment.passes.reject import Clusters


@dataclass(frozen=True)
class Params:
    """``max_area_m2``: the seen area under which a cluster is small; ``min_top_m``: the
    height a small one's top must reach."""

    max_area_m2: float
    min_top_m: float
    name: ClassVar[str] = "reject_low"

    def run(self, clusters: Clusters, ok: np.ndarray) -> dict[int, str]:
        small = np.flatnonzero(ok & (clusters.seen_area_m2[1:] < self.max_area_m2)) + 1
        out: dict[int, str] = {}
        for k in small.tolist():
            top = top_height(clusters.heights_m[clusters.ids == k])
            if top < self.min_top_m:
                out[k] = f"low: a small cluster whose top is {1000 * top:.0f} mm above the table"
        return out
