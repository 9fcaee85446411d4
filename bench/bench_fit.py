"""Speed of ``fit_objects`` (all objects of a frame at once, ``fit_footprints``) against one
``fit_footprint`` call per object (the way fit_objects worked before), on the 9 real 640x480
``uois`` frames, and a check that both give the same numbers.

Both run on the same segmented frames (segmentation is not timed), interleaved, median of
repeats per frame, then the median over the frames. The machine is shared: compare the two
only within one run.

Usage: .venv/bin/python bench/bench_fit.py [--repeats 15]
Writes bench/results/fit.json.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from bench_perception import uois_frames  # noqa: E402

from ecgrasp.fit.footprint import fit_footprint  # noqa: E402
from ecgrasp.segment.segmenter import segment_frame  # noqa: E402
from ecgrasp.stages.fit import fit_objects  # noqa: E402


def per_object(res):
    """One fit_footprint per object, the table's geometric columns."""
    pts = np.asarray(res.points_table_m, dtype=np.float64)
    pid = res.point_object_id
    fits = []
    for k in res.ids:
        a, b = np.searchsorted(pid, k), np.searchsorted(pid, k, side="right")
        if b - a >= 3:
            fits.append(fit_footprint(pts[a:b], noise_sigma_m=res.plane_rms_m))
    return {
        "center_table_m": np.array([f.center_m for f in fits]),
        "yaw_rad": np.array([f.yaw_rad for f in fits]),
        "size_m": np.array([f.size_m for f in fits]),
        "corners_table_m": np.array([f.corners_m for f in fits]),
        "ellipse_semi_axes_m": np.array([f.ellipse_semi_axes_m for f in fits]),
    }


def batched(res):
    return fit_objects(
        res.points_table_m,
        res.point_object_id,
        {"id": res.ids, "label": res.object_labels, "source": res.sources, "score": res.scores},
        T_base_from_table=res.T_base_from_table,
        noise_sigma_m=res.plane_rms_m,
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    args = ap.parse_args()
    frames = [segment_frame(d, K, rng=0, rgb=rgb) for d, K, rgb in uois_frames()]
    same = True
    for res in frames:
        a, b = batched(res), per_object(res)
        same &= all(np.array_equal(a[k], b[k]) for k in b)
    t_new = [[] for _ in frames]
    t_old = [[] for _ in frames]
    for rep in range(args.repeats):
        for i, res in enumerate(frames):
            pair = [(batched, t_new), (per_object, t_old)]
            for fn, store in pair if rep % 2 == 0 else pair[::-1]:
                t0 = time.perf_counter()
                fn(res)
                store[i].append((time.perf_counter() - t0) * 1000)
    new = [statistics.median(v) for v in t_new]
    old = [statistics.median(v) for v in t_old]
    out = {
        "frames": len(frames),
        "objects": [len(r.ids) for r in frames],
        "identical": bool(same),
        "fit_objects_ms": [round(v, 3) for v in new],
        "per_object_ms": [round(v, 3) for v in old],
        "fit_objects_median_ms": round(statistics.median(new), 3),
        "per_object_median_ms": round(statistics.median(old), 3),
        "ratio": round(statistics.median(old) / statistics.median(new), 2),
        "repeats": args.repeats,
    }
    print(
        f"uois frames: fit_objects {out['fit_objects_median_ms']} ms, one fit_footprint per "
        f"object {out['per_object_median_ms']} ms (median over {len(frames)} frames): "
        f"{out['ratio']}x; same numbers: {same}"
    )
    res_dir = ROOT / "bench" / "results"
    res_dir.mkdir(exist_ok=True)
    (res_dir / "fit.json").write_text(json.dumps(out, indent=1) + "\n")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
