"""The board's rule for another table in its plane: a cluster that reaches down to the plane
and whose foot lies more than ``beyond_m`` outside the board (its median point) stands beyond
the board's edge. Only for clusters standing on the plane: a hidden foot's place is
unknown."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.segment.feet import FootClusters
from ecgrasp.stats import median


@dataclass(frozen=True)
class Params:
    """``max_foot_m``: the height under which a cluster's lowest point is on the plane;
    ``beyond_m``: how far outside the board its foot may lie."""

    max_foot_m: float
    beyond_m: float
    name: ClassVar[str] = "reject_beyond"

    def run(self, clusters: FootClusters, ok: np.ndarray) -> dict[int, str]:
        board = clusters.board
        on_plane = [
            k for k in clusters.big.tolist() if ok[k - 1] and clusters.low_m[k] <= self.max_foot_m
        ]
        if board is None or not on_plane:
            return {}
        # the board's distances only where the rule reads them: the feet
        at = np.concatenate([clusters.feet[k] for k in on_plane])
        dist_out, _ = clusters.board_distances(at)
        out: dict[int, str] = {}
        start = 0
        for k in on_plane:
            m = len(clusters.feet[k])
            if float(median(dist_out[start : start + m])) > self.beyond_m:
                out[k] = "beyond the board's edge"
            start += m
        return out
