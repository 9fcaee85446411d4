"""The planner's options (the plan's ``parameters``): :class:`PlannerParams` and the values its
choices may take."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ecgrasp.field.potential import FieldParams
from ecgrasp.place.dt import DT_M
from ecgrasp.place.gripper import GripperParams
from ecgrasp.place.methods import METHODS as _PROPOSERS

METHODS = tuple(_PROPOSERS)  # ("ellipse", "rect-apf", "rsc", "circle"): methods.py
INTERFERENCE = ("gripper", "dt")
PLACE_YAWS = ("keep", "free")


@dataclass(frozen=True)
class PlannerParams:
    """Every option of the planner (the plan's ``parameters``).

    Attributes
    ----------
    method : str
        'ellipse' (ours), 'rect-apf', 'rsc' or 'circle'.
    interference : str
        'gripper' (the objects in the fingers' way, the default) or 'dt' (the paper's rule).
    dt_m : float
        Dt (``interference = 'dt'``): interference threshold on the centre distance to the
        target, and the minimum distance of a placed centre from it. The gripper mode reports
        the objects left within Dt and does not use it otherwise.
    clearance_m : float
        Minimum gap between a placed footprint and every other footprint.
    resolution_m : float
        Grid step of the placement search (the answer is refined below it).
    place_yaw : str
        'keep' (the object keeps its yaw) or 'free' (the planner picks it, 15° steps).
    gripper : GripperParams
        The gripper (section ``[gripper]``); its ``max_opening_m`` is the plan's
        ``gripper_max_width_m``.
    field : FieldParams
        μ and the other field parameters.
    rsc_samples : int
        Number of placements the rsc baseline samples.
    """

    method: str = "ellipse"
    interference: str = "gripper"
    dt_m: float = DT_M
    clearance_m: float = 0.01
    resolution_m: float = 0.005
    place_yaw: str = "keep"
    gripper: GripperParams = field(default_factory=GripperParams)
    field: FieldParams = field(default_factory=FieldParams)
    rsc_samples: int = 2000

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}, got {self.method!r}")
        if self.place_yaw not in PLACE_YAWS:
            raise ValueError(f"place_yaw must be 'keep' or 'free', got {self.place_yaw!r}")
        if self.interference not in INTERFERENCE:
            raise ValueError(f"interference must be 'gripper' or 'dt', got {self.interference!r}")
        for name in ("dt_m", "resolution_m"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be finite and > 0, got {v}")
        if not (np.isfinite(self.clearance_m) and self.clearance_m >= 0):
            raise ValueError(f"clearance_m must be finite and ≥ 0, got {self.clearance_m}")

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "interference": self.interference,
            "dt_m": self.dt_m,
            "clearance_m": self.clearance_m,
            "resolution_m": self.resolution_m,
            "place_yaw": self.place_yaw,
            "gripper_max_width_m": self.gripper.max_opening_m,
            "gripper": self.gripper.to_dict(),
            "mu": self.field.mu,
            "k_rep": self.field.k_rep,
            "kappa": self.field.kappa,
            "h_ref_m": self.field.h_ref_m,
            "rsc_samples": self.rsc_samples,
        }
