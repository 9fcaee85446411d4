"""Touching objects of different colours are cut along the concave crease between them
(``touching.py``; needs the colour image)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.segment.label_runs import LabelRuns
from ecgrasp.segment.passes.box import ClusterBox
from ecgrasp.segment.passes.thresholds import thresholds
from ecgrasp.segment.touching import split_touching


@dataclass(frozen=True)
class Params:
    """``min_part_area_m2``: the smallest part (seen area) a cut may leave. The others are the
    steps' (see ``touching.py``), with :func:`split_touching`'s defaults: the crease's
    baseline, depth and noise, the closing radius (metres; robust sigmas), the colour
    distance, the rim's overlap and top, the inner object's rise, depth, top band and margin,
    the saturation and its share, the rise of two objects side by side, their foot and the
    footprints' cell."""

    min_part_area_m2: float
    baseline_m: float = 0.008
    crease_m: float = 0.003
    noise_sigmas: float = 4.0
    close_m: float = 0.008
    part_color: float = 15.0
    rim_overlap: float = 0.25
    rim_top_m: float = 0.01
    inside_rise_m: float = 0.015
    inside_depth_m: float = 0.03
    inside_top_m: float = 0.01
    inside_margin_m: float = 0.01
    hue_sat: float = 12.0
    hue_sat_share: float = 0.25
    apart_rise_m: float = 0.05
    foot_m: float = 0.015
    footprint_cell_m: float = 0.005
    #: one line of meaning per threshold with a default (`ecgrasp config`, [segment.touching])
    #: the thresholds it divides by or steps with: above zero (``ecgrasp config`` checks)
    positive: ClassVar[frozenset[str]] = frozenset({"footprint_cell_m"})
    meanings: ClassVar[dict[str, str]] = {
        "baseline_m": "how far on each side of a pixel the crease test reads the depth (m)",
        "crease_m": "how far the middle reading must lie behind the line through the outer two (m)",
        "noise_sigmas": (
            "robust sigmas of the sag over the cluster a crease must also exceed (robust sigmas)"
        ),
        "close_m": (
            "how far the creases and the cluster's border are grown to cut out the cores (m)"
        ),
        "part_color": (
            "adjacent parts closer than this in mean or saturated chroma join (CIELAB units)"
        ),
        "rim_overlap": (
            "footprint overlap, of the smaller part, joining a container's two sides (share, 0-1)"
        ),
        "rim_top_m": (
            "how close the tops of two overlapping parts must lie to join them as one container (m)"
        ),
        "inside_rise_m": (
            "how far a part must rise over its colour-joined neighbours to be tested as inside (m)"
        ),
        "inside_depth_m": (
            "median depth inside its neighbours' footprint hull that keeps such a part apart (m)"
        ),
        "inside_top_m": (
            "how far below its top an inner part's highest points lie, tested inside the hull (m)"
        ),
        "inside_margin_m": (
            "cells this far outside an inner part's top footprint go back to the part around it (m)"
        ),
        "hue_sat": (
            "chroma from which a pixel counts as saturated for a part's median (CIELAB units)"
        ),
        "hue_sat_share": (
            "share of a part's cells that must be saturated for their median chroma (share, 0-1)"
        ),
        "apart_rise_m": (
            "tops this far apart keep two parts standing on the table apart, any colour (m)"
        ),
        "foot_m": (
            "how high a part's 2nd-percentile height may lie for it to stand on the table (m)"
        ),
        "footprint_cell_m": (
            "side of the cells the parts' footprints are drawn on in the table plane (m)"
        ),
    }
    name: ClassVar[str] = "touching"
    uses_runs: ClassVar[bool] = False

    def run(self, labels: np.ndarray, box: ClusterBox, runs: LabelRuns | None) -> np.ndarray:
        out, _ = split_touching(
            labels,
            box.points_table_m,
            box.depth_m,
            box.rgb,
            fx=box.intrinsics.fx,
            fy=box.intrinsics.fy,
            **thresholds(self),
        )
        return out
