"""The plan document ``ecgrasp.plan/1``: building it and validating it (docs/artifacts.md).

Only keys are ever added to this schema; :func:`validate_plan` checks every key the issue lists
and ignores extra ones.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

SCHEMA = "ecgrasp.plan/1"
STATUSES = ("ok", "no_interference", "infeasible", "target_not_found")


class PlanSchemaError(ValueError):
    """A dict is not a valid ``ecgrasp.plan/1`` plan; the message names the offending key."""


def _f(v: float) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def _mat(T: Any) -> list[list[float]] | None:
    if T is None:
        return None
    return [[float(x) for x in row] for row in np.asarray(T, dtype=np.float64).reshape(4, 4)]


def build_plan(
    *,
    status: str,
    reason: str | None,
    target_row: int | None,
    moves: list[dict[str, Any]],
    scene: Any,
    initial: Any,
    params: Any,
    source: Mapping[str, Any] | None,
    T_base_from_table: np.ndarray | None,
    T_table_from_camera: np.ndarray | None,
    timings_ms: Mapping[str, float],
) -> dict[str, Any]:
    """Assemble the plan dict from the planner's results (``scene`` after the moves,
    ``initial`` before them; the objects list describes the initial scene)."""
    if status not in STATUSES:
        raise ValueError(f"unknown plan status {status!r}")
    src = dict(source or {})
    T_bt = None if T_base_from_table is None else np.asarray(T_base_from_table, dtype=np.float64)
    objects = _object_records(initial, target_row, float(params.dt_m), T_bt)
    grasp = _grasp_record(scene, target_row, T_bt)
    T_tc = (
        _mat(T_table_from_camera)
        if T_table_from_camera is not None
        else [[float(i == j) for j in range(4)] for i in range(4)]
    )
    return {
        "schema": SCHEMA,
        "status": status,
        "source": {
            "log": str(src.get("log", "")),
            "frame_index": int(src.get("frame_index", 0)),
            "log_time_ns": int(src.get("log_time_ns", 0)),
        },
        "frames": {"T_base_from_table": _mat(T_bt), "T_table_from_camera": T_tc},
        "target_id": int(initial.ids[target_row]) if target_row is not None else None,
        "objects": objects,
        "moves": moves,
        "grasp": grasp,
        "reason": reason,
        "parameters": params.to_dict(),
        "timings_ms": {k: float(v) for k, v in timings_ms.items()},
    }


def _to_base(T_bt: np.ndarray | None, p: np.ndarray) -> list[float] | None:
    if T_bt is None:
        return None
    return [float(v) for v in (T_bt[:3, :3] @ p + T_bt[:3, 3])]


def _object_records(
    initial: Any, target_row: int | None, dt: float, T_bt: np.ndarray | None
) -> list[dict[str, Any]]:
    """The plan's ``objects``: every object of the initial scene, its distance to the target
    and whether that is within ``dt``."""
    xy0 = initial.xy()
    objects = []
    for i in range(len(initial.ids)):
        e = initial.ellipses[i]
        d = float(np.hypot(*(xy0[i] - xy0[target_row]))) if target_row is not None else None
        objects.append(
            {
                "id": int(initial.ids[i]),
                "label": initial.labels[i],
                "source": initial.sources[i],
                "score": _f(initial.scores[i]),
                "center_table_m": [float(v) for v in initial.centers_table_m[i]],
                "center_base_m": _to_base(T_bt, initial.centers_table_m[i]),
                "yaw_rad": float(initial.yaws_rad[i]),
                "size_m": [float(v) for v in initial.sizes_m[i]],
                "ellipse": {
                    "center_m": [float(e.center_m[0]), float(e.center_m[1])],
                    "semi_axes_m": [float(e.a), float(e.b)],
                    "yaw_rad": float(e.yaw_rad),
                },
                "interference": bool(d is not None and i != target_row and d < dt),
                "distance_to_target_m": d if d is not None else None,
            }
        )
    return objects


def _grasp_record(
    scene: Any, target_row: int | None, T_bt: np.ndarray | None
) -> dict[str, Any] | None:
    """The plan's ``grasp``: the target where it stands after the moves (None: no target)."""
    if target_row is None:
        return None
    c = scene.centers_table_m[target_row]
    return {
        "object_id": int(scene.ids[target_row]),
        "center_table_m": [float(v) for v in c],
        "center_base_m": _to_base(T_bt, c),
        "yaw_rad": float(scene.yaws_rad[target_row]),
        "grasp_width_m": float(scene.sizes_m[target_row, 1]),
    }


# ---------------------------------------------------------------------------------------------
# validation


def _req(d: Mapping[str, Any], key: str, where: str) -> Any:
    if not isinstance(d, Mapping):
        raise PlanSchemaError(f"{where} must be an object, got {type(d).__name__}")
    if key not in d:
        raise PlanSchemaError(f"{where}.{key} is missing")
    return d[key]


def _num(v: Any, where: str, *, nullable: bool = False) -> None:
    if v is None and nullable:
        return
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise PlanSchemaError(f"{where} must be a number, got {v!r}")
    if not math.isfinite(float(v)):
        raise PlanSchemaError(f"{where} must be finite, got {v!r}")


def _int(v: Any, where: str, *, nullable: bool = False) -> None:
    if v is None and nullable:
        return
    if isinstance(v, bool) or not isinstance(v, int):
        raise PlanSchemaError(f"{where} must be an integer, got {v!r}")


def _vec(v: Any, n: int, where: str, *, nullable: bool = False) -> None:
    if v is None and nullable:
        return
    if not isinstance(v, Sequence) or isinstance(v, str) or len(v) != n:
        raise PlanSchemaError(f"{where} must be a list of {n} numbers, got {v!r}")
    for k, x in enumerate(v):
        _num(x, f"{where}[{k}]")


def _matrix(v: Any, where: str, *, nullable: bool) -> None:
    if v is None and nullable:
        return
    if not isinstance(v, Sequence) or len(v) != 4:
        raise PlanSchemaError(f"{where} must be a 4x4 list, got {v!r}")
    for k, row in enumerate(v):
        _vec(row, 4, f"{where}[{k}]")


def validate_plan(plan: Mapping[str, Any]) -> None:
    """Raise :class:`PlanSchemaError` unless ``plan`` follows ``ecgrasp.plan/1`` (extra keys ok)."""
    status, target_id = _check_head(plan)
    objs = _req(plan, "objects", "plan")
    if not isinstance(objs, list):
        raise PlanSchemaError("plan.objects must be a list")
    ids = _check_objects(objs, status)
    if status != "target_not_found" and target_id not in ids:
        raise PlanSchemaError(f"plan.target_id {target_id} is not among plan.objects")
    moves = _req(plan, "moves", "plan")
    if not isinstance(moves, list):
        raise PlanSchemaError("plan.moves must be a list")
    _check_moves(moves, ids)
    _check_grasp(_req(plan, "grasp", "plan"), status)
    reason = _req(plan, "reason", "plan")
    if reason is not None and not isinstance(reason, str):
        raise PlanSchemaError("plan.reason must be a string or null")
    if status in ("infeasible", "target_not_found") and not reason:
        raise PlanSchemaError(f"plan.reason must say why the status is {status}")
    if status == "ok" and not moves:
        raise PlanSchemaError("plan.status ok needs at least one move (else no_interference)")
    if status == "no_interference" and moves:
        raise PlanSchemaError("plan.status no_interference must have no moves")
    if not isinstance(_req(plan, "parameters", "plan"), Mapping):
        raise PlanSchemaError("plan.parameters must be an object")
    tm = _req(plan, "timings_ms", "plan")
    if not isinstance(tm, Mapping):
        raise PlanSchemaError("plan.timings_ms must be an object")
    for k, v in tm.items():
        _num(v, f"plan.timings_ms.{k}")


def _check_head(plan: Mapping[str, Any]) -> tuple[Any, Any]:
    """Check ``schema``, ``status``, ``source``, ``frames`` and ``target_id``; return the
    status and the target id."""
    if _req(plan, "schema", "plan") != SCHEMA:
        raise PlanSchemaError(f"plan.schema must be {SCHEMA!r}, got {plan['schema']!r}")
    status = _req(plan, "status", "plan")
    if status not in STATUSES:
        raise PlanSchemaError(f"plan.status must be one of {', '.join(STATUSES)}, got {status!r}")
    src = _req(plan, "source", "plan")
    if not isinstance(_req(src, "log", "plan.source"), str):
        raise PlanSchemaError("plan.source.log must be a string")
    _int(_req(src, "frame_index", "plan.source"), "plan.source.frame_index")
    _int(_req(src, "log_time_ns", "plan.source"), "plan.source.log_time_ns")
    frames = _req(plan, "frames", "plan")
    _matrix(
        _req(frames, "T_base_from_table", "plan.frames"),
        "plan.frames.T_base_from_table",
        nullable=True,
    )
    _matrix(
        _req(frames, "T_table_from_camera", "plan.frames"),
        "plan.frames.T_table_from_camera",
        nullable=False,
    )
    target_id = _req(plan, "target_id", "plan")
    _int(target_id, "plan.target_id", nullable=status == "target_not_found")
    return status, target_id


def _check_objects(objs: list[Any], status: Any) -> set[Any]:
    """Check each of ``plan.objects``; return their ids."""
    ids = set()
    for k, o in enumerate(objs):
        w = f"plan.objects[{k}]"
        _int(_req(o, "id", w), f"{w}.id")
        ids.add(o["id"])
        if not isinstance(_req(o, "label", w), str):
            raise PlanSchemaError(f"{w}.label must be a string")
        if _req(o, "source", w) not in ("detected", "clustered"):
            raise PlanSchemaError(
                f"{w}.source must be 'detected' or 'clustered', got {o['source']!r}"
            )
        _num(_req(o, "score", w), f"{w}.score", nullable=True)
        _vec(_req(o, "center_table_m", w), 3, f"{w}.center_table_m")
        _vec(_req(o, "center_base_m", w), 3, f"{w}.center_base_m", nullable=True)
        _num(_req(o, "yaw_rad", w), f"{w}.yaw_rad")
        _vec(_req(o, "size_m", w), 3, f"{w}.size_m")
        el = _req(o, "ellipse", w)
        _vec(_req(el, "center_m", f"{w}.ellipse"), 2, f"{w}.ellipse.center_m")
        _vec(_req(el, "semi_axes_m", f"{w}.ellipse"), 2, f"{w}.ellipse.semi_axes_m")
        _num(_req(el, "yaw_rad", f"{w}.ellipse"), f"{w}.ellipse.yaw_rad")
        if not isinstance(_req(o, "interference", w), bool):
            raise PlanSchemaError(f"{w}.interference must be true or false")
        _num(
            _req(o, "distance_to_target_m", w),
            f"{w}.distance_to_target_m",
            nullable=status == "target_not_found",
        )
    return ids


def _check_moves(moves: list[Any], ids: set[Any]) -> None:
    """Check each of ``plan.moves``: numbered from 1, of an object among ``ids``."""
    for k, m in enumerate(moves):
        w = f"plan.moves[{k}]"
        _int(_req(m, "step", w), f"{w}.step")
        if m["step"] != k + 1:
            raise PlanSchemaError(f"{w}.step must be {k + 1}, got {m['step']}")
        _int(_req(m, "object_id", w), f"{w}.object_id")
        if m["object_id"] not in ids:
            raise PlanSchemaError(f"{w}.object_id {m['object_id']} is not among plan.objects")
        pick = _req(m, "pick", w)
        _vec(_req(pick, "center_table_m", f"{w}.pick"), 3, f"{w}.pick.center_table_m")
        _vec(_req(pick, "center_base_m", f"{w}.pick"), 3, f"{w}.pick.center_base_m", nullable=True)
        _num(_req(pick, "yaw_rad", f"{w}.pick"), f"{w}.pick.yaw_rad")
        _num(_req(pick, "grasp_width_m", f"{w}.pick"), f"{w}.pick.grasp_width_m")
        place = _req(m, "place", w)
        _vec(_req(place, "center_table_m", f"{w}.place"), 3, f"{w}.place.center_table_m")
        _vec(
            _req(place, "center_base_m", f"{w}.place"), 3, f"{w}.place.center_base_m", nullable=True
        )
        _num(_req(place, "yaw_rad", f"{w}.place"), f"{w}.place.yaw_rad")
        _num(_req(m, "field_value", w), f"{w}.field_value")
        _num(_req(m, "clearance_m", w), f"{w}.clearance_m")


def _check_grasp(grasp: Any, status: Any) -> None:
    """Check ``plan.grasp`` (null only when the target is not found)."""
    if grasp is None:
        if status != "target_not_found":
            raise PlanSchemaError("plan.grasp may only be null when the target is not found")
    else:
        _int(_req(grasp, "object_id", "plan.grasp"), "plan.grasp.object_id")
        _vec(_req(grasp, "center_table_m", "plan.grasp"), 3, "plan.grasp.center_table_m")
        _vec(
            _req(grasp, "center_base_m", "plan.grasp"), 3, "plan.grasp.center_base_m", nullable=True
        )
        _num(_req(grasp, "yaw_rad", "plan.grasp"), "plan.grasp.yaw_rad")
        _num(_req(grasp, "grasp_width_m", "plan.grasp"), "plan.grasp.grasp_width_m")
