"""The interference mode ``gripper``: only the objects in the way of the gripper's fingers on
their way down to a grasp of the target; the sequence of clear picks with the fewest moves, then
the least displacement, then the best clearance (:mod:`ecgrasp.place.sequence`); placements kept
out of the hand's way to every later pick and to the target."""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ecgrasp.field.ellipse import Ellipse
from ecgrasp.place.gripper import (
    Grasp,
    GripperParams,
    grasp_yaws,
    in_the_way,
    sweep_gaps_m,
    sweeps_gaps_m,
    ways_from_gaps,
)
from ecgrasp.place.moves import Outcome, Run
from ecgrasp.place.opening import opened_wide
from ecgrasp.place.params import PlannerParams
from ecgrasp.place.scene import SceneState, object_name
from ecgrasp.place.sequence import Candidate, search_sequences

#: Shortest sequences whose placements are computed, to pick the least displacement among them.
_SEQUENCE_CANDIDATES = 3


def _hand_keep_out(grasp: Grasp, height_m: float) -> list[Ellipse]:
    """Where an object ``height_m`` tall may not be set down, for the hand's way to ``grasp``:
    the circumscribed ellipse (semi-axes √2 × the half-sizes, the smallest through the corners
    with the rectangle's axes) of each prism whose bottom is below that height (an object lower
    than the fingertips is in nobody's way; one lower than the palm only in the fingers')."""
    centres, halves, bottoms = grasp.prisms()
    return [
        Ellipse(
            (float(c[0]), float(c[1])), (np.sqrt(2.0) * h[0], np.sqrt(2.0) * h[1]), grasp.yaw_rad
        )
        for c, h, z in zip(centres, halves, bottoms, strict=True)
        if height_m > z
    ]


def plan_gripper(run: Run) -> Outcome:
    """Move only what is in the gripper's way: the shortest sequence of clear picks that frees
    a grasp of the target (fewest moves, then least displacement, then best clearance)."""
    scene, params, t_row = run.scene, run.params, run.t_row
    gp = params.gripper
    n = len(scene.ids)
    t0 = time.perf_counter()
    grasps, narrowest, ways, room = _grasps_and_ways(scene, t_row, gp, params.clearance_m)
    blockers = {r: [frozenset(b for b, _ in w) for w in ways[r]] for r in ways}
    xy = scene.xy()
    dist = np.hypot(*(xy - xy[t_row]).T)
    prio = {r: float(dist[r]) for r in range(n)}
    search_rec: dict[str, Any] = {
        "target_grasps_tried": len(grasp_yaws(0.0, gp.yaw_step_deg)),
        "target_grasps_fit": len(grasps[t_row]),
    }
    if not grasps[t_row]:
        run.timings["sequence"] = (time.perf_counter() - t0) * 1e3
        reason = (
            f"the target, {object_name(scene, t_row)}, is {narrowest[t_row]:.3f} m across at its "
            f"narrowest, more than the gripper's {gp.max_opening_m:.3f} m opening less "
            f"2 x {gp.opening_margin_m:.4f} m margin{_too_wide_by(narrowest[t_row], gp)}"
        )
        return Outcome("infeasible", reason, run, None, search=search_rec)
    res = search_sequences(
        blockers[t_row], {r: blockers[r] for r in blockers if r != t_row}, priority=prio
    )
    run.timings["sequence"] = (time.perf_counter() - t0) * 1e3
    search_rec.update(
        search="exact" if res.exact else "beam",
        relevant_ids=[int(scene.ids[r]) for r in res.relevant],
        states=res.states,
    )
    within = [r for r in range(n) if r != t_row and dist[r] < params.dt_m]
    if not res.candidates:
        reason = _no_sequence_reason(scene, t_row, grasps, ways, narrowest, gp)
        return Outcome("infeasible", reason, run, None, search=search_rec)
    first = res.candidates[0]
    if not first.order:
        kt = max(first.target_grasps, key=lambda k: float(room[t_row][k].min()))
        left = {r: "not in the gripper's way" for r in within}
        search_rec["sequences_tried"] = 0
        tg = _opened_wide(grasps[t_row][kt], scene, params)
        return Outcome("no_interference", None, run, tg, left, search_rec)
    best, first_reason, tried = _best_sequence(
        run, res.candidates[:_SEQUENCE_CANDIDATES], grasps, blockers, ways, room
    )
    search_rec["sequences_tried"] = tried
    run.timings["sequence"] = (time.perf_counter() - t0) * 1e3
    if best is None:
        return Outcome("infeasible", first_reason, run, None, search=search_rec)
    _, kept, tg = best
    moved = {m["object_id"] for m in kept.moves}
    left = {r: "not in the gripper's way" for r in within if int(scene.ids[r]) not in moved}
    return Outcome("ok", None, kept, _opened_wide(tg, kept.scene, params), left, search_rec)


def _opened_wide(grasp: Grasp, scene: SceneState, params: PlannerParams) -> Grasp:
    """The target's grasp as the plan records it: chosen at the least opening, then opened as
    wide as the scene after the moves allows (:func:`opened_wide`)."""
    return opened_wide(
        grasp,
        scene.boxes(),
        clearance_m=params.clearance_m,
        max_opening_m=params.gripper.max_opening_m,
    )


def _too_wide_by(width_m: float, gp: GripperParams) -> str:
    """The reason's last words: by how much ``width_m`` is over the widest object a grasp takes
    (to the tenth of a millimetre: at three decimals in metres an object 0.3 mm over reads as
    wide as the limit)."""
    return f" ({gp.widest_object_m:.4f} m), by {1e3 * (width_m - gp.widest_object_m):.1f} mm"


def _grasps_and_ways(
    scene: SceneState, t_row: int, gp: GripperParams, clr: float
) -> tuple[
    dict[int, list[Grasp]],
    dict[int, float],
    dict[int, list[list[tuple[int, str]]]],
    dict[int, np.ndarray],
]:
    """The grasps of the target and what is in their way, then of what is in the way of those,
    and so on: only the objects that can matter (most of a table never does). For each such
    row: its grasps, its narrowest width, what each grasp's sweep meets (``ways``) and the
    (G, N) sweep gaps of each grasp to each box as the scene stands (``room``)."""
    boxes = scene.boxes()
    grasps: dict[int, list[Grasp]] = {}
    narrowest: dict[int, float] = {}
    ways: dict[int, list[list[tuple[int, str]]]] = {}
    room: dict[int, np.ndarray] = {}  # (G, N) sweep gaps of each grasp to each box, as it stands
    todo = [t_row]
    while todo:
        r = todo.pop()
        if r in ways:
            continue
        grasps[r], narrowest[r] = scene.grasps(r, gp)
        room[r], which = sweeps_gaps_m(grasps[r], boxes)
        ways[r] = ways_from_gaps(room[r], which, clearance_m=clr)
        todo.extend(b for w in ways[r] for b, _ in w if b not in ways)
    return grasps, narrowest, ways, room


def _best_sequence(
    run: Run,
    candidates: Sequence[Candidate],
    grasps: Mapping[int, list[Grasp]],
    blockers: Mapping[int, list[frozenset[int]]],
    ways: Mapping[int, list[list[tuple[int, str]]]],
    room: Mapping[int, np.ndarray],
) -> tuple[tuple[tuple[float, float], Run, Grasp] | None, str | None, int]:
    """Carry out each candidate sequence on a fork of ``run`` and keep the one with the least
    displacement, then the widest final gap of the target's grasp: ((key, its run, the target's
    grasp) or None, the first failure's reason, how many were tried)."""
    best: tuple[tuple[float, float], Run, Grasp] | None = None
    first_reason = None
    tried = 0
    for cand in candidates:
        tried += 1
        attempt = run.fork()
        got = _try_sequence(attempt, cand.order, cand.target_grasps, grasps, blockers, ways, room)
        if isinstance(got, str):
            first_reason = first_reason or got
            continue
        tg, displacement = got
        final_gap = float(sweep_gaps_m(tg, attempt.scene.boxes())[0].min())
        key = (round(displacement, 9), -final_gap)
        if best is None or key < best[0]:
            best = (key, attempt, tg)
    return best, first_reason, tried


def _try_sequence(
    run: Run,
    order: tuple[int, ...],
    target_options: tuple[int, ...],
    grasps: Mapping[int, list[Grasp]],
    blockers: Mapping[int, list[frozenset[int]]],
    ways: Mapping[int, list[list[tuple[int, str]]]],
    room: Mapping[int, np.ndarray],
) -> tuple[Grasp, float] | str:
    """Carry out one sequence on ``run``: (the target's grasp, total displacement in metres),
    or the reason it fails. ``room[r]`` is the (G, N) sweep gaps of row r's grasps in the
    initial scene (the scene of ``run``)."""
    scene, params, t_row = run.scene, run.params, run.t_row
    clr = params.clearance_m
    kt, picks = _sequence_grasps(len(scene.ids), t_row, order, target_options, blockers, room)
    tg = grasps[t_row][kt]
    why = _why_in_the_way(scene, t_row, order, kt, picks, ways)
    displacement = 0.0
    for i, r in enumerate(order):
        g = grasps[r][picks[r]]
        blocked = in_the_way(g, scene.boxes(), clearance_m=clr)
        if blocked:
            return (
                f"{object_name(scene, blocked[0][0])} is in the gripper's way to "
                f"{object_name(scene, r)} after the earlier moves"
            )
        keep, names = _hand_ways_after(
            scene,
            float(scene.sizes_m[r, 2]),
            tg,
            [(s, grasps[s][picks[s]]) for s in order[i + 1 :]],
        )
        before = scene.centers_table_m[r, :2].copy()
        reason = run.move(
            r,
            dt_m=0.0,
            grasp=g,
            in_the_way=why.get(r, {"rule": "gripper", "reason": "in the way"}),
            keep_out=keep,
            keep_out_names=names,
            open_wide=True,
        )
        if reason is not None:
            return reason
        displacement += float(np.hypot(*(scene.centers_table_m[r, :2] - before)))
    blocked = in_the_way(tg, scene.boxes(), clearance_m=clr)
    if blocked:
        return (
            f"{object_name(scene, blocked[0][0])} is in the gripper's way to the target after "
            "the moves"
        )
    return tg, displacement


def _most_room(
    room: Mapping[int, np.ndarray], r: int, options: Sequence[int], rows: list[int]
) -> int:
    """The grasp of row ``r`` among ``options`` with the largest gap to the boxes of ``rows``."""
    return max(options, key=lambda j: float(room[r][j, rows].min()) if rows else np.inf)


def _sequence_grasps(
    n: int,
    t_row: int,
    order: tuple[int, ...],
    target_options: tuple[int, ...],
    blockers: Mapping[int, list[frozenset[int]]],
    room: Mapping[int, np.ndarray],
) -> tuple[int, dict[int, int]]:
    """The grasps a sequence uses: the target's (index), among those the sequence frees the one
    with the most room to what stays; each pick's (row -> index), among those clear once the
    earlier moves are made the one with the most room to what is still there."""
    moved_set = set(order)
    stay = [r for r in range(n) if r not in moved_set]
    kt = _most_room(room, t_row, target_options, stay)
    picks: dict[int, int] = {}
    for i, r in enumerate(order):
        done = set(order[:i])
        ok = [j for j, need in enumerate(blockers[r]) if need <= done]
        rest = [q for q in range(n) if q not in done]
        picks[r] = _most_room(room, r, ok, rest)
    return kt, picks


def _why_in_the_way(
    scene: SceneState,
    t_row: int,
    order: tuple[int, ...],
    kt: int,
    picks: Mapping[int, int],
    ways: Mapping[int, list[list[tuple[int, str]]]],
) -> dict[int, dict[str, Any]]:
    """Why each moved row was in the way: of the target's grasp ``kt``, else of the first later
    pick it blocks (the moves' ``in_the_way`` records)."""
    why: dict[int, dict[str, Any]] = {}
    for i, r in enumerate(order):
        hit = dict(ways[t_row][kt]).get(r)
        if hit is not None:
            why[r] = {
                "rule": "gripper",
                "of_object_id": int(scene.ids[t_row]),
                "prism": hit,
                "reason": f"its box meets the gripper's {hit} on the way down to the target",
            }
            continue
        for s in order[i + 1 :]:
            hit = dict(ways[s][picks[s]]).get(r)
            if hit is not None:
                why[r] = {
                    "rule": "gripper",
                    "of_object_id": int(scene.ids[s]),
                    "prism": hit,
                    "reason": f"its box meets the gripper's {hit} on the way down to "
                    f"{object_name(scene, s)}, which is in the way",
                }
                break
    return why


def _hand_ways_after(
    scene: SceneState, height_m: float, target_grasp: Grasp, later: list[tuple[int, Grasp]]
) -> tuple[list[Ellipse], list[str]]:
    """Where an object ``height_m`` tall may not be set down (:func:`_hand_keep_out`) for the
    hand's way to the target's grasp and to each ``(row, grasp)`` picked after it, and what
    each region is (for a failed check's reason)."""
    keep: list[Ellipse] = []
    names: list[str] = []
    for q, whose in [
        (target_grasp, "the target"),
        *((g, object_name(scene, s)) for s, g in later),
    ]:
        ells = _hand_keep_out(q, height_m)
        keep += ells
        names += [f"the gripper's way to {whose}"] * len(ells)
    return keep, names


def _no_sequence_reason(
    scene: SceneState,
    t_row: int,
    grasps: Mapping[int, list[Grasp]],
    ways: Mapping[int, list[list[tuple[int, str]]]],
    narrowest: Mapping[int, float],
    gp: GripperParams,
) -> str:
    """Why no sequence frees the target: the object that cannot be grasped and stands in the
    way of the most target grasps, else the pick that stays blocked."""
    k_all = len(grasps[t_row])
    counts: dict[int, int] = {}
    for w in ways[t_row]:
        for r in {b for b, _ in w}:
            if not grasps[r]:
                counts[r] = counts.get(r, 0) + 1
    if counts:
        r = max(counts, key=lambda q: (counts[q], -q))
        return (
            f"{object_name(scene, r)} is in the gripper's way to the target at {counts[r]} of its "
            f"{k_all} grasps and cannot itself be grasped: it is {narrowest[r]:.3f} m across at "
            f"its narrowest, more than the gripper's {gp.max_opening_m:.3f} m opening less the "
            f"margins{_too_wide_by(narrowest[r], gp)}"
        )
    # a blocker of the target's least blocked grasp that no grasp of its own leaves clear of
    # what must stay (the target, objects that cannot be grasped)
    movable = {r for r in grasps if r != t_row and grasps[r]}
    least = min(ways[t_row], key=len)
    for b, _ in least:
        stuck = [
            next(q for q, _ in w if q not in movable or q == b) for w in ways[b] if
            any(q not in movable for q, _ in w)
        ]  # fmt: skip
        if len(stuck) == len(ways[b]):
            culprits = sorted(set(stuck), key=stuck.count, reverse=True)
            what = " or ".join(
                "the target" if q == t_row else object_name(scene, q) for q in culprits[:2]
            )
            return (
                f"{object_name(scene, b)} is in the gripper's way to the target and cannot be "
                f"picked clear: at each of its {len(ways[b])} grasps the gripper would meet {what}"
            )
    return (
        f"no order of moves frees any of the target's {k_all} grasps: the objects in their way "
        "are hemmed in by objects that cannot be grasped or by each other"
    )
