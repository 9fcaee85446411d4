"""Interference selection, the moving sequence, placement search and the plan (BRIEF.md stage 5).

:func:`plan_placements` takes the objects table of a ``fit-ellipses`` artifact as data (a dict of
columns, interfaces item 4) and returns the ``ecgrasp.plan/1`` dict. Which objects are moved,
and in what order, is the *interference mode* (``docs/method.md``):

- ``gripper`` (default): the objects in the way of the gripper's fingers (:mod:`ecgrasp.place.
  gripper`) on their way down to a grasp of the target; the target's grasp and the sequence
  of moves (each move itself a clear grasp) with the fewest moves, then the least displacement,
  then the best clearance (:mod:`ecgrasp.place.sequence`); placements are kept out of the
  hand's way to every later pick and to the target;
- ``dt`` (the paper's rule): every object whose centre is within Dt of the target's, nearest
  first, each grasped across its width (``size_m[1]`` ≤ the gripper's maximum opening).

Each move: the placement method proposes a pose for the moved object g (``ellipse``: minimum
of the resultant elliptical-cone field over the valid centres of a grid, then refined
continuously); the shared checker (:mod:`ecgrasp.place.constraints`) validates it; g is moved
there and becomes a repulsive object for the next stage.

The planner's parts: its options (:mod:`~ecgrasp.place.params`), the scene it moves
(:mod:`~ecgrasp.place.scene`), the target (:mod:`~ecgrasp.place.target`), one move
(:mod:`~ecgrasp.place.moves`), the two interference modes (:mod:`~ecgrasp.place.dt_mode`,
:mod:`~ecgrasp.place.gripper_mode`) and the stage records (:mod:`~ecgrasp.place.result`); this
module runs them. Every name it had before them is still imported here (``from
ecgrasp.place.planner import ...`` keeps working).
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ecgrasp.detect.labels import same_label as same_label
from ecgrasp.field.ellipse import Ellipse as Ellipse
from ecgrasp.field.potential import FieldParams as FieldParams
from ecgrasp.field.potential import Grid
from ecgrasp.field.potential import ObjectField as ObjectField
from ecgrasp.place.constraints import PlacementConstraints as PlacementConstraints
from ecgrasp.place.constraints import check_placement as check_placement
from ecgrasp.place.dt import DT_M as DT_M
from ecgrasp.place.dt_mode import across_width as across_width
from ecgrasp.place.dt_mode import plan_dt
from ecgrasp.place.gripper import Boxes as Boxes
from ecgrasp.place.gripper import Grasp as Grasp
from ecgrasp.place.gripper import GripperParams as GripperParams
from ecgrasp.place.gripper import grasp_at as grasp_at
from ecgrasp.place.gripper import grasp_yaws as grasp_yaws
from ecgrasp.place.gripper import grasps_of as grasps_of
from ecgrasp.place.gripper import in_the_way as in_the_way
from ecgrasp.place.gripper import sweep_gaps_m as sweep_gaps_m
from ecgrasp.place.gripper import sweeps_gaps_m as sweeps_gaps_m
from ecgrasp.place.gripper import ways_from_gaps as ways_from_gaps
from ecgrasp.place.gripper import wrap_half_pi as wrap_half_pi
from ecgrasp.place.gripper_mode import plan_gripper
from ecgrasp.place.methods import ellipse_fields as ellipse_fields
from ecgrasp.place.moves import Outcome, Run
from ecgrasp.place.params import INTERFERENCE as INTERFERENCE
from ecgrasp.place.params import METHODS as METHODS
from ecgrasp.place.params import PLACE_YAWS as PLACE_YAWS
from ecgrasp.place.params import PlannerParams
from ecgrasp.place.result import PlanResult
from ecgrasp.place.result import StageRecord as StageRecord
from ecgrasp.place.scene import SceneState, copy_scene, scene_from_table
from ecgrasp.place.search import Proposal as Proposal
from ecgrasp.place.search import StageContext as StageContext
from ecgrasp.place.sequence import search_sequences as search_sequences
from ecgrasp.place.target import PIXEL_SNAP_RADIUS_PX as PIXEL_SNAP_RADIUS_PX
from ecgrasp.place.target import PixelOutsideImageError as PixelOutsideImageError
from ecgrasp.place.target import TargetMatch as TargetMatch
from ecgrasp.place.target import TargetSnap as TargetSnap
from ecgrasp.place.target import check_pixel_target as check_pixel_target
from ecgrasp.place.target import find_target
from ecgrasp.place.target import parse_pixel_target as parse_pixel_target
from ecgrasp.place.target import resolve_target as resolve_target
from ecgrasp.place.target import snap_pixel as snap_pixel
from ecgrasp.place.workspace_polygon import as_polygon


def run_planner(
    objects: Mapping[str, np.ndarray],
    *,
    target: str | int,
    workspace_table_m: Sequence[float],
    workspace_polygon_table_m: np.ndarray | Sequence[Sequence[float]] | None = None,
    params: PlannerParams = PlannerParams(),  # noqa: B008 (frozen, as before the split)
    labels_image: np.ndarray | None = None,
    T_base_from_table: np.ndarray | None = None,
    T_table_from_camera: np.ndarray | None = None,
    source: Mapping[str, Any] | None = None,
    rng: int | np.random.Generator | None = None,
) -> PlanResult:
    """Plan the moves that free the target; see :func:`plan_placements` (this also returns the
    per-stage fields, for the field artifact)."""
    from ecgrasp.place.plan import build_plan

    t_start = time.perf_counter()
    rng = np.random.default_rng(rng)
    ws, poly = _workspace(workspace_table_m, workspace_polygon_table_m)
    ws_record = {
        "workspace_table_m": list(ws),
        "workspace_polygon_table_m": None if poly is None else poly.tolist(),
    }
    scene = scene_from_table(objects)
    T_bt = None if T_base_from_table is None else np.asarray(T_base_from_table, dtype=np.float64)
    initial = copy_scene(scene)
    match = find_target(scene, target, labels_image=labels_image)
    t_row, reason = match.row, match.reason
    timings: dict[str, float] = {}
    common = dict(
        params=params,
        source=source,
        T_base_from_table=T_bt,
        T_table_from_camera=T_table_from_camera,
        initial=initial,
    )
    if t_row is None:
        timings["total"] = (time.perf_counter() - t_start) * 1e3
        plan = build_plan(
            status="target_not_found",
            reason=reason,
            target_row=None,
            moves=[],
            scene=scene,
            timings_ms=timings,
            **common,
        )
        plan["parameters"].update(ws_record, target=str(target))
        return PlanResult(plan, [])
    snap_record = None if match.snap is None else match.snap.to_dict()

    grid = Grid.over(ws, params.resolution_m)
    base = Run(scene, t_row, ws, poly, params, grid, rng, T_bt)
    out = plan_dt(base) if params.interference == "dt" else plan_gripper(base)
    timings.update(out.run.timings)
    timings["total"] = (time.perf_counter() - t_start) * 1e3
    plan = build_plan(
        status=out.status,
        reason=out.reason,
        target_row=t_row,
        moves=out.run.moves,
        scene=out.run.scene,
        timings_ms=timings,
        **common,
    )
    plan["parameters"].update(ws_record, target=str(target))
    _add_outcome(plan, out, params, initial, t_row)
    if snap_record is not None:
        plan["target_snap"] = snap_record
    return PlanResult(plan, out.run.stages)


def _workspace(
    workspace_table_m: Sequence[float],
    workspace_polygon_table_m: np.ndarray | Sequence[Sequence[float]] | None,
) -> tuple[tuple[float, ...], np.ndarray | None]:
    """The workspace rectangle as 4 floats and the polygon as a (K, 2) array (or None); raises
    ValueError for a malformed one."""
    ws = tuple(float(v) for v in workspace_table_m)
    if len(ws) != 4 or not (ws[2] > ws[0] and ws[3] > ws[1]) or not all(np.isfinite(ws)):
        raise ValueError(
            f"workspace must be xmin,ymin,xmax,ymax with max > min, got {workspace_table_m}"
        )
    poly = None
    if workspace_polygon_table_m is not None:
        poly = as_polygon(workspace_polygon_table_m, name="workspace polygon")
    return ws, poly


def _add_outcome(
    plan: dict[str, Any], out: Outcome, params: PlannerParams, initial: SceneState, t_row: int
) -> None:
    """What the plan says of the interference mode's outcome beyond the moves: each object's
    ``within_dt`` (and, in the gripper mode, ``interference``: moved), the target's gripper
    grasp and the ``interference`` record."""
    moved_ids = {m["object_id"] for m in out.run.moves}
    for o in plan["objects"]:
        d = o["distance_to_target_m"]
        o["within_dt"] = bool(o["id"] != plan["target_id"] and d is not None and d < params.dt_m)
        if params.interference == "gripper":
            o["interference"] = o["id"] in moved_ids
    if out.target_grasp is not None:
        plan["grasp"]["gripper"] = out.target_grasp.to_dict()
    plan["interference"] = _interference_record(out, params, initial, t_row, moved_ids)


def _interference_record(
    out: Outcome,
    params: PlannerParams,
    initial: SceneState,
    t_row: int,
    moved_ids: set[int],
) -> dict[str, Any]:
    """The plan's ``interference`` record: the mode, the objects left within Dt, the search."""
    xy = initial.xy()
    dist = np.hypot(*(xy - xy[t_row]).T)
    left = []
    for i in np.argsort(dist, kind="stable"):
        oid = int(initial.ids[i])
        if i == t_row or dist[i] >= params.dt_m or oid in moved_ids:
            continue
        left.append(
            {
                "object_id": oid,
                "distance_to_target_m": float(dist[i]),
                "why": out.left_reasons.get(int(i), "not moved: the plan stopped before it"),
            }
        )
    rec: dict[str, Any] = {"mode": params.interference, "dt_m": params.dt_m, "left_within_dt": left}
    rec.update(out.search)
    return rec


def plan_placements(
    objects: Mapping[str, np.ndarray],
    *,
    target: str | int,
    workspace_table_m: Sequence[float],
    workspace_polygon_table_m: np.ndarray | Sequence[Sequence[float]] | None = None,
    params: PlannerParams = PlannerParams(),  # noqa: B008 (frozen, as before the split)
    labels_image: np.ndarray | None = None,
    T_base_from_table: np.ndarray | None = None,
    T_table_from_camera: np.ndarray | None = None,
    source: Mapping[str, Any] | None = None,
    rng: int | np.random.Generator | None = None,
) -> dict[str, Any]:
    """Plan how to clear the interference objects and grasp the target: the ``ecgrasp.plan/1`` dict.

    Parameters
    ----------
    objects : mapping of str to ndarray
        The objects table of one frame of a ``fit-ellipses`` artifact (interfaces item 4):
        ``id``, ``label``, ``source``, ``score``, ``center_table_m`` (N, 3), ``center_base_m``
        (optional), ``yaw_rad``, ``size_m`` (N, 3), ``ellipse_center_m`` (N, 2),
        ``ellipse_semi_axes_m`` (N, 2), ``ellipse_yaw_rad``; table frame, metres, radians.
    target : str or int
        A class label, ``id:N`` or ``pixel:U,V`` (needs ``labels_image``).
    workspace_table_m : sequence of 4 floats
        (xmin, ymin, xmax, ymax) of the workspace Wm, table frame.
    workspace_polygon_table_m : (K, 2) array-like, optional
        Wm as a simple polygon (table frame, metres; the default workspace of a log: the board
        shrunk by its clearance): every placed footprint lies inside it and inside the
        rectangle (which should hold it; the field grid covers the rectangle). None: the
        rectangle alone. Both are recorded in the plan's ``parameters``.
    params : PlannerParams
    labels_image : ndarray of int32, shape (H, W), optional
        The instance label image (value = object id), for ``pixel:U,V``.
    T_base_from_table, T_table_from_camera : ndarray (4, 4), optional
        Reported in the plan; the first also gives every ``center_base_m``.
    source : mapping, optional
        ``{"log", "frame_index", "log_time_ns"}`` for the plan's ``source``.
    rng : int or Generator, optional
        Seed of the rsc baseline's sampling (the other methods are deterministic).

    Returns
    -------
    dict
        The plan; ``status`` is ok, no_interference, infeasible or target_not_found (then
        ``reason`` says why). Raises ValueError for malformed input.
    """
    return run_planner(
        objects,
        target=target,
        workspace_table_m=workspace_table_m,
        workspace_polygon_table_m=workspace_polygon_table_m,
        params=params,
        labels_image=labels_image,
        T_base_from_table=T_base_from_table,
        T_table_from_camera=T_table_from_camera,
        source=source,
        rng=rng,
    ).plan
