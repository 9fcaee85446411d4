"""The board's rule for what stands below it: a cluster that reaches down to the plane, but
next to whose foot the camera sees a surface below the board's plane (more of the ring below
it than on it), stands on that lower surface, beyond the board's edge (a depth jump, an
object on the floor beside a raised board)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.segment.feet import FootClusters, around_foot, lower_near_foot


@dataclass(frozen=True)
class Params:
    """``max_foot_m``: the height under which a cluster's lowest point is on the plane;
    ``below_share``: the share of its foot's ring (``ring_px``) below the plane;
    ``occluded_share``: the share nearer to the camera under which the ring is seen."""

    max_foot_m: float
    plane_threshold_m: float
    height_min_m: float
    below_share: float = 0.3
    occluded_share: float = 0.2
    ring_px: int = 4
    nearer_m: float = 0.02
    #: one line of meaning per threshold with a default (`ecgrasp config`, [segment.<name>])
    meanings: ClassVar[dict[str, str]] = {
        "below_share": (
            "the least share of the foot's ring below the plane, and above that on it (share, 0-1)"
        ),
        "occluded_share": (
            "the share of the ring nearer to the camera under which it counts as seen (share, 0-1)"
        ),
        "ring_px": (
            "how far around the cluster's foot pixels the ring of pixels looked at reaches (px)"
        ),
        "nearer_m": "how much nearer to the camera than the foot a ring pixel hides it (m)",
    }
    name: ClassVar[str] = "reject_below"

    def run(self, clusters: FootClusters, ok: np.ndarray) -> dict[int, str]:
        out: dict[int, str] = {}
        for k in clusters.big.tolist():
            lo = clusters.low_m[k]
            if not ok[k - 1] or lo > self.max_foot_m:
                continue
            if not lower_near_foot(
                clusters, k, ring_px=self.ring_px, plane_threshold_m=self.plane_threshold_m
            ):
                continue  # nothing lower near its foot: it stands
            nearer, on, below, _ = around_foot(
                clusters,
                k,
                ring_px=self.ring_px,
                height_min_m=self.height_min_m,
                min_gap_m=self.nearer_m,
                plane_threshold_m=self.plane_threshold_m,
                support_from_m=lo,
            )
            if below >= self.below_share and below > on and nearer < self.occluded_share:
                out[k] = "beyond the board's edge: it stands below the board's plane"
        return out
