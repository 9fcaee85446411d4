"""The opening a plan records for the target's grasp: as wide as the scene allows.

The planner decides with the least opening the fingers need (the object's width plus the
margins, ``gripper.grasp_at``); the grasp it records for the target is then opened wider where
nothing stands in the way (docs/method.md, "A grasp").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from ecgrasp.place.gripper import Boxes, Grasp, ways_of

#: the openings :func:`opened_wide` tries, this far apart (metres)
OPENING_STEP_M = 0.001


def opened_wide(grasp: Grasp, boxes: Boxes, *, clearance_m: float, max_opening_m: float) -> Grasp:
    """``grasp`` with the jaws opened as wide as the boxes let them: the widest opening, up to
    ``max_opening_m`` in steps of :data:`OPENING_STEP_M`, whose sweep keeps ``clearance_m``
    from every other box (:func:`in_the_way` empty); ``grasp`` itself when no wider one is
    clear (or it is not clear itself).

    The opening the planner decides with is the object's width plus the margins: the least
    the fingers need. They come down beside an object seen from one side, whose hidden back
    and centre are estimates (a ball's centre within a millimetre or two, a target hemmed in
    by others seen as a sliver of its width): where nothing stands in the way, the fingers
    come down as far out as the scene allows, so what the estimate missed has room between
    them. The fingers' positions still keep ``clearance_m`` from every other object.
    """
    opening = widest_clear_opening(
        [(grasp, boxes)], clearance_m=clearance_m, max_opening_m=max_opening_m
    )
    return grasp if opening == grasp.opening_m else replace(grasp, opening_m=opening)


def widest_clear_opening(
    sites: Sequence[tuple[Grasp, Boxes]], *, clearance_m: float, max_opening_m: float
) -> float:
    """The widest opening of one hand that comes down at several ``sites`` (each a grasp and
    the boxes standing around it then; the grasps share their opening): up to
    ``max_opening_m`` in steps of :data:`OPENING_STEP_M` from the first grasp's, the first
    whose sweep keeps ``clearance_m`` from every other box at every site; the first grasp's
    own opening when no wider one is clear everywhere. A pick's hand comes down at the
    object and again where it sets it down (``moves.py``), and must be clear at both."""
    lo = float(sites[0][0].opening_m)
    n = int(np.floor((float(max_opening_m) - lo) / OPENING_STEP_M + 1e-9))
    if n <= 0:
        return lo
    openings = [lo + k * OPENING_STEP_M for k in range(n, 0, -1)]
    clear = np.ones(n, dtype=bool)
    for grasp, boxes in sites:
        wider = [replace(grasp, opening_m=o) for o in openings]
        clear &= np.array([not way for way in ways_of(wider, boxes, clearance_m=clearance_m)])
    return openings[int(np.argmax(clear))] if clear.any() else lo
