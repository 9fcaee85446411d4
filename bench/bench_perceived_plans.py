"""Plans from perception on rendered scenes: are they valid on the true scene?

Each scene (a random table of 8 objects, gaps 1-3 cm, as ``bench_perception.py`` draws them)
is rendered by the Kinect's ``sd`` stream or the RealSense D435-style ``d435`` one
(docs/simulate.md), segmented and fitted with the defaults (with the colour image; no
detector: detections only name objects, ``bench_naming.py``), and planned with the default
planner (gripper-aware interference) for the true target, which is the fitted object nearest
its true centre (within 5 cm; else the scene counts as "target not found"). The workspace is
the scene's manipulator workspace (the one the planner gets on the true boxes too).

Scenes whose target is hidden (under 200 pixels with a reading) are left out. A plan is
*valid* when its status is ok or no_interference, every moved object's true
footprint, moved as the plan moves its estimate, lands inside the workspace clear of every
other true footprint (``grasp_check.perceived_placements_clear``), and no finger box of any
pick, set-down or of the target's grasp meets a true object, the one it grasps included (a
gripper opened for a narrower object than the true one; ``grasp_check.grasp_collisions``). Beside
it, the same scene planned on the true boxes (``objects_table_from_scene``), checked the same
way: the plans perception could at best give. The figure of merit is the share of the
scenes the true boxes plan validly that perception plans validly too (tight clutter leaves
many targets without room for the gripper, on the true boxes as well). Each row also says
whether ``place LOG`` would warn that the target is hidden in part (``stages/hidden_target.py``):
how many of the invalid and of the valid plans carry that warning.

Usage: .venv/bin/python bench/bench_perceived_plans.py [--resolution sd|d435]
[--standoff kinect|near] [--first-seed 150] [--scenes 40]
Writes bench/results/perceived_plans_<resolution>_<standoff>_seeds<N>.json.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ecgrasp.place.objects_table import objects_table_from_scene  # noqa: E402
from ecgrasp.place.params import PlannerParams  # noqa: E402
from ecgrasp.place.planner import plan_placements  # noqa: E402
from ecgrasp.segment.segmenter import segment_frame  # noqa: E402
from ecgrasp.simulate import random_layout  # noqa: E402
from ecgrasp.simulate.grasp_check import (  # noqa: E402
    grasp_collisions,
    perceived_placements_clear,
    placements_clear,
)
from ecgrasp.simulate.render import render_frame, stream_intrinsics  # noqa: E402
from ecgrasp.stages.fit import fit_frame  # noqa: E402
from ecgrasp.stages.hidden_target import hidden_target  # noqa: E402
from ecgrasp.stages.place import plan_record  # noqa: E402
from ecgrasp.stages.segment import result_to_frame  # noqa: E402

MATCH_M = 0.05
#: a target seen with fewer pixels (with a depth reading) is hidden: the scene is left out
MIN_TARGET_PX = 200


def _verdict(scene, plan, *, perceived: bool) -> tuple[bool, str]:
    """(valid, why not) of one plan on the true scene."""
    if plan["status"] not in ("ok", "no_interference"):
        return False, plan["status"]
    try:
        if grasp_collisions(scene, plan):
            return False, "finger meets a true object"
    except ValueError as err:
        return False, str(err)
    clear = perceived_placements_clear if perceived else placements_clear
    if not clear(scene, plan):
        return False, "a placement overlaps a true object or leaves the workspace"
    return True, ""


def perceived_plan(scene, frame, seed: int) -> dict:
    """The plan made from the rendered frame, or a dict with ``status`` saying why none."""
    res = segment_frame(
        frame.depth_m,
        frame.intrinsics,
        T_base_from_camera=frame.T_base_from_camera,
        rng=seed,
        rgb=frame.color_rgb,
    )
    if res.status != "ok":
        return {"status": "perception failed"}
    seg = result_to_frame(
        res,
        index=0,
        log_time_ns=0,
        intrinsics=frame.intrinsics.to_dict(),
        camera_frame_id="camera",
        source_log="rendered",
        n_detections=None,
        depth_m=frame.depth_m,
    )
    objs = fit_frame(seg)
    table = objs.tables["objects"]
    true_xy = np.asarray(scene.target.center_xy_table_m)
    centres = np.asarray(table["center_table_m"], dtype=np.float64).reshape(-1, 3)[:, :2]
    if not len(centres):
        return {"status": "target not found"}
    d = np.hypot(*(centres - true_xy).T)
    if d.min() > MATCH_M:
        return {"status": "target not found"}
    target = int(np.asarray(table["id"])[int(np.argmin(d))])
    plan = plan_record(
        objs,
        path=Path("rendered"),
        default_log="rendered",
        target=f"id:{target}",
        params=PlannerParams(),
        workspace_table_m=scene.workspace_table_m,
        rng=0,
    ).plan
    # what `place LOG` adds: the warning for a target hidden in part
    round_ids = {int(k) for k, r in zip(table["id"], table["round"], strict=True) if r}
    share, warning = hidden_target(plan, res.labels, frame.depth_m, round_ids=round_ids)
    plan["target_hidden_outline_share"] = share
    plan["target_hidden_warned"] = warning is not None
    return plan


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resolution", choices=("sd", "d435"), default="d435")
    ap.add_argument("--standoff", choices=("kinect", "near"), default="near")
    ap.add_argument("--first-seed", type=int, default=150)
    ap.add_argument("--scenes", type=int, default=40)
    args = ap.parse_args()
    rows, hidden = [], []
    t0 = time.perf_counter()
    for seed in range(args.first_seed, args.first_seed + args.scenes):
        scene = random_layout(
            8,
            rng=seed,
            gap_range_m=(0.01, 0.03),
            camera_intrinsics=stream_intrinsics(args.resolution),
            camera_standoff=args.standoff,
        )
        frame = render_frame(scene, rng=seed, resolution=args.resolution)
        seen = np.isfinite(frame.depth_m) & (frame.instance_mask == scene.target_id)
        if seen.sum() < MIN_TARGET_PX:
            print(f"scene {seed}: the target is hidden ({int(seen.sum())} px seen): left out")
            hidden.append(seed)
            continue
        plan = perceived_plan(scene, frame, seed)
        ok, why = (
            (False, plan["status"])
            if "moves" not in plan
            else _verdict(scene, plan, perceived=True)
        )
        truth = plan_placements(
            objects_table_from_scene(scene),
            target=f"id:{scene.target_id}",
            workspace_table_m=scene.workspace_table_m,
            params=PlannerParams(),
        )
        ok_t, why_t = _verdict(scene, truth, perceived=False)
        rows.append(
            {
                "scene": seed,
                "valid": ok,
                "why_not": why,
                "status": plan["status"],
                "reason": plan.get("reason"),
                "moves": len(plan.get("moves", [])),
                "target_hidden_warned": bool(plan.get("target_hidden_warned", False)),
                "true_boxes_valid": ok_t,
                "true_boxes_why_not": why_t,
                "true_boxes_moves": len(truth["moves"]),
            }
        )
        print(
            f"scene {seed}: perceived {'valid' if ok else 'INVALID (' + why + ')'}, "
            f"{rows[-1]['moves']} moves; true boxes {'valid' if ok_t else why_t}, "
            f"{rows[-1]['true_boxes_moves']} moves",
            flush=True,
        )
    n = len(rows)
    valid = sum(r["valid"] for r in rows)
    valid_t = sum(r["true_boxes_valid"] for r in rows)
    both = [r for r in rows if r["valid"] and r["true_boxes_valid"]]
    same_moves = sum(r["moves"] == r["true_boxes_moves"] for r in both)
    # where the true boxes give a valid plan, perception should too; where they do not (no
    # room for the gripper), a valid plan from perception would be luck
    solvable = [r for r in rows if r["true_boxes_valid"]]
    out = {
        "resolution": args.resolution,
        "standoff": args.standoff,
        "first_seed": args.first_seed,
        "scenes": n,
        "targets_hidden_left_out": hidden,
        "valid": valid,
        "valid_rate": round(valid / max(n, 1), 4),
        "true_boxes_valid": valid_t,
        "true_boxes_valid_rate": round(valid_t / max(n, 1), 4),
        "valid_where_true_boxes_valid": len(both),
        "valid_rate_where_true_boxes_valid": round(len(both) / max(len(solvable), 1), 4),
        "both_valid_same_move_count": same_moves,
        "valid_where_true_boxes_not": sum(r["valid"] and not r["true_boxes_valid"] for r in rows),
        "why_not": {
            w: sum(r["why_not"] == w for r in rows) for w in sorted({r["why_not"] for r in rows})
        },
        # the plans that `place LOG` warns of (the target hidden in part): among the invalid
        # and among the valid ones where the true boxes plan validly
        "hidden_warned_invalid": sum(r["target_hidden_warned"] for r in solvable if not r["valid"]),
        "hidden_warned_valid": sum(r["target_hidden_warned"] for r in both),
        "target": {"valid_rate_where_true_boxes_valid": 0.95},
        "seconds": round(time.perf_counter() - t0, 1),
        "rows": rows,
    }
    print(
        f"\n{n} scenes ({args.resolution}, stand-off {args.standoff}, seeds {args.first_seed}-"
        f"{args.first_seed + args.scenes - 1}, {len(hidden)} with the target hidden left out): "
        f"valid plans from perception {valid}, on the true boxes {valid_t}; where the true "
        f"boxes plan validly, perception does in {len(both)} of {len(solvable)} "
        f"({100 * out['valid_rate_where_true_boxes_valid']:.1f} %, target >= 95 %), "
        f"{same_moves} of them with as many moves"
    )
    print(f"why not: {out['why_not']}")
    print(
        f"warned of a target hidden in part: {out['hidden_warned_invalid']} of the "
        f"{len(solvable) - len(both)} invalid, {out['hidden_warned_valid']} of the {len(both)} "
        "valid (where the true boxes plan validly)"
    )
    name = f"perceived_plans_{args.resolution}_{args.standoff}_seeds{args.first_seed}.json"
    path = ROOT / "bench" / "results" / name
    path.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {path.relative_to(ROOT)}")
    return 0 if math.isfinite(out["valid_rate"]) else 1


if __name__ == "__main__":
    sys.exit(main())
