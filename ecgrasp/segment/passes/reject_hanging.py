"""The board's rule for what hangs over it: a cluster whose lowest point is more than
``max_foot_m`` above the table, whose foot nothing nearer to the camera hides (a tall object
behind a nearer one is kept), and which rests on no standing cluster (none seen next to its
foot rises to within ``support_gap_m`` of its lowest point: the top face of a box cut off its
sides is kept, and so, in turn, what rests on that): an arm, a gripper over the board."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.segment.feet import FootClusters, around_foot


@dataclass(frozen=True)
class Params:
    """``max_foot_m``: the height over which a cluster's lowest point is off the plane;
    ``occluded_share``: the share of its foot's ring (``ring_px``) nearer to the camera over
    which its foot counts as hidden; ``support_gap_m``: how far below its lowest point what
    it rests on may end."""

    max_foot_m: float
    plane_threshold_m: float
    height_min_m: float
    occluded_share: float = 0.2
    support_gap_m: float = 0.02
    ring_px: int = 4
    nearer_m: float = 0.02
    #: one line of meaning per threshold with a default (`ecgrasp config`, [segment.<name>])
    meanings: ClassVar[dict[str, str]] = {
        "occluded_share": (
            "the share of the foot's ring nearer to the camera that hides the foot (share, 0-1)"
        ),
        "support_gap_m": (
            "how far under its lowest point a cluster next to its foot may end and carry it (m)"
        ),
        "ring_px": (
            "how far around the cluster's foot pixels the ring of pixels looked at reaches (px)"
        ),
        "nearer_m": "how much nearer to the camera than the foot a ring pixel hides it (m)",
    }
    name: ClassVar[str] = "reject_hanging"

    def run(self, clusters: FootClusters, ok: np.ndarray) -> dict[int, str]:
        out: dict[int, str] = {}
        resting: dict[int, set[int]] = {}
        for k in clusters.big.tolist():
            lo = clusters.low_m[k]
            if not ok[k - 1] or lo <= self.max_foot_m:
                continue
            nearer, _, _, under = around_foot(
                clusters,
                k,
                ring_px=self.ring_px,
                height_min_m=self.height_min_m,
                min_gap_m=self.nearer_m,
                plane_threshold_m=self.plane_threshold_m,
                support_from_m=lo - self.support_gap_m,
            )
            if nearer < self.occluded_share:  # (else its foot is hidden behind something)
                out[k] = f"hanging: lowest point {100 * lo:.1f} cm above the table"
                resting[k] = under
        # one next to whose foot a standing cluster rises to within support_gap_m of it rests
        # on that one (stacked, or a top cut off its sides): standing too, in turn; the small
        # clusters (pieces the size filter or the merges handle later) count as standing
        standing = np.concatenate([[False], ok])
        standing[list(out)] = False
        changed = True
        while changed:
            changed = False
            for k, under in resting.items():
                if k in out and any(standing[j] for j in under):
                    del out[k]
                    standing[k] = True
                    changed = True
        return out
