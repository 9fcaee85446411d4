"""Seed stability of ``segment``: object counts per real frame over RANSAC seeds 0-15.

For each real frame in ``../shared/realdata`` (9 ``uois``, 10 ``6dof-graspnet``, 3
``pcl-grabber``, with their colour images, as the ``segment`` stage runs them) the frame is
segmented with each seed, twice: with the generator the ``segment`` stage now uses
(``frame_rng(seed, depth)``, :mod:`ecgrasp.content_seed`) and with the bare integer seed
(``rng=seed``, what ``segment_frame`` takes and what the stage used to pass, ``seed + index``).
It reports per frame the object counts, the table plane's distance and RMS residual, and flags
the frames whose count varies with the seed.

Usage: .venv/bin/python bench/bench_seeds.py [--seeds 16] [--out bench/results/seeds.json]
"""

from __future__ import annotations

import argparse
import collections
import glob
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ecgrasp.camera import CameraIntrinsics  # noqa: E402
from ecgrasp.content_seed import frame_rng  # noqa: E402
from ecgrasp.segment.segmenter import segment_frame  # noqa: E402

REAL = ROOT / ".." / "shared" / "realdata"


def real_frames():
    """(name, depth_m, K, rgb) of every real frame."""
    import cv2

    cp = json.loads((REAL / "uois" / "camera_params.json").read_text())
    K = CameraIntrinsics(640, 480, cp["fx"], cp["fy"], cp["x_offset"], cp["y_offset"])
    for i in range(9):
        d = np.load(REAL / "uois" / f"image_{i:04d}.npy", allow_pickle=True).item()
        yield f"uois/{i}", d["depth"].astype(np.float32) / 1000.0, K, d["rgb"]
    for p in sorted(glob.glob(str(REAL / "6dof-graspnet" / "*.npy"))):
        d = np.load(p, allow_pickle=True, encoding="latin1").item()
        m = d["intrinsics_matrix"]
        depth = d["depth"].astype(np.float32)
        h, w = depth.shape
        Kg = CameraIntrinsics(w, h, m[0, 0], m[1, 1], m[0, 2], m[1, 2])
        yield f"6dof-graspnet/{Path(p).stem}", depth, Kg, d["image"]
    Kp = CameraIntrinsics(640, 480, 525.0, 525.0, 320.0, 240.0)
    for k, p in enumerate(sorted(glob.glob(str(REAL / "pcl-grabber" / "*_depth.tiff")))):
        depth = cv2.imread(p, cv2.IMREAD_UNCHANGED).astype(np.float32) / 1000.0
        bgr = cv2.imread(p.replace("_depth.tiff", "_rgb.tiff"), cv2.IMREAD_UNCHANGED)
        yield f"pcl-grabber/{k}", depth, Kp, cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def run(seeds: int) -> dict:
    frames = []
    t0 = time.perf_counter()
    for name, depth, K, rgb in real_frames():
        row = {"frame": name}
        for mode in ("stage", "raw"):
            counts, dists, rms = [], [], []
            for s in range(seeds):
                rng = frame_rng(s, depth) if mode == "stage" else s
                res = segment_frame(depth, K, rng=rng, rgb=rgb)
                counts.append(len(res.ids))
                dists.append(round(float(res.plane_camera[3]), 5))
                rms.append(round(float(res.plane_rms_m) * 1000, 3))
            hist = collections.Counter(counts)
            row[mode] = {
                "counts": counts,
                "histogram": {str(k): v for k, v in sorted(hist.items())},
                "varies": len(hist) > 1,
                "plane_d_m": dists,
                "plane_rms_mm": rms,
            }
        frames.append(row)
        print(
            f"{name:28s} stage {row['stage']['histogram']}  raw {row['raw']['histogram']}"
            + ("  VARIES" if row["stage"]["varies"] or row["raw"]["varies"] else ""),
            flush=True,
        )
    return {
        "seeds": list(range(seeds)),
        "frames": frames,
        "varying_stage": [f["frame"] for f in frames if f["stage"]["varies"]],
        "varying_raw": [f["frame"] for f in frames if f["raw"]["varies"]],
        "wall_s": round(time.perf_counter() - t0, 1),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=16)
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "seeds.json")
    a = ap.parse_args()
    out = run(a.seeds)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(out, indent=1) + "\n")
    print(f"varying (stage rng): {out['varying_stage']}; (raw seed): {out['varying_raw']}")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
