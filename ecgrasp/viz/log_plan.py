"""The plan (``ecgrasp.plan/1``): an arrow per move, the moved footprints, the grasp, a summary.

All geometry in the table frame: each move's arrow goes from the pick centre to the place centre;
at the place pose the object's ellipse and rectangle are drawn on the table and its box is drawn
as a wireframe; the target grasp is a point at the grasp centre and a line across the jaws.
When the plan carries the gripper's grasp records (``grasp.gripper``, each move's
``pick.grasp``; ``ecgrasp/place/gripper.py``), the jaw line lies along the grasp's own jaw axis
(``opening_m`` long, at the fingertips' height) and the hand's three prisms (finger 1, finger 2,
the palm) are drawn as wireframe boxes: the target's in the grasp colour, each move's at its
pick pose in the moved object's colour. A plan without them (older plans, or made without the
gripper model) gets the old jaw line, across the footprint's width (``grasp_width_m`` long), and
no boxes.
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
FINGER_BOX_HEIGHT_M = 0.10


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


def finger_boxes_3d(
    grasp: Mapping[str, Any] | None, *, height_m: float = FINGER_BOX_HEIGHT_M
) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """The hand's prisms of one grasp record (``Grasp.to_dict()``) as finite boxes, table frame.

    Each prism of the record (``finger_boxes``: ``center_table_m`` (x, y), ``size_m`` (along the
    jaw axis, across it), ``yaw_rad``, ``z_min_m``) reaches up from its bottom without end: the
    hand comes down from above, so whatever stands under its footprint taller than the bottom
    is in its way, however high it is. A viewer needs a top, so each box is drawn ``height_m``
    tall from its bottom (10 cm: above the fingertips and the palm's underside of a tabletop
    grasp, short enough not to hide the scene). A box with a missing or non-finite value is
    left out.

    Returns
    -------
    centers : (N, 3) float
        Box centres (m, table frame): the prism's (x, y) and ``z_min_m + height_m / 2``.
    half_sizes : (N, 3) float
        Half sizes (m) along the box's own axes (the jaw axis, across it, Z).
    yaws : (N,) float
        Rotation about +Z of each box (rad, the jaw axis from the table X axis).
    names : list of str
        The prisms' names ("finger 1", "finger 2", "palm").
    """
    centers, halves, yaws, names = [], [], [], []
    for b in (grasp or {}).get("finger_boxes") or []:
        c = _vec(b.get("center_table_m"), 2)
        size = _vec(b.get("size_m"), 2)
        yaw = float(b["yaw_rad"]) if b.get("yaw_rad") is not None else math.nan
        z0 = float(b["z_min_m"]) if b.get("z_min_m") is not None else math.nan
        if not (np.isfinite(c).all() and np.isfinite(size).all() and math.isfinite(yaw + z0)):
            continue
        centers.append([c[0], c[1], z0 + 0.5 * height_m])
        halves.append([0.5 * size[0], 0.5 * size[1], 0.5 * height_m])
        yaws.append(yaw)
        names.append(str(b.get("name", "?")))
    return (
        np.asarray(centers, np.float64).reshape(-1, 3),
        np.asarray(halves, np.float64).reshape(-1, 3),
        np.asarray(yaws, np.float64).reshape(-1),
        names,
    )


def plan_summary_markdown(plan: Mapping[str, Any]) -> str:
    """The plan in words (Markdown): status, target, one table row per move, the grasp.

    From a plan with the gripper's records it also gives the interference rule, each move's
    "why" (``in_the_way.reason``), the objects left within Dt and the gripper's jaw axis; an
    older plan without those keys gets none of these lines.
    """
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
    interference = plan.get("interference") or {}
    if interference.get("mode"):
        mode = str(interference["mode"])
        dt = interference.get("dt_m")
        lines.append(
            f"Interference rule: **{mode}**" + (f" (Dt {_fmt(dt)} m)" if dt is not None else "")
        )
    interfering = [name(o["id"]) for o in plan.get("objects", []) if o.get("interference")]
    if interfering:
        lines.append(f"Interference objects: {', '.join(interfering)}")
    moves = plan.get("moves", [])
    lines += ["", f"## Moves ({len(moves)})", ""]
    if moves:
        # The "why" column only for plans that say why each object moves (older ones don't).
        has_why = any(isinstance(m.get("in_the_way"), Mapping) for m in moves)
        lines += [
            "| step | object | from (m, table) | to (m, table) | yaw (deg) | field | clearance (m) "
            "| grasp width (m) |" + (" why |" if has_why else ""),
            "|---|---|---|---|---|---|---|---|" + ("---|" if has_why else ""),
        ]
        for m in moves:
            pick, place = m.get("pick", {}), m.get("place", {})
            yaw = place.get("yaw_rad")
            row = (
                f"| {m.get('step', '?')} | {name(m.get('object_id'))} "
                f"| {xy(pick.get('center_table_m'))} | {xy(place.get('center_table_m'))} "
                f"| {math.degrees(yaw) if yaw is not None else float('nan'):.1f} "
                f"| {_fmt(m.get('field_value'))} | {_fmt(m.get('clearance_m'))} "
                f"| {_fmt(pick.get('grasp_width_m'))} |"
            )
            if has_why:
                why = m.get("in_the_way") or {}
                row += f" {_cell(why.get('reason', '–'))} |"
            lines.append(row)
    left = interference.get("left_within_dt") or []
    if left:
        lines += ["", f"## Left in place within Dt ({len(left)})", ""]
        for o in left:
            lines.append(
                f"- {name(o.get('object_id'))}, {_fmt(o.get('distance_to_target_m'))} m "
                f"from the target: {o.get('why', '?')}"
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
        hand = g.get("gripper")
        if isinstance(hand, Mapping):
            yaw = hand.get("yaw_rad")
            lines.append(
                f"gripper: jaw axis {math.degrees(yaw) if yaw is not None else float('nan'):.1f}"
                f" deg (table), opening {_fmt(hand.get('opening_m'))} m, fingertips at "
                f"z {_fmt(hand.get('z_tip_table_m'))} m"
            )
    timings = plan.get("timings_ms") or {}
    if timings:
        lines += ["", "Timings (ms): " + ", ".join(f"{k} {_fmt(v)}" for k, v in timings.items())]
    return "\n".join(lines) + "\n"


def _cell(text: Any) -> str:
    """``text`` safe in one Markdown table cell: a '|' would split it, a newline end the row."""
    return str(text).replace("|", "\\|").replace("\n", " ")


def _fmt(v: Any) -> str:
    if v is None:
        return "–"
    try:
        return f"{float(v):.4g}"
    except (TypeError, ValueError):
        return str(v)


def log_plan(rec: rr.RecordingStream, plan: Mapping[str, Any]) -> dict[str, int]:
    """Log an ``ecgrasp.plan/1`` dict at the current time.

    Entities: :data:`ent.PLAN_MOVES`, :data:`PLACED_FOOTPRINTS`, :data:`PLACED_BOXES`,
    :data:`ent.PLAN_PICK_FINGERS` (each move's hand at its pick pose), :data:`ent.PLAN_GRASP`,
    :data:`GRASP_JAWS`, :data:`ent.PLAN_GRASP_FINGERS` (the target grasp's hand) and
    :data:`ent.PLAN_SUMMARY`. A path with nothing to draw gets a flat ``Clear``.

    Returns
    -------
    dict
        ``{"moves": n_arrows, "grasp": 0 or 1, "pick_fingers": n_boxes,
        "grasp_fingers": n_boxes}`` (3 boxes per grasp record: finger 1, finger 2, palm).
    """
    import rerun as rr

    objects = {int(o["id"]): o for o in plan.get("objects", []) if "id" in o}
    moves = list(plan.get("moves", []))
    origins, vectors, colors, labels = [], [], [], []
    strips, strip_colors = [], []
    box_c, box_h, box_yaw, box_col = [], [], [], []
    hand_c, hand_h, hand_yaw, hand_col, hand_lab = [], [], [], [], []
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
        c, h, y, names = finger_boxes_3d(m.get("pick", {}).get("grasp"))
        hand_c.append(c)
        hand_h.append(h)
        hand_yaw.append(y)
        hand_col += [col] * len(names)
        hand_lab += [f"pick {m.get('step', '?')}: {n}" for n in names]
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

    if hand_lab:
        boxes = (np.concatenate(hand_c), np.concatenate(hand_h), np.concatenate(hand_yaw))
        rec.log(ent.PLAN_PICK_FINGERS, _hand_boxes(rr, *boxes, colors=hand_col, labels=hand_lab))
    else:
        rec.log(ent.PLAN_PICK_FINGERS, rr.Clear(recursive=False))

    grasp = plan.get("grasp") or {}
    n_grasp = n_grasp_boxes = 0
    center = _vec(grasp.get("center_table_m"), 3)
    if grasp and np.isfinite(center).all():
        oid = int(grasp.get("object_id", 0))
        obj = objects.get(oid, {})
        width = float(grasp.get("grasp_width_m") or 0.0)
        yaw = float(grasp.get("yaw_rad") or 0.0)
        hand = grasp.get("gripper")
        hand = hand if isinstance(hand, Mapping) else {}
        hand_yaw_rad = _finite(hand.get("yaw_rad"))
        opening = _finite(hand.get("opening_m"))
        if hand_yaw_rad is not None and opening is not None:
            # The gripper's own jaw axis u = (cos θ, sin θ), open to ``opening_m``, at the
            # fingertips' height (where they close on the object).
            u = np.array([math.cos(hand_yaw_rad), math.sin(hand_yaw_rad), 0.0])
            d = u * 0.5 * opening
            z_tip = _finite(hand.get("z_tip_table_m"))
            jaw_center = center if z_tip is None else np.array([center[0], center[1], z_tip])
        else:
            # No gripper record (an older plan): the jaws close across the footprint's width,
            # perpendicular to the major axis.
            d = np.array([-math.sin(yaw), math.cos(yaw), 0.0]) * 0.5 * width
            jaw_center = center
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
            rr.LineStrips3D([[jaw_center - d, jaw_center + d]], colors=[GRASP_COLOR], radii=0.003),
        )
        n_grasp = 1
        c, h, y, names = finger_boxes_3d(hand)
        if names:
            rec.log(
                ent.PLAN_GRASP_FINGERS,
                _hand_boxes(
                    rr,
                    c,
                    h,
                    y,
                    colors=[GRASP_COLOR] * len(names),
                    labels=[f"grasp: {n}" for n in names],
                ),
            )
            n_grasp_boxes = len(names)
        else:
            rec.log(ent.PLAN_GRASP_FINGERS, rr.Clear(recursive=False))
    else:
        # A flat clear on each entity the grasp logs (rerun 0.47 deprecates recursive clears).
        for path in (ent.PLAN_GRASP, GRASP_JAWS, ent.PLAN_GRASP_FINGERS):
            rec.log(path, rr.Clear(recursive=False))
    rec.log(
        ent.PLAN_SUMMARY, rr.TextDocument(plan_summary_markdown(plan), media_type="text/markdown")
    )
    return {
        "moves": len(origins),
        "grasp": n_grasp,
        "pick_fingers": len(hand_lab),
        "grasp_fingers": n_grasp_boxes,
    }


def _finite(v: Any) -> float | None:
    """``v`` as a float, or None when it is missing or not finite."""
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def _hand_boxes(
    rr: Any,
    centers: np.ndarray,
    half_sizes: np.ndarray,
    yaws: np.ndarray,
    *,
    colors: list,
    labels: list[str],
) -> Any:
    """Wireframe ``Boxes3D`` of a hand's prisms (see :func:`finger_boxes_3d`), table frame."""
    return rr.Boxes3D(
        centers=centers,
        half_sizes=half_sizes,
        quaternions=yaw_quaternion_xyzw(yaws),
        colors=colors,
        labels=labels,
        fill_mode="majorwireframe",
    )
