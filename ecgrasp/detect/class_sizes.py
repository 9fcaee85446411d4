"""Plausible footprint sizes of the tabletop COCO classes, for checking a detection's object.

A detection names a cluster only when the cluster's footprint (its longest horizontal side,
metres) lies within the range of the detector's class (:mod:`ecgrasp.segment.naming`). The
ranges are generous on purpose: they reject a "laptop" box naming an 8 cm cup or a "cup" box
naming a 40 cm board, never a real object seen in part or lying down.

Source: typical sizes of everyday products (a mug 8-12 cm across with its handle, a 1.5 l
bottle 9 cm across and 33 cm long lying down, a 15" laptop 36 x 25 cm, a full-size keyboard
44 cm, paperbacks to A4 books 11-30 cm, bananas 15-25 cm), with the lower bound about half
the smallest common size (a partly hidden object shows less) and the upper bound about 1.5x
the largest one (a lying object, a handle, flying pixels along the edges). Classes that are
no tabletop objects (person, chair, dining table, tv, ...) have no entry: their detections
skip the size test and are matched by their box alone.
"""

from __future__ import annotations

from ecgrasp.detect.labels import label_key

#: ``{class label: (min, max)}``: longest horizontal side of the footprint, metres.
FOOTPRINT_RANGE_M: dict[str, tuple[float, float]] = {
    "bottle": (0.03, 0.45),
    "wine glass": (0.03, 0.25),
    "cup": (0.03, 0.25),
    "fork": (0.06, 0.35),
    "knife": (0.06, 0.40),
    "spoon": (0.06, 0.35),
    "bowl": (0.05, 0.45),
    "banana": (0.06, 0.35),
    "apple": (0.03, 0.15),
    "orange": (0.03, 0.15),
    "sandwich": (0.05, 0.30),
    "broccoli": (0.04, 0.35),
    "carrot": (0.04, 0.35),
    "hot dog": (0.06, 0.35),
    "pizza": (0.10, 0.60),
    "donut": (0.04, 0.20),
    "cake": (0.04, 0.45),
    "sports ball": (0.03, 0.35),
    "mouse": (0.04, 0.20),
    "remote": (0.06, 0.35),
    "keyboard": (0.20, 0.70),
    "cell phone": (0.05, 0.25),
    "laptop": (0.18, 0.60),
    "book": (0.06, 0.50),
    "clock": (0.04, 0.45),
    "vase": (0.04, 0.45),
    "scissors": (0.06, 0.35),
    "teddy bear": (0.06, 0.60),
    "toothbrush": (0.08, 0.30),
}

_BY_KEY = {label_key(k): v for k, v in FOOTPRINT_RANGE_M.items()}


def footprint_range_m(label: str) -> tuple[float, float] | None:
    """``(min, max)`` longest footprint side of class ``label`` in metres (any case), or None
    when the class has no entry (no size test)."""
    return _BY_KEY.get(label_key(label))
