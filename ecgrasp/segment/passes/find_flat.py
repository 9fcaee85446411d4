"""Flat things lying on the table (markers, cloths), of a colour of their own and a rise of a
few millimetres (``flat.py``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.segment.context import FrameContext
from ecgrasp.segment.flat import flat_objects
from ecgrasp.segment.passes.thresholds import thresholds


@dataclass(frozen=True)
class Params:
    """``min_area_m2``: the smallest flat object; ``peel_outside_m``: how far outside a
    cluster's footprint a flat part of it is peeled off as an object of its own; the other
    thresholds of :func:`ecgrasp.segment.flat.flat_objects` (its defaults, the meaning in
    ``flat.py``'s module docstring)."""

    min_area_m2: float
    peel_outside_m: float
    min_samples: int = 25
    max_height_m: float = 0.015
    colour_sigmas: float = 7.0
    rise_sigmas: float = 1.0
    min_rise_m: float = 0.003
    rise_noise_sigmas: float = 2.5
    min_side_rise_m: float = 0.0025
    side_noise_sigmas: float = 1.5
    near_m: float = 0.01
    max_near_share: float = 0.15
    max_off_table: float = 0.2
    window_px: int = 21
    peel_tall_share: float = 0.5
    min_table_cells: int = 100
    min_window_table_share: float = 0.3
    grow_cells: int = 2
    ring_reach_cells: int = 8
    min_ring_table_cells: int = 20
    peel_ring_cells: int = 3
    peel_table_share: float = 0.3
    #: one line of meaning per threshold with a default (`ecgrasp config`, [segment.flat])
    #: the thresholds it divides by or steps with: above zero (``ecgrasp config`` checks)
    positive: ClassVar[frozenset[str]] = frozenset({"window_px"})
    meanings: ClassVar[dict[str, str]] = {
        "min_samples": (
            "fewest grid cells (2x2 px each) a flat group or a peeled part needs to be an object"
        ),
        "max_height_m": (
            "cells below this lie flat, others stand; a flat group's median is at most this (m)"
        ),
        "colour_sigmas": (
            "how far a candidate cell's colour must lie from the local table's (robust sigmas)"
        ),
        "rise_sigmas": (
            "how far a candidate cell must rise above the local table height (robust sigmas)"
        ),
        "min_rise_m": (
            "least rise of a group's median height above the median of its ring of table (m)"
        ),
        "rise_noise_sigmas": (
            "least rise of a group above its ring's median, in rise noise (robust sigmas)"
        ),
        "min_side_rise_m": (
            "least rise of a group's median height above the higher half of its ring (m)"
        ),
        "side_noise_sigmas": (
            "least rise of a group above its ring's higher half, in rise noise (robust sigmas)"
        ),
        "near_m": (
            "how close to a found object or a too-high reading a group's cell counts as near it (m)"
        ),
        "max_near_share": (
            "most share of a group's cells that may lie near what stands on the table (share, 0-1)"
        ),
        "max_off_table": (
            "most share of a group's ring without a reading or off the table level (share, 0-1)"
        ),
        "window_px": (
            "side of the box the local table height and colour are averaged over (cells of 2x2 px)"
        ),
        "peel_tall_share": (
            "least share of tall cells in a cluster for a flat part of it to be peeled (share, 0-1)"
        ),
        "min_table_cells": (
            "fewest table cells (2x2 px each) in the image for flat objects to be sought at all"
        ),
        "min_window_table_share": (
            "least share of a candidate cell's window_px box that is table cells (share, 0-1)"
        ),
        "grow_cells": (
            "how far a group grows into colour-distinct cells beside it; its ring lies past (cells)"
        ),
        "ring_reach_cells": (
            "how far from a group reaches the ring of table its height is compared with (cells)"
        ),
        "min_ring_table_cells": "fewest table cells in a group's ring of table (cells of 2x2 px)",
        "peel_ring_cells": (
            "width of the ring around a peeled part's core that is read for table (cells of 2x2 px)"
        ),
        "peel_table_share": (
            "least share of table cells in the ring around a peeled part's core (share, 0-1)"
        ),
    }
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
            **thresholds(self),
            workspace_m=frame.workspace_m,
            xy_m=frame.xy_m,
            polygon_m=frame.polygon_m,
        )
