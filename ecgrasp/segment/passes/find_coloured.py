"""Objects of a hue of their own among the readings the size filter left free
(``coloured.py``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.segment.coloured import coloured_objects
from ecgrasp.segment.context import FrameContext


@dataclass(frozen=True)
class Params:
    """``min_hue_deg``: how far its hue must lie from every object it borders."""

    min_hue_deg: float
    name: ClassVar[str] = "coloured"

    def run(
        self, objects: np.ndarray, free: np.ndarray, frame: FrameContext
    ) -> tuple[np.ndarray, int]:
        return coloured_objects(
            objects,
            frame.points_table_m,
            frame.depth_m,
            free,
            np.asarray(frame.rgb),
            frame.on_table,
            min_hue_deg=self.min_hue_deg,
        )
