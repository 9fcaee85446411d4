"""Objects whose depth is too sparse and noisy to link pixel by pixel, found on a grid of
cells (``cluster.sparse_clusters``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.segment.cluster import sparse_clusters
from ecgrasp.segment.context import FrameContext


@dataclass(frozen=True)
class Params:
    """``cell_m``: the grid's cell; ``min_points``: the size filter's smallest object."""

    cell_m: float
    min_points: int
    name: ClassVar[str] = "sparse"

    def run(
        self, objects: np.ndarray, free: np.ndarray, frame: FrameContext
    ) -> tuple[np.ndarray, int]:
        return sparse_clusters(
            frame.points_table_m,
            free,
            objects > 0,
            cell_m=self.cell_m,
            min_points=self.min_points,
        )
