"""The board's rule for its own rim: a cluster that stays low (97.5th percentile of its
heights under ``rim_top_m``) and lies along the board's boundary (at least ``rim_share`` of
its points within ``rim_m`` of it, or outside the board) is the board's rim."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.segment.feet import FootClusters


@dataclass(frozen=True)
class Params:
    """``rim_top_m``: the height a rim stays under; ``rim_m``, ``rim_share``: how near the
    boundary how much of it lies."""

    rim_top_m: float
    rim_m: float = 0.02
    rim_share: float = 0.8
    #: one line of meaning per threshold with a default (`ecgrasp config`, [segment.<name>])
    meanings: ClassVar[dict[str, str]] = {
        "rim_m": (
            "how near the board's boundary (inside it, or outside the board) a rim's points lie (m)"
        ),
        "rim_share": (
            "the share of a low cluster's points that must lie that near the boundary (share, 0-1)"
        ),
    }
    name: ClassVar[str] = "reject_rim"

    def run(self, clusters: FootClusters, ok: np.ndarray) -> dict[int, str]:
        board = clusters.board
        low = [k for k in clusters.big.tolist() if ok[k - 1] and clusters.top_m[k] < self.rim_top_m]
        if board is None or not low:
            return {}
        # the board's distances only where the rule reads them: all points of the low ones
        at = np.concatenate([clusters.members(k) for k in low])
        _, dist_in = clusters.board_distances(at)
        out: dict[int, str] = {}
        start = 0
        for k in low:
            m = int(clusters.counts[k])
            if np.mean(dist_in[start : start + m] < self.rim_m) >= self.rim_share:
                out[k] = "the board's rim"
            start += m
        return out
