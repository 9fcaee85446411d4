"""An independent check of a plan's grasps against the true scene: does a finger meet an object?

The planner decides what is in the gripper's way from the *estimated* boxes with its own
separating-axis test (:mod:`ecgrasp.place.gripper`). This module shares none of that: it takes
the finger boxes the plan records (``moves[k].pick.grasp``, ``moves[k].place.grasp`` and
``grasp.gripper``) and the simulator's *true* footprints (rectangles, or circles for cylinders
and spheres), moves the true objects as the plan says, and measures each box against each
standing object with the exact footprint distance of
:func:`ecgrasp.simulate.footprint.footprint_distance`. A box meets an object when their
footprints overlap (distance ≤ 0) and the object's top is above the box's bottom (the hand
comes down from above to that height). The fingers are measured against the object they grasp
too: the open fingers come down beside it, so a finger that meets it is a gripper opened for a
narrower object than the true one (a perceived width or centre off by more than the margin).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ecgrasp.simulate.footprint import footprint_distance, footprint_inside
from ecgrasp.simulate.scene import Footprint, Scene, SceneObject

#: A plan object matches the true object nearest its centre within this (perceived plans).
MATCH_RADIUS_M = 0.05


def _match(scene: Scene, plan: Mapping[str, Any]) -> dict[int, SceneObject]:
    """Plan object id -> the true object nearest its centre (within :data:`MATCH_RADIUS_M`)."""
    out = {}
    for o in plan["objects"]:
        xy = np.asarray(o["center_table_m"][:2], dtype=np.float64)
        best = min(scene.objects, key=lambda t: math.dist(t.center_xy_table_m, xy))
        if math.dist(best.center_xy_table_m, xy) <= MATCH_RADIUS_M:
            out[int(o["id"])] = best
    return out


def _moved_as_planned(true: SceneObject, move: Mapping[str, Any]) -> SceneObject:
    """The true object moved as the plan's ``move`` moves its estimate: rigidly, about the
    estimate's box centre."""
    pick = np.asarray(move["pick"]["center_table_m"][:2], dtype=np.float64)
    place = np.asarray(move["place"]["center_table_m"][:2], dtype=np.float64)
    dyaw = float(move["place"]["yaw_rad"]) - float(move["pick"]["yaw_rad"])
    c, s = math.cos(dyaw), math.sin(dyaw)
    off = np.asarray(true.center_xy_table_m) - pick
    new_xy = place + np.array([c * off[0] - s * off[1], s * off[0] + c * off[1]])
    return true.moved(tuple(new_xy), true.yaw_rad + dyaw)


def _box_footprint(box: Mapping[str, Any]) -> Footprint:
    length, width = (float(v) for v in box["size_m"])
    yaw = float(box["yaw_rad"])
    if width > length:
        length, width, yaw = width, length, yaw + math.pi / 2
    return Footprint("rect", tuple(float(v) for v in box["center_table_m"][:2]), yaw, length, width)


def _meets(
    grasp: Mapping[str, Any], standing: list[SceneObject], where: str, *, fingers_only: bool = False
) -> list[str]:
    out = []
    for box in grasp["finger_boxes"]:
        if fingers_only and box["name"] == "palm":
            continue
        fp = _box_footprint(box)
        for obj in standing:
            if float(obj.size_m[2]) <= float(box["z_min_m"]):
                continue
            d = footprint_distance(fp, obj.footprint())
            if d <= 0:
                out.append(
                    f"{where}: {box['name']} meets the true {obj.label} (id {obj.id}), "
                    f"{-d * 1e3:.1f} mm deep"
                )
    return out


def grasp_collisions(scene: Scene, plan: Mapping[str, Any]) -> list[str]:
    """Every finger box of every pick, of every set-down (where the plan records the hand there,
    ``moves[k].place.grasp``: it opens to let the object go) and of the target's grasp that
    meets a true object, and every finger (not the palm, which stops at its top) that meets the
    object it grasps: the open fingers come down beside it, so one that meets it is a gripper
    opened for a narrower object than the true one.

    Parameters
    ----------
    scene : Scene
        The true scene (table frame) the plan was made on, before any move.
    plan : mapping
        An ``ecgrasp.plan/1`` plan with the grasp records of ``--interference`` (any mode).

    Returns
    -------
    list of str
        One line per (box, object) that meet, empty when every grasp is clear. Raises
        ValueError when a moved object or the target matches no true object, or a grasp record
        is missing.
    """
    match = _match(scene, plan)
    state = {o.id: o for o in scene.objects}
    lines: list[str] = []
    for m in plan["moves"]:
        oid = int(m["object_id"])
        if oid not in match:
            raise ValueError(f"moved object {oid} matches no true object")
        true = state[match[oid].id]
        grasp = m["pick"].get("grasp")
        if grasp is None:
            raise ValueError(f"move {m['step']} records no pick grasp")
        standing = [o for k, o in state.items() if k != true.id]
        where = f"move {m['step']} (pick of object {oid})"
        lines += _meets(grasp, standing, where)
        lines += _meets(grasp, [true], f"{where}, its own object", fingers_only=True)
        state[true.id] = _moved_as_planned(true, m)
        put = m["place"].get("grasp")
        if put is not None:  # the hand opens to let go where it set the object down
            lines += _meets(put, standing, f"move {m['step']} (set-down of object {oid})")
    return lines + _final(plan, match, state)


def _final(
    plan: Mapping[str, Any], match: dict[int, SceneObject], state: dict[int, SceneObject]
) -> list[str]:
    """The target's grasp in the final scene (nothing when the plan has no grasp)."""
    if plan.get("grasp") is None or plan["status"] == "infeasible":
        return []
    grasp = plan["grasp"].get("gripper")
    if grasp is None:
        raise ValueError("the plan records no gripper grasp of the target")
    tid = int(plan["target_id"])
    if tid not in match:
        raise ValueError(f"the target, object {tid}, matches no true object")
    standing = [o for k, o in state.items() if k != match[tid].id]
    return _meets(grasp, standing, "the target's grasp") + _meets(
        grasp, [state[match[tid].id]], "the target's grasp, the target itself", fingers_only=True
    )


def placements_clear(scene: Scene, plan: Mapping[str, Any]) -> bool:
    """Whether every move of a plan made on the true ``scene`` (ids as in the scene) sets its
    object down inside the workspace with its true footprint clear of every other one (as the
    scene stands at that move)."""
    objs = {o.id: o for o in scene.objects}
    for m in plan["moves"]:
        o = objs[m["object_id"]].moved(
            tuple(m["place"]["center_table_m"][:2]), m["place"]["yaw_rad"]
        )
        if not _set_down_clear(o, objs, scene.workspace_table_m):
            return False
    return True


def _set_down_clear(o: SceneObject, objs: dict[int, SceneObject], workspace) -> bool:
    """Whether ``o``, set down where it now is, lies inside the workspace with its footprint
    clear of every other object of ``objs`` (id -> object, as the scene stands); if so it is
    recorded there, in place."""
    if not footprint_inside(o.footprint(), workspace):
        return False
    fp = o.footprint()
    if any(k != o.id and footprint_distance(fp, p.footprint()) <= 0 for k, p in objs.items()):
        return False
    objs[o.id] = o
    return True


def perceived_placements_clear(scene: Scene, plan: Mapping[str, Any]) -> bool:
    """:func:`placements_clear` for a plan made on *perceived* objects: each moved object is
    the true object nearest its estimate's centre (within :data:`MATCH_RADIUS_M`), moved
    rigidly as the plan moves the estimate; False when a moved object matches none."""
    match = _match(scene, plan)
    objs = {o.id: o for o in scene.objects}
    for m in plan["moves"]:
        oid = int(m["object_id"])
        if oid not in match:
            return False
        if not _set_down_clear(
            _moved_as_planned(objs[match[oid].id], m), objs, scene.workspace_table_m
        ):
            return False
    return True
