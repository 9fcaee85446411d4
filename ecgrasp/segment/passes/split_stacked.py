"""An object standing on another's top face is cut off it (``stacked.py``; needs colour)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.segment.label_runs import LabelRuns
from ecgrasp.segment.passes.box import ClusterBox
from ecgrasp.segment.passes.thresholds import thresholds
from ecgrasp.segment.stacked import split_stacked


@dataclass(frozen=True)
class Params:
    """``min_face_area_m2``: the smallest top face (seen area) another object may stand on.
    The others are the steps' (see ``stacked.py``), with :func:`split_stacked`'s defaults: the
    face's height, the smallest piece, the face's normal, the shares of a piece over the face
    and of the face around it, the colour distance and saturation, the cut above the face,
    the face's band, the margins of the face's hull and of a piece's footprint, the foot's
    rise, the face's height window."""

    min_face_area_m2: float
    min_face_height_m: float = 0.02
    min_part_area_m2: float = 1e-3
    face_normal_z: float = 0.95
    support_share: float = 0.6
    face_around: float = 0.3
    part_color: float = 15.0
    hue_sat: float = 12.0
    cut_above_m: float = 0.01
    face_band_m: float = 0.01
    support_margin_m: float = 0.015
    around_margin_m: float = 0.01
    foot_rise_m: float = 0.003
    face_window_m: float = 0.01
    #: one line of meaning per threshold with a default (`ecgrasp config`, [segment.stacked])
    #: the thresholds it divides by or steps with: above zero (``ecgrasp config`` checks)
    positive: ClassVar[frozenset[str]] = frozenset({"face_window_m"})
    meanings: ClassVar[dict[str, str]] = {
        "min_face_height_m": (
            "how far a supporting face must lie above the table and below the cluster's top (m)"
        ),
        "min_part_area_m2": (
            "smallest seen area of a piece above the face that may be cut off as an object (m^2)"
        ),
        "face_normal_z": (
            "smallest |n_z| of a pixel's unit normal for it to count as horizontal (cosine, 0-1)"
        ),
        "support_share": (
            "share of a piece's points that must lie over the face's hull (share, 0-1)"
        ),
        "face_around": (
            "share of the face's points that must lie outside a piece's footprint (share, 0-1)"
        ),
        "part_color": (
            "least chroma distance of a piece from the rest below it for it to split (CIELAB units)"
        ),
        "hue_sat": (
            "chroma from which a pixel counts as saturated for the median colour (CIELAB units)"
        ),
        "cut_above_m": (
            "how far above the face a point must lie to belong to the pieces standing on it (m)"
        ),
        "face_band_m": (
            "how close to the face's height the points whose hull is the face must lie (m)"
        ),
        "support_margin_m": (
            "how far outside the face's hull a piece's point may lie and still be over it (m)"
        ),
        "around_margin_m": (
            "how far outside a piece's footprint a face point must lie to count as around it (m)"
        ),
        "foot_rise_m": (
            "how far above the face the rest's pixels in a piece's footprint join it as foot (m)"
        ),
        "face_window_m": (
            "height window whose horizontal pixels' seen area makes one face; steps by half (m)"
        ),
    }
    name: ClassVar[str] = "stacked"
    uses_runs: ClassVar[bool] = False

    def run(self, labels: np.ndarray, box: ClusterBox, runs: LabelRuns | None) -> np.ndarray:
        out, _ = split_stacked(
            labels,
            box.points_table_m,
            box.depth_m,
            box.rgb,
            fx=box.intrinsics.fx,
            fy=box.intrinsics.fy,
            **thresholds(self),
        )
        return out
