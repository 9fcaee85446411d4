"""A cluster that barely rises off the table is no object: too few of its points reach the
smallest object height."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.segment.passes.reject import Clusters


@dataclass(frozen=True)
class Params:
    """``min_height_m``: the height that at least ``min_share`` of a cluster's points reach."""

    min_height_m: float
    min_share: float = 0.1
    #: one line of meaning per threshold with a default (`ecgrasp config`, [segment.<name>])
    meanings: ClassVar[dict[str, str]] = {
        "min_share": (
            "the share of a cluster's points that must reach min_height_m to keep it (share, 0-1)"
        ),
    }
    name: ClassVar[str] = "reject_short"

    def run(self, clusters: Clusters, ok: np.ndarray) -> dict[int, str]:
        tall = clusters.count_at_least(self.min_height_m)
        short = ok & (tall[1:] < self.min_share * clusters.counts[1:])
        why = (
            f"short: under {100 * self.min_share:.0f} % of its points reach "
            f"{100 * self.min_height_m:.1f} cm"
        )
        return {int(k): why for k in np.flatnonzero(short) + 1}
