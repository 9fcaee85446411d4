"""An object seen in two parts on either side of a nearer one is one (``occlusion.py``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.segment.label_runs import LabelRuns
from ecgrasp.segment.occlusion import merge_occluded
from ecgrasp.segment.passes.box import ClusterBox
from ecgrasp.segment.passes.thresholds import thresholds


@dataclass(frozen=True)
class Params:
    """``max_seen_through``: the share of the gap between the parts where the table is seen
    (not hidden by the occluder) that still joins them. The others are the test's (see
    ``occlusion.py``), with :func:`merge_occluded`'s defaults: the pair's top difference, gap
    and joint extent (metres), the sampling grid, the depth below the lower top and the margin
    of a reading (metres), the occluder's overlap (m^2), the hull's points, the share of
    samples that must tell, and the larger part's pixels; with the colour image, the colour
    test's hue gap (degrees), grey chroma and chroma gap (CIELAB units)."""

    max_seen_through: float
    max_top_diff_m: float = 0.005
    max_gap_m: float = 0.15
    max_size_m: float = 0.40
    cell_m: float = 0.004
    below_top_m: float = 0.005
    margin_m: float = 0.015
    min_inside_area_m2: float = 2e-4
    max_hull_points: int = 4000
    min_observed: float = 0.5
    min_anchor_points: int = 160
    same_hue_deg: float = 12.0
    grey_chroma: float = 8.0
    grey_chroma_gap: float = 10.0
    #: one line of meaning per threshold with a default (`ecgrasp config`, [segment.<name>])
    #: the thresholds it divides by or steps with: above zero (``ecgrasp config`` checks)
    positive: ClassVar[frozenset[str]] = frozenset({"cell_m", "max_hull_points"})
    meanings: ClassVar[dict[str, str]] = {
        "max_top_diff_m": (
            "how far apart the two parts' tops (97.5th height percentile) may lie to be tested (m)"
        ),
        "max_gap_m": "the widest gap between the two parts' footprint boxes in the table plane (m)",
        "max_size_m": "the longest diagonal of the two parts' joint footprint box to be tested (m)",
        "cell_m": (
            "the grid cell on which the joint hull is sampled where it adds to the parts' hulls (m)"
        ),
        "below_top_m": "how far under the lower of the two tops the joint hull's samples lie (m)",
        "margin_m": (
            "how far a reading lies past a sample to be seen through (or before it, on a part) (m)"
        ),
        "min_inside_area_m2": (
            "the overlap of another cluster's hull with the joint hull that marks an occluder (m^2)"
        ),
        "max_hull_points": (
            "the most points a part's footprint hull is built from (larger parts thinned) (points)"
        ),
        "min_observed": (
            "the share of the samples that must have a reading telling solid from free (share, 0-1)"
        ),
        "min_anchor_points": (
            "the pixels the larger of the two parts must have for the pair to be tested (points)"
        ),
        "same_hue_deg": (
            "with colour, the widest gap between two coloured parts' mean hues to join them (deg)"
        ),
        "grey_chroma": "with colour, the mean chroma under which a part is grey (CIELAB units)",
        "grey_chroma_gap": (
            "with colour, the widest gap of mean chroma between a grey part and the other "
            "(CIELAB units)"
        ),
    }
    name: ClassVar[str] = "merge_occluded"
    uses_runs: ClassVar[bool] = True

    def run(self, labels: np.ndarray, box: ClusterBox, runs: LabelRuns | None) -> np.ndarray:
        K = box.intrinsics
        out, _ = merge_occluded(
            labels,
            box.points_table_m,
            box.frame_depth_m,
            T_camera_from_table=np.linalg.inv(box.T_table_from_camera),
            fx=K.fx,
            fy=K.fy,
            cx=K.cx,
            cy=K.cy,
            origin_px=box.origin_px,
            **thresholds(self),
            rgb=box.rgb,
            runs=runs,
        )
        return out
