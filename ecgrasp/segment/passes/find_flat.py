"""Flat things lying on the table (markers, cloths), of a colour of their own and a rise of a
few millimetres (``flat.py``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.segment.context import FrameContext
from ecgrasp.segment.flat import flat_objects


@dataclass(frozen=True)
class Params:
    """``min_area_m2``: the smallest flat object; ``peel_outside_m``: how far outside a
    cluster's footprint a flat part of it is peeled off as an object of its own."""

    min_area_m2: float
    peel_outside_m: float
    name: ClassVar[str] = "flat"

    def run(
        self, objects: np.ndarray, free: np.ndarray, frame: FrameContext
    ) -> tuple[np.ndarray, int]:
        # (it finds its own free readings: the table's, around and under the objects)
        return flat_objects(
            frame.points_table_m,
            frame.depth_m,
            objects,
            np.asarray(frame.rgb),
            fx=frame.intrinsics.fx,
            fy=frame.intrinsics.fy,
            height_min_m=frame.height_min_m,
            clusters=objects,
            peel_outside_m=self.peel_outside_m,
            min_area_m2=self.min_area_m2,
            workspace_m=frame.workspace_m,
            xy_m=frame.xy_m,
            polygon_m=frame.polygon_m,
        )
