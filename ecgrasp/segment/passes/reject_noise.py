"""A cluster no higher than the table's own noise at its depth is the noise, not an object.

Far from a stereo camera the table's readings stray by several millimetres (σ grows as z²),
correlated over the matching window, so patches of the table rise a centimetre off the plane
and cluster. Rendered D435 scenes gave such clusters 2.5-3.4 σ high (their 90th-percentile
height over the table's σ at their depth, ``table_noise.py``), the objects 7.8 σ or more.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.segment.passes.reject import Clusters
from ecgrasp.segment.table_noise import noise_at, noise_by_depth


@dataclass(frozen=True)
class Params:
    """``noise_sigmas``: the height, in the table's σ at the cluster's depth, that at least
    ``min_share`` of a cluster's points must reach."""

    noise_sigmas: float = 5.0
    min_share: float = 0.1
    #: one line of meaning per threshold with a default (`ecgrasp config`, [segment.<name>])
    meanings: ClassVar[dict[str, str]] = {
        "noise_sigmas": (
            "the height a cluster must reach, in robust sigmas of the table's readings at its "
            "depth (0 = off)"
        ),
        "min_share": (
            "the share of a cluster's points that must reach noise_sigmas to keep it (share, 0-1)"
        ),
    }
    name: ClassVar[str] = "reject_noise"

    def run(self, clusters: Clusters, ok: np.ndarray) -> dict[int, str]:
        if self.noise_sigmas <= 0 or not ok.any():
            return {}
        frame = clusters.frame
        depth = frame.depth_m
        mids, sigmas = noise_by_depth(depth, frame.points_table_m[..., 2], ~clusters.selected)
        if len(mids) == 0:
            return {}
        flat, ids = clusters.pixels
        z_sum = np.bincount(ids, weights=depth.ravel()[flat], minlength=clusters.n + 1)
        z_mean = z_sum / np.maximum(clusters.counts, 1)
        cut = self.noise_sigmas * noise_at(z_mean, mids, sigmas)
        tall = np.bincount(ids[clusters.heights_m >= cut[ids]], minlength=clusters.n + 1)
        low = ok & (tall[1:] < self.min_share * clusters.counts[1:])
        return {
            int(k): (
                f"noise: under {100 * self.min_share:.0f} % of its points reach "
                f"{self.noise_sigmas:g} x the table's noise at its depth "
                f"({1000 * cut[k]:.1f} mm)"
            )
            for k in np.flatnonzero(low) + 1
        }
