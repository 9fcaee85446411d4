"""The opening a plan records for the target's grasp: as wide as the scene allows.

The planner decides with the least opening the fingers need (the object's width plus the
margins, ``gripper.grasp_at``); the grasp it records for the target is then opened wider where
nothing stands in the way (docs/method.md, "A grasp").
"""

from __future__ import annotations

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
    lo = float(grasp.opening_m)
    n = int(np.floor((float(max_opening_m) - lo) / OPENING_STEP_M + 1e-9))
    if n <= 0:
        return grasp
    wider = [replace(grasp, opening_m=lo + k * OPENING_STEP_M) for k in range(n, 0, -1)]
    for g, way in zip(wider, ways_of(wider, boxes, clearance_m=clearance_m), strict=True):
        if not way:
            return g
    return grasp
