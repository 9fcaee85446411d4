"""The warning for a target that nearer objects hide in part (``segment/hidden_share.py``).

Its footprint is then what the camera sees of it, and the object may reach further behind the
occluder: the plan's grasp of it is planned on the part seen.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

#: the share of the target's outline behind nearer surfaces from which the plan warns. Data
#: (simulated scenes 150-299 D435 ``near``, 150-249 Kinect v2 ``sd``, every object found):
#: under 0.3, 2-24 % of the objects are fitted more than 5 mm narrower than they are; from 0.3,
#: 41-87 %, and more than 15 mm narrower 28-87 %.
HIDDEN_WARN_SHARE = 0.3


def hidden_target(
    plan: dict[str, Any], labels: np.ndarray, depth_m: np.ndarray, *, round_ids: set[int]
) -> tuple[float | None, str | None]:
    """The hidden share of the plan's target's outline in the frame planned on (``labels``
    (H, W) int, the segment artifact's; ``depth_m`` (H, W) float, metres), and the warning when
    it reaches :data:`HIDDEN_WARN_SHARE` (None: no target, no reading around it, or too little
    hidden). A target fitted as a ball (``round_ids``: the objects whose footprint is the
    sphere's, completed behind what is seen) gets no warning."""
    from ecgrasp.segment.hidden_share import hidden_outline_share

    target = plan.get("target_id")
    if target is None:
        return None, None
    share = hidden_outline_share(labels, depth_m, int(target))
    if math.isnan(share):
        return None, None
    if share < HIDDEN_WARN_SHARE or int(target) in round_ids:
        return share, None
    return share, (
        f"the target, object {int(target)}, is hidden in part: {100 * share:.0f}% of "
        "its outline lies behind nearer objects, so its footprint is the part seen and it may "
        "reach further; check its grasp after the moves (perceive the scene again)"
    )
