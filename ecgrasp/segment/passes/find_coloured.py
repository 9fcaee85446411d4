"""Objects of a hue of their own among the readings the size filter left free
(``coloured.py``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.segment.coloured import coloured_objects
from ecgrasp.segment.context import FrameContext
from ecgrasp.segment.passes.thresholds import thresholds


@dataclass(frozen=True)
class Params:
    """``min_hue_deg``: how far its hue must lie from every object it borders; the other
    thresholds of :func:`ecgrasp.segment.coloured.coloured_objects` (its defaults and their
    meaning there)."""

    min_hue_deg: float
    min_chroma: float = 20.0
    min_table_delta_e: float = 25.0
    min_region_px: int = 40
    min_readings: int = 15
    high_m: float = 0.02
    near_px: int = 5
    near_m: float = 0.02
    ring_px: int = 5
    grey_chroma: float = 8.0
    join_hue_deg: float = 30.0
    join_nearer_m: float = 0.05
    reach_px: int = 12
    sample_stride: int = 4
    max_table_samples: int = 1024
    #: one line of meaning per threshold with a default (`ecgrasp config`, [segment.coloured])
    #: the thresholds it divides by or steps with: above zero (``ecgrasp config`` checks)
    positive: ClassVar[frozenset[str]] = frozenset(
        {"ring_px", "sample_stride", "max_table_samples"}
    )
    meanings: ClassVar[dict[str, str]] = {
        "min_chroma": "least chroma for a pixel to be of a colour of its own (CIELAB units)",
        "min_table_delta_e": (
            "least distance of a pixel's colour from the table's median colour (CIELAB units)"
        ),
        "min_region_px": (
            "fewest pixels a free region of a colour of its own needs to be an object (px)"
        ),
        "min_readings": (
            "fewest readings, not an object's fringe, a region needs to be an object (points)"
        ),
        "high_m": "how far above the table a leftover reading must lie to seed a region (m)",
        "near_px": (
            "how near in the image an object pixel must lie for a reading to be its fringe (px)"
        ),
        "near_m": "how near in 3-D a reading must lie to a close object pixel to be its fringe (m)",
        "ring_px": "how far around a region the pixels of the objects it borders are read (px)",
        "grey_chroma": (
            "a neighbour whose median chroma is under this is grey, unlike any hue (CIELAB units)"
        ),
        "join_hue_deg": (
            "hue gap below which parts seen past one occluder are sides of one object (degrees)"
        ),
        "join_nearer_m": (
            "how much nearer the camera an occluder must lie than the sides seen past it (m)"
        ),
        "reach_px": "how far from the seed readings the free pixels of a region may lie (px)",
        "sample_stride": (
            "the table's colour is sampled on every this-many-th image pixel that is table"
        ),
        "max_table_samples": "the most table pixels the table's median colour is taken from (px)",
    }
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
            **thresholds(self),
        )
