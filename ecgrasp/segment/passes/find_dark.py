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
    """``max_luma_ratio``: darker than this share of the table's grey level; the other
    thresholds of :func:`ecgrasp.segment.dark.dark_objects` (its defaults and their meaning
    there)."""

    max_luma_ratio: float
    min_region_px: int = 150
    min_readings: int = 20
    high_m: float = 0.02
    min_high_share: float = 0.5
    max_read_share: float = 0.35
    max_chroma: float = 6.0
    near_px: int = 3
    near_m: float = 0.02
    max_dark_neighbour_share: float = 0.5
    window_margin_px: int = 48
    sample_stride: int = 4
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
            min_region_px=self.min_region_px,
            min_readings=self.min_readings,
            high_m=self.high_m,
            min_high_share=self.min_high_share,
            max_read_share=self.max_read_share,
            max_chroma=self.max_chroma,
            near_px=self.near_px,
            near_m=self.near_m,
            max_dark_neighbour_share=self.max_dark_neighbour_share,
            window_margin_px=self.window_margin_px,
            sample_stride=self.sample_stride,
        )
