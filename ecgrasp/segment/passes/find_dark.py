"""Black objects that a time-of-flight camera barely reads, found from the colour image
(``dark.py``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.segment.context import FrameContext
from ecgrasp.segment.dark import dark_objects
from ecgrasp.segment.passes.thresholds import thresholds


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
    #: one line of meaning per threshold with a default (`ecgrasp config`, [segment.dark])
    #: the thresholds it divides by or steps with: above zero (``ecgrasp config`` checks)
    positive: ClassVar[frozenset[str]] = frozenset({"sample_stride"})
    meanings: ClassVar[dict[str, str]] = {
        "min_region_px": "fewest pixels a free dark region needs to be an object (px)",
        "min_readings": (
            "fewest leftover readings, not an object's fringe, a dark region needs (points)"
        ),
        "high_m": "how far above the table a reading must lie to count as high, not a shadow's (m)",
        "min_high_share": "least share of a dark region's readings that must be high (share, 0-1)",
        "max_read_share": (
            "most share of a dark region's pixels that may have a depth reading (share, 0-1)"
        ),
        "max_chroma": "most mean chroma of a dark region, black being grey (CIELAB units)",
        "near_px": (
            "how near in the image an object pixel must lie for a reading to be its fringe (px)"
        ),
        "near_m": "how near in 3-D a reading must lie to a close object pixel to be its fringe (m)",
        "max_dark_neighbour_share": (
            "most share of a region's border object pixels that dark objects may hold (share, 0-1)"
        ),
        "window_margin_px": (
            "margin around the dark high readings' box within which dark regions are sought (px)"
        ),
        "sample_stride": (
            "the table's grey level is sampled on every this-many-th image pixel that is table"
        ),
    }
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
            **thresholds(self),
        )
