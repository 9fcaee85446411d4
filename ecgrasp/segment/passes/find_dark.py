"""Black objects that a time-of-flight camera barely reads, found from the colour image
(``dark.py``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.segment.context import FrameContext
from ecgrasp.segment.dark import dark_objects


@dataclass(frozen=True)
class Params:
    """``max_luma_ratio``: darker than this share of the table's grey level."""

    max_luma_ratio: float
    name: ClassVar[str] = "dark"

    def run(
        self, objects: np.ndarray, free: np.ndarray, frame: FrameContext
    ) -> tuple[np.ndarray, int]:
        return dark_objects(
            objects,
            frame.points_table_m,
            free,
            np.asarray(frame.rgb),
            frame.on_table,
            max_luma_ratio=self.max_luma_ratio,
        )
