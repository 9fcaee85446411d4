"""A cluster of too small a seen area is no object (a speck of noise, a fringe of mixed
pixels)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.segment.passes.reject import Clusters


@dataclass(frozen=True)
class Params:
    """``min_area_m2``: the smallest seen area of an object."""

    min_area_m2: float
    name: ClassVar[str] = "reject_small"

    def run(self, clusters: Clusters, ok: np.ndarray) -> dict[int, str]:
        area = clusters.seen_area_m2
        small = ok & ~(area[1:] >= self.min_area_m2)
        return {
            int(k): f"small: seen area {1e4 * area[k]:.1f} cm^2, under {1e4 * self.min_area_m2:.1f}"
            for k in np.flatnonzero(small) + 1
        }
