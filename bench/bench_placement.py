"""Placement methods side by side on seeded random cluttered scenes, and field computation time.

1. Plans: ours (``ellipse``) and the baselines ``rect-apf`` (Zhao et al.), ``rsc`` (Stilman et
   al.) and ``circle`` on N seeded random tables from the simulator's scene generator
   (``ecgrasp.simulate.random_layout``, ground-truth footprints, no rendering), all with the same
   constraints checker. Each plan is validated against the *true* footprints (rectangles and
   circles, not the ellipses): no placed footprint overlaps another, each lies inside the
   workspace, and at the end no object is within Dt of the target. The gripper limit is lifted
   (0.2 m) so that only placement is compared.
2. Speed of ours: 10 objects on a 1 m × 1 m workspace at 2 mm, field + placement per stage.
3. Field computation: our closed-form resultant on the grid vs a rasterised inclined-rectangle
   field (rectangles rasterised cell by cell, then a Euclidean distance transform per object)
   at 1, 2 and 5 mm.

Usage: .venv/bin/python bench/bench_placement.py [--scenes 200] [--quick]
Writes bench/results/placement.json. Timings are medians on a shared machine.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from ecgrasp.field.potential import Grid, build_fields, resultant_on_grid  # noqa: E402
from ecgrasp.place.gripper import GripperParams  # noqa: E402
from ecgrasp.place.objects_table import objects_table_from_scene  # noqa: E402
from ecgrasp.place.planner import PlannerParams, plan_placements, scene_from_table  # noqa: E402
from ecgrasp.simulate import footprint_distance, footprint_inside, random_layout  # noqa: E402

METHODS = ("ellipse", "rect-apf", "rsc", "circle")
DT = 0.15


def scenes(n: int):
    out = []
    seed = 0
    while len(out) < n:
        k = 5 + seed % 6  # 5..10 objects
        # the generator may not fit them: skip that seed
        with contextlib.suppress(Exception):
            out.append(random_layout(k, rng=seed, random_camera=False))
        seed += 1
    return out


def validate(scene, plan) -> tuple[bool, int]:
    """(complete valid plan?, number of placements colliding with a true footprint or leaving
    the workspace)."""
    objs = {o.id: o for o in scene.objects}
    collisions = 0
    for m in plan["moves"]:
        o = objs[m["object_id"]].moved(
            tuple(m["place"]["center_table_m"][:2]), m["place"]["yaw_rad"]
        )
        bad = not footprint_inside(o.footprint(), scene.workspace_table_m)
        for k, other in objs.items():
            if k != o.id and footprint_distance(o.footprint(), other.footprint()) <= 0:
                bad = True
        collisions += bad
        objs[o.id] = o
    if plan["status"] not in ("ok", "no_interference"):
        return False, collisions
    t = objs[scene.target_id]
    free = all(
        np.hypot(*np.subtract(o.center_xy_table_m, t.center_xy_table_m)) >= DT - 1e-6
        for k, o in objs.items()
        if k != t.id
    )
    return free and collisions == 0, collisions


def run_methods(scs, resolution):
    rows = {}
    for method in METHODS:
        valid = coll = n_moves = 0
        disp, t_scene, t_stage = [], [], []
        statuses: dict[str, int] = {}
        for i, sc in enumerate(scs):
            tab = objects_table_from_scene(sc)
            t0 = time.perf_counter()
            plan = plan_placements(
                tab,
                target=f"id:{sc.target_id}",
                workspace_table_m=sc.workspace_table_m,
                params=PlannerParams(
                    method=method,
                    resolution_m=resolution,
                    interference="dt",
                    gripper=GripperParams(max_opening_m=0.2),
                ),
                rng=i,
            )
            t_scene.append((time.perf_counter() - t0) * 1e3)
            t_stage += [v for k, v in plan["timings_ms"].items() if k.startswith("stage_")]
            statuses[plan["status"]] = statuses.get(plan["status"], 0) + 1
            ok, c = validate(sc, plan)
            valid += ok
            coll += c
            n_moves += len(plan["moves"])
            disp += [
                float(
                    np.hypot(
                        *np.subtract(
                            m["place"]["center_table_m"][:2], m["pick"]["center_table_m"][:2]
                        )
                    )
                )
                for m in plan["moves"]
            ]
        rows[method] = {
            "scenes": len(scs),
            "valid_plan_share": valid / len(scs),
            "colliding_placements": coll,
            "moves": n_moves,
            "moves_per_scene": n_moves / len(scs),
            "mean_displacement_m": float(np.mean(disp)) if disp else float("nan"),
            "median_plan_ms": statistics.median(t_scene),
            "median_stage_ms": statistics.median(t_stage) if t_stage else float("nan"),
            "statuses": statuses,
        }
    return rows


def speed_10_objects(n_scenes: int, repeats: int):
    """Per-stage time of ours, 10 objects over 1 m × 1 m at 2 mm."""
    ws = (-0.5, -0.5, 0.5, 0.5)
    stage_ms, all_ms, field_ms, cpu_ms = [], [], [], []
    seed = 1000
    used = 0
    while used < n_scenes:
        seed += 1
        try:
            sc = random_layout(10, rng=seed, workspace_table_m=ws, random_camera=False)
        except Exception:
            continue
        tab = objects_table_from_scene(sc)
        params = PlannerParams(
            resolution_m=0.002, interference="dt", gripper=GripperParams(max_opening_m=0.2)
        )
        best = None
        for _ in range(repeats):
            c0 = time.process_time()
            plan = plan_placements(
                tab, target=f"id:{sc.target_id}", workspace_table_m=ws, params=params
            )
            n_st = sum(k.startswith("stage_") for k in plan["timings_ms"])
            if n_st:
                # CPU time of the whole plan per stage: less sensitive to other processes
                cpu_ms.append((time.process_time() - c0) * 1e3 / n_st)
            st = [v for k, v in plan["timings_ms"].items() if k.startswith("stage_")]
            all_ms += st
            best = st if best is None else [min(a, b) for a, b in zip(best, st, strict=True)]
        if not best:
            continue
        used += 1
        stage_ms += best
        # the full resultant field on the 2 mm grid alone (display), for reference
        s = scene_from_table(tab)
        fields = build_fields(
            0, s.ellipses[0], 0.1, list(range(1, 10)), s.ellipses[1:], list(s.heights_m[1:])
        )
        grid = Grid.over(ws, 0.002)
        t = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            resultant_on_grid(fields, grid)
            t.append((time.perf_counter() - t0) * 1e3)
        field_ms.append(min(t))
    return {
        "scenes": n_scenes,
        "stages": len(stage_ms),
        "median_stage_ms": statistics.median(stage_ms),
        "median_stage_ms_all_runs": statistics.median(all_ms),
        "median_cpu_ms_per_stage": statistics.median(cpu_ms),
        "p90_stage_ms": float(np.percentile(stage_ms, 90)),
        "median_full_grid_field_ms": statistics.median(field_ms),
    }


def rasterised_rect_field(scene, grid: Grid, kappa_m: float = 0.05) -> np.ndarray:
    """The discrete alternative: rasterise each inclined rectangle, distance-transform it,
    map distance to a repulsive value. (ny, nx) float32."""
    from scipy.ndimage import distance_transform_edt

    X, Y = np.meshgrid(grid.xs, grid.ys)
    out = np.zeros(X.shape, np.float32)
    for o in scene.objects:
        fp = o.footprint()
        c, s = np.cos(fp.yaw_rad), np.sin(fp.yaw_rad)
        dx, dy = X - fp.center_xy_m[0], Y - fp.center_xy_m[1]
        u, v = c * dx + s * dy, -s * dx + c * dy
        inside = (np.abs(u) <= fp.length_m / 2) & (np.abs(v) <= fp.width_m / 2)
        d = distance_transform_edt(~inside) * grid.resolution_m
        out += (o.height_m / 0.1) * kappa_m**2 / (kappa_m**2 + d.astype(np.float32) ** 2)
    return out


def field_timing(repeats: int):
    ws = (-0.5, -0.5, 0.5, 0.5)
    sc = random_layout(10, rng=7, workspace_table_m=ws, random_camera=False)
    s = scene_from_table(objects_table_from_scene(sc))
    fields = build_fields(
        0, s.ellipses[0], 0.1, list(range(1, 10)), s.ellipses[1:], list(s.heights_m[1:])
    )
    rows = {}
    for res in (0.001, 0.002, 0.005):
        grid = Grid.over(ws, res)
        t_ours, t_rast = [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            resultant_on_grid(fields, grid)
            t_ours.append((time.perf_counter() - t0) * 1e3)
            t0 = time.perf_counter()
            rasterised_rect_field(sc, grid)
            t_rast.append((time.perf_counter() - t0) * 1e3)
        rows[f"{res * 1000:g} mm"] = {
            "cells": grid.nx * grid.ny,
            "ours_ms": statistics.median(t_ours),
            "rasterised_rect_ms": statistics.median(t_rast),
            "ratio": statistics.median(t_rast) / statistics.median(t_ours),
        }
    return rows


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=200)
    ap.add_argument("--resolution", type=float, default=0.005)
    ap.add_argument("--quick", action="store_true", help="20 scenes, fewer repeats")
    args = ap.parse_args()
    n = 20 if args.quick else args.scenes
    reps = 3 if args.quick else 7
    scs = scenes(n)
    t0 = time.perf_counter()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"load average at start: {load:.1f} on {os.cpu_count()} CPUs (timings are inflated "
        "when the machine is shared)",
        flush=True,
    )
    methods = run_methods(scs, args.resolution)
    print(
        f"\nplacement on {n} random scenes (5-10 objects, {args.resolution * 1000:g} mm grid, "
        f"Dt {DT} m, clearance 0.01 m; {time.perf_counter() - t0:.0f} s)"
    )
    hdr = (
        f"{'method':10s} {'valid plans':>11s} {'collisions':>10s} {'moves/scene':>11s} "
        f"{'mean disp (m)':>13s} {'plan ms':>8s} {'stage ms':>8s}"
    )
    print(hdr)
    for m, r in methods.items():
        print(
            f"{m:10s} {r['valid_plan_share']:11.1%} {r['colliding_placements']:10d} "
            f"{r['moves_per_scene']:11.2f} {r['mean_displacement_m']:13.4f} "
            f"{r['median_plan_ms']:8.1f} {r['median_stage_ms']:8.1f}"
        )
    ours = methods["ellipse"]
    for m in METHODS[1:]:
        r = methods[m]
        print(
            f"  ours vs {m}: valid plans {ours['valid_plan_share'] - r['valid_plan_share']:+.1%}, "
            f"displacement ratio {ours['mean_displacement_m'] / r['mean_displacement_m']:.2f}"
        )
    speed = speed_10_objects(5 if args.quick else 20, reps)
    print(
        f"\nours, 10 objects, 1 m x 1 m, 2 mm: field + placement per stage median "
        f"{speed['median_stage_ms']:.1f} ms (each stage: best of {reps} runs; median over all "
        f"runs {speed['median_stage_ms_all_runs']:.1f} ms; CPU time per stage "
        f"{speed['median_cpu_ms_per_stage']:.1f} ms; p90 {speed['p90_stage_ms']:.1f}; "
        f"{speed['stages']} stages; budget 10 ms); full-grid resultant alone "
        f"{speed['median_full_grid_field_ms']:.1f} ms"
    )
    ft = field_timing(reps)
    print("\nfield computation, 10 objects over 1 m x 1 m")
    print(f"{'grid':6s} {'cells':>9s} {'ours ms':>9s} {'rasterised rect ms':>19s} {'ratio':>6s}")
    for k, r in ft.items():
        print(
            f"{k:6s} {r['cells']:9d} {r['ours_ms']:9.1f} {r['rasterised_rect_ms']:19.1f} "
            f"{r['ratio']:6.1f}"
        )
    out = ROOT / "bench" / "results" / "placement.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(
        json.dumps(
            {
                "methods": methods,
                "speed_10_objects_2mm": speed,
                "field_timing": ft,
                "scenes": n,
                "resolution_m": args.resolution,
            },
            indent=2,
        )
        + "\n"
    )
    print(f"\nwrote {out.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
