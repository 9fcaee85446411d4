"""The plan (``ecgrasp.plan/1``): an arrow per move, the moved footprints, the grasp, a summary.

All geometry in the table frame: each move's arrow goes from the pick centre to the place centre;
at the place pose the object's ellipse and rectangle are drawn on the table and its box is drawn
as a wireframe; the target grasp is a point at the grasp centre and a line across the jaws
(the footprint's width direction, ``grasp_width_m`` long).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from ecgrasp.viz import entities as ent
from ecgrasp.viz.colors import id_color
from ecgrasp.viz.log_objects import ellipse_outline, yaw_quaternion_xyzw
from ecgrasp.viz.log_segment import object_class_name

if TYPE_CHECKING:
    import rerun as rr

PLACED_FOOTPRINTS = f"{ent.PLAN_PLACED}/footprints"
PLACED_BOXES = f"{ent.PLAN_PLACED}/boxes"
GRASP_JAWS = f"{ent.PLAN_GRASP}/jaws"
GRASP_COLOR = (255, 60, 60)


def _vec(x: Any, n: int) -> np.ndarray:
    a = np.full(n, np.nan) if x is None else np.asarray(x, dtype=np.float64).reshape(-1)
    return a[:n]


def rectangle_at(
    center_xy: np.ndarray, length_m: float, width_m: float, yaw_rad: float
) -> np.ndarray:
    """(5, 3) closed outline of a length × width rectangle centred at ``center_xy``, at z 1 mm."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    hl, hw = 0.5 * length_m, 0.5 * width_m
    local = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw], [hl, hw]])
    out = np.zeros((5, 3))
    out[:, 0] = center_xy[0] + c * local[:, 0] - s * local[:, 1]
    out[:, 1] = center_xy[1] + s * local[:, 0] + c * local[:, 1]
    out[:, 2] = 0.001
    return out


def plan_summary_markdown(plan: Mapping[str, Any]) -> str:
    """The plan in words (Markdown): status, target, one table row per move, the grasp."""
    objects = {int(o["id"]): o for o in plan.get("objects", []) if "id" in o}

    def name(oid: Any) -> str:
        if oid is None:
            return "?"
        o = objects.get(int(oid))
        return object_class_name(int(oid), o.get("label", "?")) if o else f"#{oid}"

    def xy(p: Any) -> str:
        v = _vec(p, 2)
        return f"({v[0]:+.3f}, {v[1]:+.3f})"

    lines = [f"# Plan: {plan.get('status', '?')}", ""]
    if plan.get("target_id") is not None:
        lines.append(f"Target: **{name(plan.get('target_id'))}**")
    src = plan.get("source") or {}
    if src:
        lines.append(f"Source: `{src.get('log', '?')}` frame {src.get('frame_index', '?')}")
    if plan.get("reason"):
        lines.append(f"Reason: {plan['reason']}")
    interfering = [name(o["id"]) for o in plan.get("objects", []) if o.get("interference")]
    if interfering:
        lines.append(f"Interference objects: {', '.join(interfering)}")
    moves = plan.get("moves", [])
    lines += ["", f"## Moves ({len(moves)})", ""]
    if moves:
        lines += [
            "| step | object | from (m, table) | to (m, table) | yaw (deg) | field | clearance (m) "
            "| grasp width (m) |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for m in moves:
            pick, place = m.get("pick", {}), m.get("place", {})
            yaw = place.get("yaw_rad")
            lines.append(
                f"| {m.get('step', '?')} | {name(m.get('object_id'))} "
                f"| {xy(pick.get('center_table_m'))} | {xy(place.get('center_table_m'))} "
                f"| {math.degrees(yaw) if yaw is not None else float('nan'):.1f} "
                f"| {_fmt(m.get('field_value'))} | {_fmt(m.get('clearance_m'))} "
                f"| {_fmt(pick.get('grasp_width_m'))} |"
            )
    g = plan.get("grasp")
    if g:
        lines += [
            "",
            "## Grasp",
            "",
            f"{name(g.get('object_id'))} at {xy(g.get('center_table_m'))} m (table), "
            f"width {_fmt(g.get('grasp_width_m'))} m",
        ]
        if g.get("center_base_m") is not None:
            b = _vec(g["center_base_m"], 3)
            lines.append(f"in the base frame: ({b[0]:+.3f}, {b[1]:+.3f}, {b[2]:+.3f}) m")
    timings = plan.get("timings_ms") or {}
    if timings:
        lines += ["", "Timings (ms): " + ", ".join(f"{k} {_fmt(v)}" for k, v in timings.items())]
    return "\n".join(lines) + "\n"


def _fmt(v: Any) -> str:
    if v is None:
        return "–"
    try:
        return f"{float(v):.4g}"
    except (TypeError, ValueError):
        return str(v)


def log_plan(rec: rr.RecordingStream, plan: Mapping[str, Any]) -> dict[str, int]:
    """Log an ``ecgrasp.plan/1`` dict at the current time.

    Returns
    -------
    dict
        ``{"moves": n_arrows, "grasp": 0 or 1}``.
    """
    import rerun as rr

    objects = {int(o["id"]): o for o in plan.get("objects", []) if "id" in o}
    moves = list(plan.get("moves", []))
    origins, vectors, colors, labels = [], [], [], []
    strips, strip_colors = [], []
    box_c, box_h, box_yaw, box_col = [], [], [], []
    for m in moves:
        oid = int(m.get("object_id", 0))
        obj = objects.get(oid, {})
        pick = _vec(m.get("pick", {}).get("center_table_m"), 3)
        place = _vec(m.get("place", {}).get("center_table_m"), 3)
        if not (np.isfinite(pick).all() and np.isfinite(place).all()):
            continue
        col = tuple(int(c) for c in id_color(oid))
        origins.append(pick)
        vectors.append(place - pick)
        colors.append(col)
        labels.append(f"{m.get('step', '?')}: {object_class_name(oid, obj.get('label', '?'))}")
        pick_yaw = float(m.get("pick", {}).get("yaw_rad", obj.get("yaw_rad", 0.0)) or 0.0)
        place_yaw = float(m.get("place", {}).get("yaw_rad", pick_yaw) or 0.0)
        turn = place_yaw - pick_yaw
        size = _vec(obj.get("size_m"), 3)
        ell = obj.get("ellipse") or {}
        if ell.get("semi_axes_m") is not None:
            e_yaw = float(ell.get("yaw_rad", pick_yaw)) + turn
            strips.append(ellipse_outline(place[:2], _vec(ell["semi_axes_m"], 2), e_yaw))
            strip_colors.append(col)
        if np.isfinite(size[:2]).all():
            strips.append(rectangle_at(place[:2], size[0], size[1], place_yaw))
            strip_colors.append(col)
        if np.isfinite(size).all():
            box_c.append([place[0], place[1], 0.5 * size[2]])
            box_h.append(0.5 * size)
            box_yaw.append(place_yaw)
            box_col.append(col)
    rec.log(
        ent.PLAN_MOVES,
        rr.Arrows3D(
            origins=np.asarray(origins, np.float64).reshape(-1, 3),
            vectors=np.asarray(vectors, np.float64).reshape(-1, 3),
            colors=colors,
            labels=labels,
            radii=0.004,
        ),
    )
    rec.log(PLACED_FOOTPRINTS, rr.LineStrips3D(strips, colors=strip_colors, radii=0.002))
    rec.log(
        PLACED_BOXES,
        rr.Boxes3D(
            centers=np.asarray(box_c, np.float64).reshape(-1, 3),
            half_sizes=np.asarray(box_h, np.float64).reshape(-1, 3),
            quaternions=yaw_quaternion_xyzw(np.asarray(box_yaw)),
            colors=box_col,
            fill_mode="majorwireframe",
        ),
    )

    grasp = plan.get("grasp") or {}
    n_grasp = 0
    center = _vec(grasp.get("center_table_m"), 3)
    if grasp and np.isfinite(center).all():
        oid = int(grasp.get("object_id", 0))
        obj = objects.get(oid, {})
        width = float(grasp.get("grasp_width_m") or 0.0)
        yaw = float(grasp.get("yaw_rad") or 0.0)
        # The jaws close across the footprint's width: perpendicular to the major axis.
        d = np.array([-math.sin(yaw), math.cos(yaw), 0.0]) * 0.5 * width
        rec.log(
            ent.PLAN_GRASP,
            rr.Points3D(
                [center],
                colors=[GRASP_COLOR],
                radii=0.008,
                labels=[f"grasp {object_class_name(oid, obj.get('label', '?'))}, w {width:.3f} m"],
            ),
        )
        rec.log(
            GRASP_JAWS,
            rr.LineStrips3D([[center - d, center + d]], colors=[GRASP_COLOR], radii=0.003),
        )
        n_grasp = 1
    else:
        # A flat clear on each entity the grasp logs (rerun 0.47 deprecates recursive clears).
        for path in (ent.PLAN_GRASP, GRASP_JAWS):
            rec.log(path, rr.Clear(recursive=False))
    rec.log(
        ent.PLAN_SUMMARY, rr.TextDocument(plan_summary_markdown(plan), media_type="text/markdown")
    )
    return {"moves": len(origins), "grasp": n_grasp}
