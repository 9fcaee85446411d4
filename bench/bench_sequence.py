"""Grasp-aware interference vs the paper's Dt rule, side by side on the same scenes.

For every scene both ``--interference dt`` (the paper: every object within Dt of the target,
nearest first) and ``--interference gripper`` (ours: the objects in the fingers' way, the
shortest sequence of clear picks) plan with the default gripper (85 mm opening) and the
default placement method. A plan is *valid* when its status is ok or no_interference, every
placed footprint keeps to the true footprints and the workspace, and no finger box of any pick
or of the target's grasp meets a true object (the independent check
:func:`ecgrasp.simulate.grasp_check.grasp_collisions`, which shares no code with the planner).

Scene sets: ``tuned`` = the 200 random tables of ``bench_placement.py`` (seeds from 0; the tests
look at seeds 0-11), ``held-out`` = 200 more from seed 5000 that nothing was tuned on, the
paper's experiments 1-3, and the real frames of ``../shared/realdata`` (9 uois, 10
6dof-graspnet tables: segmented and fitted with the defaults, every object the target; no ground
truth there, so statuses and reasons only).

Reported per mode: valid plans, finger collisions (plans with any), moves per valid plan and
total displacement per valid plan (over the scenes both modes solve), the scenes where Dt is
infeasible only because an object within Dt is too wide to grasp (and how many the gripper
mode plans), and time: the sequence search (``timings_ms.sequence``: grasps, sweeps, search and
the placements of the sequences tried) and the whole plan, medians and maxima, for targets with
at most 6 objects that matter and for all.

Usage: .venv/bin/python bench/bench_sequence.py [--scenes 200] [--quick]
Writes bench/results/sequence.json.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from ecgrasp.place.objects_table import objects_table_from_scene  # noqa: E402
from ecgrasp.place.planner import PlannerParams, plan_placements  # noqa: E402
from ecgrasp.simulate import named_layout, random_layout  # noqa: E402
from ecgrasp.simulate.grasp_check import grasp_collisions, placements_clear  # noqa: E402

MODES = ("dt", "gripper")


def scenes(n: int, first_seed: int):
    """``n`` random tables as bench_placement makes them (5-10 objects, seeds from
    ``first_seed``; a seed whose objects do not fit is skipped)."""
    out = []
    seed = first_seed
    while len(out) < n:
        k = 5 + seed % 6
        with contextlib.suppress(Exception):
            out.append(random_layout(k, rng=seed, random_camera=False))
        seed += 1
    return out


def displacement_m(plan) -> float:
    return float(
        sum(
            np.hypot(
                *np.subtract(m["place"]["center_table_m"][:2], m["pick"]["center_table_m"][:2])
            )
            for m in plan["moves"]
        )
    )


def plan_scene(scene, mode: str):
    t0 = time.perf_counter()
    plan = plan_placements(
        objects_table_from_scene(scene),
        target=f"id:{scene.target_id}",
        workspace_table_m=scene.workspace_table_m,
        params=PlannerParams(interference=mode),
    )
    wall_ms = (time.perf_counter() - t0) * 1e3
    collisions = grasp_collisions(scene, plan) if plan["status"] != "target_not_found" else []
    solved = plan["status"] in ("ok", "no_interference")
    valid = solved and placements_clear(scene, plan) and not collisions
    return {
        "status": plan["status"],
        "reason": plan["reason"],
        "valid": valid,
        "collisions": len(collisions),
        "collision_lines": collisions[:3],
        "moves": len(plan["moves"]),
        "displacement_m": displacement_m(plan),
        "wall_ms": wall_ms,
        "sequence_ms": plan["timings_ms"].get("sequence"),
        "relevant": len(plan["interference"].get("relevant_ids", [])),
        "search": plan["interference"].get("search"),
        "unmovable_neighbour": plan["status"] == "infeasible"
        and "cannot be grasped to clear the target" in (plan["reason"] or ""),
        "target_too_wide": plan["status"] == "infeasible"
        and (plan["reason"] or "").startswith("the target,"),
    }


def summarise(rows: list[dict]) -> dict:
    n = len(rows)
    both = [i for i in range(n) if rows[i]["dt"]["valid"] and rows[i]["gripper"]["valid"]]
    out: dict = {"scenes": n, "both_valid": len(both)}
    for mode in MODES:
        r = [row[mode] for row in rows]
        v = [x for x in r if x["valid"]]
        seq = [x["sequence_ms"] for x in r if x["sequence_ms"] is not None]
        seq6 = [x["sequence_ms"] for x in r if x["sequence_ms"] is not None and x["relevant"] <= 6]
        out[mode] = {
            "valid": len(v),
            "plans_with_finger_collisions": sum(x["collisions"] > 0 for x in r),
            "finger_collision_examples": [ln for x in r for ln in x["collision_lines"]][:5],
            "moves_per_valid_plan": float(np.mean([x["moves"] for x in v])) if v else None,
            "moves_per_plan_both_valid": float(np.mean([r[i]["moves"] for i in both]))
            if both
            else None,
            "displacement_per_plan_both_valid_m": float(
                np.mean([r[i]["displacement_m"] for i in both])
            )
            if both
            else None,
            "statuses": {
                s: sum(x["status"] == s for x in r) for s in sorted({x["status"] for x in r})
            },
            "median_plan_ms": statistics.median(x["wall_ms"] for x in r),
            "max_plan_ms": max(x["wall_ms"] for x in r),
            "median_sequence_ms": statistics.median(seq) if seq else None,
            "max_sequence_ms": max(seq) if seq else None,
            "median_sequence_ms_le6": statistics.median(seq6) if seq6 else None,
            "p95_sequence_ms_le6": float(np.percentile(seq6, 95)) if seq6 else None,
            "max_sequence_ms_le6": max(seq6) if seq6 else None,
            "beam_searches": sum(x["search"] == "beam" for x in r),
        }
    dt_m, gr_m = out["dt"]["moves_per_plan_both_valid"], out["gripper"]["moves_per_plan_both_valid"]
    out["fewer_moves_share"] = (1 - gr_m / dt_m) if dt_m else None
    unmov = [i for i in range(n) if rows[i]["dt"]["unmovable_neighbour"]]
    out["dt_infeasible_unmovable_neighbour"] = len(unmov)
    out["of_those_gripper_valid"] = sum(rows[i]["gripper"]["valid"] for i in unmov)
    # ... and of those whose target the gripper can hold at all (≤ opening less the margins)
    fits = [i for i in unmov if not rows[i]["gripper"]["target_too_wide"]]
    out["of_those_target_fits"] = len(fits)
    out["of_those_target_fits_gripper_valid"] = sum(rows[i]["gripper"]["valid"] for i in fits)
    out["gripper_reasons"] = {}
    for row in rows:
        r = row["gripper"]
        if r["status"] == "infeasible":
            text = r["reason"] or ""
            key = next(
                (
                    name
                    for name, mark in (
                        ("the target is too wide for the gripper", "the target,"),
                        ("an object too wide to grasp is in the way", "cannot itself be grasped"),
                        ("an object in the way cannot be picked clear", "cannot be picked clear"),
                        ("no valid placement", "no valid placement"),
                        ("no order of moves", "no order of moves"),
                    )
                    if mark in text
                ),
                text[:60],
            )
            out["gripper_reasons"][key] = out["gripper_reasons"].get(key, 0) + 1
    return out


def run_set(name: str, scs) -> dict:
    rows = []
    for sc in scs:
        rows.append({mode: plan_scene(sc, mode) for mode in MODES})
    s = summarise(rows)
    print(f"\n{name}: {s['scenes']} scenes, both modes valid on {s['both_valid']}")
    print(f"{'':28s} {'dt (paper)':>12s} {'gripper':>12s}")
    for key, fmt in (
        ("valid", "{:12d}"),
        ("plans_with_finger_collisions", "{:12d}"),
        ("moves_per_valid_plan", "{:12.2f}"),
        ("moves_per_plan_both_valid", "{:12.2f}"),
        ("displacement_per_plan_both_valid_m", "{:12.3f}"),
        ("median_plan_ms", "{:12.1f}"),
        ("max_plan_ms", "{:12.1f}"),
        ("median_sequence_ms_le6", "{:12.1f}"),
        ("p95_sequence_ms_le6", "{:12.1f}"),
        ("max_sequence_ms_le6", "{:12.1f}"),
    ):
        cells = []
        for mode in MODES:
            v = s[mode][key]
            cells.append(f"{'-':>12s}" if v is None else fmt.format(v))
        print(f"{key:28s} {' '.join(cells)}")
    if s["fewer_moves_share"] is not None:
        print(f"gripper: {100 * s['fewer_moves_share']:.0f} % fewer moves per plan (both valid)")
    print(
        f"Dt infeasible only for a too-wide neighbour: {s['dt_infeasible_unmovable_neighbour']}, "
        f"of which the gripper mode plans {s['of_those_gripper_valid']}; of the "
        f"{s['of_those_target_fits']} whose target fits the gripper, "
        f"{s['of_those_target_fits_gripper_valid']}"
    )
    print(f"statuses: dt {s['dt']['statuses']}; gripper {s['gripper']['statuses']}")
    print(f"gripper infeasible: {s['gripper_reasons']}")
    return s


def experiments() -> dict:
    out = {}
    for name in ("experiment1", "experiment2", "experiment3"):
        sc = named_layout(name)
        out[name] = {}
        for mode in MODES:
            r = plan_scene(sc, mode)
            out[name][mode] = {k: r[k] for k in ("status", "moves", "valid", "collisions")}
        print(f"{name}: dt {out[name]['dt']}, gripper {out[name]['gripper']}")
    return out


def real_frames_plans() -> dict | None:
    """Both modes on the real frames of ``../shared/realdata`` (uois, 6dof-graspnet): each
    frame segmented and fitted with the defaults (no detector), every object the target in
    turn. No ground truth here, so only the statuses, moves and reasons are compared; None when
    the real frames are not there."""
    sys.path.insert(0, str(ROOT / "bench"))
    try:
        from bench_seeds import REAL, real_frames
    except ImportError:
        return None
    if not (REAL / "uois").is_dir():
        print("\nreal frames: ../shared/realdata is missing, skipped")
        return None
    from ecgrasp.content_seed import frame_rng
    from ecgrasp.segment.segmenter import segment_frame
    from ecgrasp.stages.fit import fit_frame
    from ecgrasp.stages.place import plan_record
    from ecgrasp.stages.segment import result_to_frame

    out: dict = {m: {"statuses": {}, "moves": 0, "targets": 0} for m in MODES}
    reasons: dict = {m: {} for m in MODES}
    for name, depth, K, rgb in real_frames():
        if name.startswith("pcl-grabber"):
            continue  # its "table" is the floor (docs/perception.md, Known limitations)
        res = segment_frame(depth, K, rng=frame_rng(0, depth), rgb=rgb)
        intr = {"width": K.width, "height": K.height, "fx": K.fx, "fy": K.fy, "cx": K.cx,
                "cy": K.cy}  # fmt: skip
        seg = result_to_frame(
            res, index=0, log_time_ns=0, intrinsics=intr, camera_frame_id="camera",
            source_log=name, n_detections=None, depth_m=depth,
        )  # fmt: skip
        obj = fit_frame(seg)
        ids = [int(i) for i in obj.tables["objects"]["id"]]
        for oid in ids:
            for mode in MODES:
                plan = plan_record(
                    obj, path=Path(name), default_log=name, target=f"id:{oid}",
                    params=PlannerParams(interference=mode),
                ).plan  # fmt: skip
                o = out[mode]
                o["targets"] += 1
                o["statuses"][plan["status"]] = o["statuses"].get(plan["status"], 0) + 1
                o["moves"] += len(plan["moves"])
                if plan["status"] == "infeasible":
                    r = plan["reason"] or ""
                    key = (
                        "target too wide" if r.startswith("the target,") else
                        "a neighbour too wide to grasp" if "cannot" in r else
                        "no valid placement" if r.startswith("no valid placement") else r[:50]
                    )  # fmt: skip
                    reasons[mode][key] = reasons[mode].get(key, 0) + 1
    for mode in MODES:
        out[mode]["infeasible_reasons"] = reasons[mode]
        print(f"real frames, {mode}: {out[mode]}")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", type=int, default=200)
    ap.add_argument("--quick", action="store_true", help="30 scenes per set")
    args = ap.parse_args()
    n = 30 if args.quick else args.scenes
    result = {
        "tuned": run_set("tuned (bench_placement's scenes, seeds from 0)", scenes(n, 0)),
        "held_out": run_set("held-out (seeds from 5000)", scenes(n, 5000)),
        "experiments": experiments(),
        "real_frames": real_frames_plans(),
    }
    out = ROOT / "bench" / "results" / "sequence.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    print(f"\nwrote {out.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
