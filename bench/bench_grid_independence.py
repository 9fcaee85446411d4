"""Do placements depend on the search grid? The same scenes planned at 2, 5 and 10 mm.

For each seeded random cluttered scene of the simulator (ground-truth footprints, target apple,
gripper limit lifted to 0.1 m) the plan is made at the three resolutions; every placement at
5 and 10 mm is compared with the 2 mm one (the issue asks for agreement within 3 mm), and the
scenes whose status or move list differs between resolutions are counted and listed.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests" / "place"))

from placement_scenes import cluttered  # noqa: E402

from ecgrasp.place.gripper import GripperParams  # noqa: E402
from ecgrasp.place.planner import PlannerParams, plan_placements  # noqa: E402

RESOLUTIONS = (0.002, 0.005, 0.01)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scenes", type=int, default=40)
    ap.add_argument("--objects", type=int, default=8)
    args = ap.parse_args()
    t0 = time.perf_counter()
    dists, differ = [], []
    for seed in range(args.scenes):
        tab, ws, _ = cluttered(seed, n=args.objects)
        plans = {
            r: plan_placements(
                tab,
                target="apple",
                workspace_table_m=ws,
                params=PlannerParams(
                    resolution_m=r, interference="dt", gripper=GripperParams(max_opening_m=0.1)
                ),
            )
            for r in RESOLUTIONS
        }
        ref = plans[RESOLUTIONS[0]]
        for r in RESOLUTIONS[1:]:
            same = plans[r]["status"] == ref["status"] and [
                m["object_id"] for m in plans[r]["moves"]
            ] == [m["object_id"] for m in ref["moves"]]
            if not same:
                differ.append(
                    {
                        "seed": seed,
                        "resolution_m": r,
                        "status": plans[r]["status"],
                        "status_2mm": ref["status"],
                    }
                )
                continue
            for a, b in zip(plans[r]["moves"], ref["moves"], strict=True):
                d = np.hypot(
                    *np.subtract(a["place"]["center_table_m"][:2], b["place"]["center_table_m"][:2])
                )
                dists.append(float(d))
    d = np.array(dists)
    within = int(np.sum(d < 0.003))
    print(f"{args.scenes} scenes x {args.objects} objects, placements at 5 and 10 mm vs 2 mm")
    print(f"  placements compared        {len(d)}")
    print(f"  within 3 mm                {within} ({within / max(len(d), 1):.1%})")
    print(f"  median / max distance      {np.median(d) * 1000:.3f} / {d.max() * 1000:.3f} mm")
    print(f"  scene-resolution pairs whose status or moves differ: {len(differ)} {differ}")
    print(f"  ({time.perf_counter() - t0:.1f} s)")
    out = ROOT / "bench" / "results" / "grid_independence.json"
    out.write_text(
        json.dumps(
            {
                "scenes": args.scenes,
                "objects": args.objects,
                "compared": len(d),
                "within_3mm": within,
                "median_mm": float(np.median(d) * 1000),
                "max_mm": float(d.max() * 1000),
                "differing": differ,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
