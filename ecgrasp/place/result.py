"""What the planner returns besides the plan dict: the record of each stage (for the field
artifact) and :class:`PlanResult`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ecgrasp.field.ellipse import Ellipse
from ecgrasp.field.potential import ObjectField
from ecgrasp.place.constraints import PlacementConstraints
from ecgrasp.place.search import Proposal


@dataclass
class StageRecord:
    """One stage of the plan, for the field artifact: grasped row, fields, proposal, mask."""

    step: int
    grasped_id: int
    fields: list[ObjectField]
    proposal: Proposal | None
    constraints: PlacementConstraints
    semi_axes_m: tuple[float, float]
    yaw_rad: float
    other_ellipses: list[Ellipse]


@dataclass
class PlanResult:
    """What :func:`run_planner` returns: the plan dict and the per-stage records."""

    plan: dict[str, Any]
    stages: list[StageRecord]
