"""The thresholds of the flat-object search (:func:`ecgrasp.segment.flat.flat_objects`), one
record for its steps (``flat_cells``, ``flat_groups``, ``flat_peel``); their meaning is in
``flat.py``'s module docstring."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any


@dataclass(frozen=True)
class FlatRules:
    """What makes a group of table-level cells a flat object, or a flat part of a cluster an
    object of its own (metres, m^2, shares 0-1; ``min_samples``, ``window_px`` (odd) and the
    ``..._cells`` in cells of 2x2 pixels; the peel's are ``peel_...``). Their defaults are
    those of :func:`ecgrasp.segment.flat.flat_objects`."""

    min_area_m2: float
    min_samples: int
    max_height_m: float
    colour_sigmas: float
    rise_sigmas: float
    min_rise_m: float
    rise_noise_sigmas: float
    min_side_rise_m: float
    side_noise_sigmas: float
    near_m: float
    max_near_share: float
    max_off_table: float
    window_px: int
    peel_outside_m: float
    peel_tall_share: float
    min_table_cells: int
    min_window_table_share: float
    grow_cells: int
    ring_reach_cells: int
    min_ring_table_cells: int
    peel_ring_cells: int
    peel_table_share: float

    @classmethod
    def among(cls, args: Mapping[str, Any]) -> FlatRules:
        """The thresholds among ``args`` (``flat_objects``' arguments by name; the others, its
        arrays and the camera's, are left out)."""
        return cls(**{f.name: args[f.name] for f in fields(cls)})
