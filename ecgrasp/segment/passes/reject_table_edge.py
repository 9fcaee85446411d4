"""With the colour image: a low cluster of any size at the border of the table's extent, of
the table's colour, is the table's own far edge off the fitted plane (``table_edge.py``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.segment.passes.reject import Clusters
from ecgrasp.segment.table_edge import is_table_edge


@dataclass(frozen=True)
class Params:
    """A cluster is low when at most ``max_high_share`` of its points reach ``max_top_m``."""

    max_top_m: float
    max_high_share: float = 0.025
    #: one line of meaning per threshold with a default (`ecgrasp config`, [segment.<name>])
    meanings: ClassVar[dict[str, str]] = {
        "max_high_share": (
            "the most of a cluster's points that may reach max_top_m for it to be low (share, 0-1)"
        ),
    }
    name: ClassVar[str] = "reject_table_edge"

    def run(self, clusters: Clusters, ok: np.ndarray) -> dict[int, str]:
        frame = clusters.frame
        if len(frame.hull_m) < 3 or not ok.any():
            return {}
        n_high = clusters.count_at_least(self.max_top_m)
        limit = (self.max_high_share * clusters.counts[1:]).astype(np.int64)
        low = np.flatnonzero(ok & (n_high[1:] <= limit)) + 1
        out: dict[int, str] = {}
        for k in low.tolist():
            rows, cols = clusters.pixels_of(k)
            xy = frame.points_table_m[rows, cols, :2]
            if is_table_edge(rows, cols, xy, clusters.labels, k, frame.rgb, frame.hull_m):
                out[k] = "the table's own far edge"
        return out
