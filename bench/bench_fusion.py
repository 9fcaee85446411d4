"""Frame fusion vs one frame: fit errors against the simulator's ground truth.

On ``--logs`` (default 20) seeded random scenes (``random_layout(5, rng=seed)``) recorded with
``--frames`` (default 5) noisy frames each, ``run_pipeline(..., detect=False, target="id:1")``
runs twice per log: on frame 0 alone (``frame=0``, the baseline) and on the default fusion of the
first 5 valid frames (per-pixel median depth). Each true object is matched to the fitted object
whose footprint centre is nearest (within ``MATCH_RADIUS_M``, else it counts as missed), and the
errors of that fit are collected:

- centre: distance between the footprint centres in the table plane (mm);
- yaw: angle between the major axes, modulo π (degrees; boxes only: a cylinder or a sphere has
  no major axis);
- length, width, height: absolute differences of the 3-D box sides (mm).

Prints medians (and 90th percentiles) side by side with the ratio fused / single and writes
``bench/results/fusion.json``. Run: ``.venv/bin/python bench/bench_fusion.py``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ecgrasp.config import load_config  # noqa: E402
from ecgrasp.simulate import random_layout, read_ground_truth  # noqa: E402
from ecgrasp.simulate.recorder import record_scene  # noqa: E402
from ecgrasp.stages.pipeline import run_pipeline  # noqa: E402

#: A true object with no fitted centre closer than this is "missed".
MATCH_RADIUS_M = 0.05
METRICS = ("centre_mm", "yaw_deg", "length_mm", "width_mm", "height_mm")


def fit_errors(objects: dict, truth_objects) -> tuple[dict[str, list[float]], int]:
    """Errors of the fitted objects matched (nearest centre) to the true ones; and misses."""
    errs: dict[str, list[float]] = {m: [] for m in METRICS}
    missed = 0
    centers = np.asarray(objects.get("center_table_m", np.zeros((0, 3))), dtype=np.float64)
    if centers.size == 0:
        return errs, len(truth_objects)
    sizes = np.asarray(objects["size_m"], dtype=np.float64)
    yaws = np.asarray(objects["yaw_rad"], dtype=np.float64)
    for o in truth_objects:
        d = np.linalg.norm(centers[:, :2] - np.asarray(o.center_xy_table_m), axis=1)
        k = int(np.argmin(d))
        if d[k] > MATCH_RADIUS_M:
            missed += 1
            continue
        errs["centre_mm"].append(d[k] * 1000)
        if o.shape == "box":
            dy = (yaws[k] - o.yaw_rad) % math.pi
            errs["yaw_deg"].append(math.degrees(min(dy, math.pi - dy)))
        for j, name in enumerate(("length_mm", "width_mm", "height_mm")):
            errs[name].append(abs(sizes[k, j] - o.size_m[j]) * 1000)
    return errs, missed


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", type=int, default=20, help="number of simulated logs (>= 20)")
    ap.add_argument("--frames", type=int, default=5, help="frames per log (>= 5)")
    ap.add_argument("--objects", type=int, default=5, help="objects per scene")
    ap.add_argument("--fuse", type=int, default=5, help="frames fused by the default run")
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "fusion.json")
    args = ap.parse_args()

    cfg = load_config()
    fused_cfg = cfg.with_overrides("pipeline", fuse=args.fuse)
    runs = {"single (frame 0)": {}, f"fused ({args.fuse} frames)": {}}
    all_errs = {k: {m: [] for m in METRICS} for k in runs}
    missed = dict.fromkeys(runs, 0)
    failed = dict.fromkeys(runs, 0)
    n_true = 0
    t_ms = {k: [] for k in runs}
    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bench_fusion_") as tmp:
        for seed in range(args.logs):
            path = Path(tmp) / f"scene_{seed:02d}.mcap"
            record_scene(random_layout(args.objects, rng=seed), path, frames=args.frames, seed=seed)
            truth = read_ground_truth(path, masks=False).scene.objects
            n_true += len(truth)
            for name, kw in zip(
                runs, ({"frame": 0, "config": cfg}, {"config": fused_cfg}), strict=True
            ):
                t0 = time.perf_counter()
                res = run_pipeline(path, detect=False, target="id:1", **kw)
                t_ms[name].append((time.perf_counter() - t0) * 1000)
                rec = res.artifacts["fit-ellipses"].frames[0]
                if rec.meta.get("status") != "ok":
                    failed[name] += 1
                    missed[name] += len(truth)
                    continue
                errs, miss = fit_errors(rec.tables["objects"], truth)
                missed[name] += miss
                for m in METRICS:
                    all_errs[name][m].extend(errs[m])
            print(f"  log {seed + 1}/{args.logs} done", file=sys.stderr, flush=True)

    single, fused = runs
    rows = []
    for m in METRICS:
        a, b = np.asarray(all_errs[single][m]), np.asarray(all_errs[fused][m])
        rows.append(
            {
                "metric": m,
                "n_single": int(a.size),
                "n_fused": int(b.size),
                "median_single": float(np.median(a)) if a.size else None,
                "median_fused": float(np.median(b)) if b.size else None,
                "p90_single": float(np.percentile(a, 90)) if a.size else None,
                "p90_fused": float(np.percentile(b, 90)) if b.size else None,
            }
        )
        r = rows[-1]
        r["ratio_median"] = (
            r["median_fused"] / r["median_single"]
            if r["median_single"] and r["median_fused"] is not None
            else None
        )

    print(
        f"\nfit errors vs ground truth: {args.logs} simulated logs x {args.frames} frames, "
        f"{n_true} true objects (matched by nearest centre within {MATCH_RADIUS_M * 100:.0f} cm)"
    )
    print(
        f"{'metric':<11} {'n':>4} {'median 1 frame':>15} {'median fused':>13} {'fused/1':>8}"
        f" {'p90 1 frame':>12} {'p90 fused':>10}"
    )
    for r in rows:
        ratio = f"{r['ratio_median']:.2f}" if r["ratio_median"] is not None else "-"
        print(
            f"{r['metric']:<11} {r['n_fused']:>4} {r['median_single']:>15.2f} "
            f"{r['median_fused']:>13.2f} {ratio:>8} {r['p90_single']:>12.2f} "
            f"{r['p90_fused']:>10.2f}"
        )
    for name in runs:
        print(
            f"{name}: missed {missed[name]}/{n_true} objects, failed frames {failed[name]}, "
            f"pipeline median {np.median(t_ms[name]):.0f} ms/log"
        )
    result = {
        "topic": "fusion",
        "logs": args.logs,
        "frames_per_log": args.frames,
        "objects_per_log": args.objects,
        "fuse": args.fuse,
        "true_objects": n_true,
        "match_radius_m": MATCH_RADIUS_M,
        "rows": rows,
        "missed": missed,
        "failed_frames": failed,
        "pipeline_median_ms": {k: float(np.median(v)) for k, v in t_ms.items()},
        "wall_s": round(time.perf_counter() - t_start, 1),
        "note": "pipeline timings on a shared, loaded 2-core machine (detector off)",
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.out.relative_to(ROOT) if args.out.is_relative_to(ROOT) else args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
