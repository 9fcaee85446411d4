"""The interference mode ``dt`` (the paper's rule): every object whose centre is within Dt of the
target's, nearest first, each grasped across its width."""

from __future__ import annotations

import numpy as np

from ecgrasp.place.gripper import Grasp, GripperParams, grasp_at, wrap_half_pi
from ecgrasp.place.moves import Outcome, Run
from ecgrasp.place.scene import SceneState, object_name


def plan_dt(run: Run) -> Outcome:
    """The paper's rule: move every object within Dt of the target, nearest first."""
    scene, params, t_row = run.scene, run.params, run.t_row
    gp = params.gripper
    dt = params.dt_m
    moved_rows: set[int] = set()
    for _ in range(len(scene.ids)):
        xy = scene.xy()
        dist = np.hypot(*(xy - xy[t_row]).T)
        interf = [i for i in np.argsort(dist, kind="stable") if i != t_row and dist[i] < dt]
        if not interf:
            break
        g = int(interf[0])
        label = object_name(scene, g)
        if g in moved_rows:
            reason = f"{label} is again within Dt of the target after its move"
            return Outcome("infeasible", reason, run, None)
        width = float(scene.sizes_m[g, 1])
        if width > gp.max_opening_m:
            reason = (
                f"{label} is {width:.3f} m wide, more than the gripper's "
                f"{gp.max_opening_m:.3f} m: it cannot be grasped to clear the target"
            )
            return Outcome("infeasible", reason, run, None)
        why = {
            "rule": "dt",
            "distance_to_target_m": float(dist[g]),
            "reason": f"its centre is {dist[g]:.3f} m from the target's, within Dt = {dt:.3f} m",
        }
        reason = run.move(g, dt_m=dt, grasp=across_width(scene, g, gp), in_the_way=why)
        if reason is not None:
            return Outcome("infeasible", reason, run, None)
        moved_rows.add(g)
    width = float(scene.sizes_m[t_row, 1])
    if width > gp.max_opening_m:
        reason = (
            f"the target, {object_name(scene, t_row)}, is {width:.3f} m wide, more than the "
            f"gripper's {gp.max_opening_m:.3f} m"
        )
        return Outcome("infeasible", reason, run, None)
    status = "ok" if run.moves else "no_interference"
    return Outcome(status, None, run, across_width(scene, t_row, gp))


def across_width(scene: SceneState, row: int, gripper: GripperParams) -> Grasp:
    """The paper's grasp of ``row``: the jaws across its footprint's width (``size_m[1]``),
    opened by the margins where the gripper allows."""
    return grasp_at(
        row,
        center_xy_m=scene.centers_table_m[row, :2],
        yaw_rad=wrap_half_pi(float(scene.yaws_rad[row]) + np.pi / 2),
        width_m=float(scene.sizes_m[row, 1]),
        height_m=float(scene.sizes_m[row, 2]),
        gripper=gripper,
    )
