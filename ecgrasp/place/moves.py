"""One attempt at the moves (:class:`Run`): placing an object (the method's proposal, checked by
the shared checker) and recording the move, its stage and its timing; and what an interference
mode returns (:class:`Outcome`)."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ecgrasp.field.ellipse import Ellipse
from ecgrasp.field.potential import Grid
from ecgrasp.place.constraints import PlacementCheck, PlacementConstraints, check_placement
from ecgrasp.place.gripper import Grasp, wrap_half_pi
from ecgrasp.place.methods import ellipse_fields
from ecgrasp.place.methods import method as _method
from ecgrasp.place.opening import widest_clear_opening
from ecgrasp.place.params import PlannerParams
from ecgrasp.place.result import StageRecord
from ecgrasp.place.scene import SceneState, copy_scene, object_name
from ecgrasp.place.search import Proposal, StageContext

_FREE_YAW_STEPS = 12  # π/12 = 15° apart; an ellipse is symmetric under a turn by π


def _to_base(T: np.ndarray | None, p: np.ndarray) -> list[float] | None:
    if T is None:
        return None
    return [float(v) for v in (T[:3, :3] @ p + T[:3, 3])]


@dataclass
class Run:
    """One attempt at the moves: a copy of the scene and the moves, stages and timings made on
    it (the gripper mode tries several sequences and keeps the best)."""

    scene: SceneState
    t_row: int
    ws: tuple[float, float, float, float]
    poly: np.ndarray | None
    params: PlannerParams
    grid: Grid
    rng: np.random.Generator
    T_bt: np.ndarray | None
    moves: list[dict[str, Any]] = field(default_factory=list)
    stages: list[StageRecord] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)

    def fork(self) -> Run:
        return Run(
            copy_scene(self.scene), self.t_row, self.ws, self.poly, self.params, self.grid,
            self.rng, self.T_bt, list(self.moves), list(self.stages), dict(self.timings),
        )  # fmt: skip

    def move(
        self,
        g: int,
        *,
        dt_m: float,
        grasp: Grasp,
        in_the_way: dict[str, Any],
        keep_out: Sequence[Ellipse] = (),
        keep_out_names: Sequence[str] = (),
        open_wide: bool = False,
    ) -> str | None:
        """Place object row ``g`` (the method's proposal, checked); None when done, else why
        not. The move is recorded with its pick grasp and why it was in the way; with
        ``open_wide``, that grasp opened as wide as the scene lets the hand come down both at
        the pick and at the set-down (:func:`widest_clear_opening`)."""
        scene, params = self.scene, self.params
        step = len(self.moves) + 1
        xy = scene.xy()
        t = self.t_row
        label = object_name(scene, g)
        others = [i for i in range(len(scene.ids)) if i != g]
        constraints = PlacementConstraints(
            self.ws,
            (float(xy[t, 0]), float(xy[t, 1])),
            dt_m,
            params.clearance_m,
            self.poly,
            keep_out=tuple(keep_out),
            keep_out_names=tuple(keep_out_names),
        )
        prop, other_ell = self._propose(step, g, others, xy, constraints)
        if prop is None:
            return _no_placement_reason(label, dt_m, keep_out, params.clearance_m)
        moved_e = scene.ellipses[g].moved(prop.center_m, prop.yaw_rad)
        check = check_placement(moved_e, other_ell, constraints)
        if not check.ok:
            return (
                f"method {params.method} proposed an invalid placement for {label}: {check.reason}"
            )
        self._record_move(step, g, prop, moved_e, check, grasp, in_the_way, open_wide)
        return None

    def _propose(
        self,
        step: int,
        g: int,
        others: list[int],
        xy: np.ndarray,
        constraints: PlacementConstraints,
    ) -> tuple[Proposal | None, list[Ellipse]]:
        """The method's proposal for row ``g`` (timed, and recorded as stage ``step``), and the
        other footprints it was made among."""
        scene, params = self.scene, self.params
        d_cg = float(np.min(np.hypot(*(xy[others] - xy[g]).T))) if others else 1.0
        e_g = scene.ellipses[g]
        if params.place_yaw == "free":
            yaws = [e_g.yaw_rad + k * np.pi / _FREE_YAW_STEPS for k in range(_FREE_YAW_STEPS)]
        else:
            yaws = [e_g.yaw_rad]
        ctx = StageContext(
            g, others, self.t_row, scene, d_cg, constraints, params, yaws, self.grid, self.rng
        )
        t0 = time.perf_counter()
        prop = _method(params.method)(ctx)
        self.timings[f"stage_{step}"] = (time.perf_counter() - t0) * 1e3
        other_ell = [scene.ellipses[i] for i in others]
        self.stages.append(
            StageRecord(
                step,
                int(scene.ids[g]),
                prop.fields if prop and prop.fields else ellipse_fields(ctx),
                prop,
                constraints,
                e_g.semi_axes_m,
                prop.yaw_rad if prop else e_g.yaw_rad,
                other_ell,
            )
        )
        return prop, other_ell

    def _record_move(
        self,
        step: int,
        g: int,
        prop: Proposal,
        moved_e: Ellipse,
        check: PlacementCheck,
        grasp: Grasp,
        in_the_way: dict[str, Any],
        open_wide: bool,
    ) -> None:
        """Record the move of row ``g`` to ``prop`` (its footprint there ``moved_e``) and make
        it in the scene: the box centre turns with the footprint about the ellipse centre."""
        scene = self.scene
        boxes_at_pick = scene.boxes()
        e_g = scene.ellipses[g]
        dyaw = prop.yaw_rad - e_g.yaw_rad
        pick_c = scene.centers_table_m[g].copy()
        place_c = np.array([prop.center_m[0], prop.center_m[1], pick_c[2]])
        # The box centre moves rigidly with the ellipse centre (they may differ slightly).
        off = pick_c[:2] - e_g.center
        c, s = np.cos(dyaw), np.sin(dyaw)
        place_c[:2] = np.array(prop.center_m) + np.array(
            [c * off[0] - s * off[1], s * off[0] + c * off[1]]
        )
        new_yaw = wrap_half_pi(scene.yaws_rad[g] + dyaw)
        pick_yaw = float(scene.yaws_rad[g])
        scene.ellipses[g] = moved_e
        scene.centers_table_m[g] = place_c
        scene.yaws_rad[g] = new_yaw
        put = grasp.moved((place_c[0], place_c[1]), dyaw)
        if open_wide:
            opening = widest_clear_opening(
                [(grasp, boxes_at_pick), (put, scene.boxes())],
                clearance_m=self.params.clearance_m,
                max_opening_m=self.params.gripper.max_opening_m,
            )
            grasp, put = replace(grasp, opening_m=opening), replace(put, opening_m=opening)
        self.moves.append(
            {
                "step": step,
                "object_id": int(scene.ids[g]),
                "pick": {
                    "center_table_m": [float(v) for v in pick_c],
                    "center_base_m": _to_base(self.T_bt, pick_c),
                    "yaw_rad": pick_yaw,
                    "grasp_width_m": float(scene.sizes_m[g, 1]),
                    "grasp": grasp.to_dict(),
                },
                "place": {
                    "center_table_m": [float(v) for v in place_c],
                    "center_base_m": _to_base(self.T_bt, place_c),
                    "yaw_rad": float(new_yaw),
                    "grasp": put.to_dict(),
                },
                "field_value": float(prop.field_value),
                "clearance_m": float(check.clearance_m),
                "in_the_way": in_the_way,
            }
        )


def _no_placement_reason(
    label: str, dt_m: float, keep_out: Sequence[Ellipse], clearance_m: float
) -> str:
    """Why the method found no valid centre for ``label``: the constraints that were in force."""
    why = []
    if dt_m > 0:
        why.append(f"is closer than Dt = {dt_m:.3f} m to the target")
    why.append("lets its footprint leave the workspace")
    if keep_out:
        why.append("comes within the gripper's way to an object still to be grasped")
    why.append(f"comes within {clearance_m:.3f} m of another object")
    return (
        f"no valid placement for {label}: every centre in the workspace "
        + ", ".join(why[:-1])
        + f" or {why[-1]}"
    )


@dataclass
class Outcome:
    """An interference mode's result: status, reason, the run kept, the target's grasp, the
    reasons objects within Dt stayed, and the search record."""

    status: str
    reason: str | None
    run: Run
    target_grasp: Grasp | None
    left_reasons: dict[int, str] = field(default_factory=dict)
    search: dict[str, Any] = field(default_factory=dict)
