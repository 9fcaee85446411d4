"""With the colour image: a small cluster that is a smear of mixed pixels behind an object's
edge is no object (``smear.py``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.segment.passes.reject import Clusters
from ecgrasp.segment.smear import is_smear


@dataclass(frozen=True)
class Params:
    """``max_area_m2``: the seen area under which a cluster is small (only small ones are
    tested)."""

    max_area_m2: float
    name: ClassVar[str] = "reject_smear"

    def run(self, clusters: Clusters, ok: np.ndarray) -> dict[int, str]:
        frame = clusters.frame
        small = np.flatnonzero(ok & (clusters.seen_area_m2[1:] < self.max_area_m2)) + 1
        return {
            k: "a smear of mixed pixels behind an object's edge"
            for k in small.tolist()
            if is_smear(
                clusters.labels,
                k,
                frame.points_camera_m,
                frame.points_table_m[..., 2],
                np.asarray(frame.rgb),
                pixels=clusters.pixels_of(k),
            )
        }
