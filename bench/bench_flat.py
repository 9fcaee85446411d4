"""Cost of the flat-object pass (``ecgrasp/segment/flat.py``) on the 9 real ``uois`` frames.

Per frame, medians over repeats of ``segment_frame(..., rgb=)`` with the pass on (default),
with the peel on too (``flat_peel_m=0.015``) and with the pass off (``flat_min_area_m2=0``),
side by side in one run: the pass's own time (``timings_ms["flat"]``), the whole segment time,
and the objects it adds. The machine is shared: compare within one run only.

Usage: .venv/bin/python bench/bench_flat.py [--repeats 15]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ecgrasp.camera import CameraIntrinsics  # noqa: E402
from ecgrasp.segment.params import SegmentParams  # noqa: E402
from ecgrasp.segment.segmenter import segment_frame  # noqa: E402

REAL = ROOT / ".." / "shared" / "realdata" / "uois"
VARIANTS = {
    "off": SegmentParams(flat_min_area_m2=0),
    "on": SegmentParams(),
    "on+peel": SegmentParams(flat_peel_m=0.015),
}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    args = ap.parse_args()
    if not REAL.is_dir():
        print(f"no {REAL}: nothing to measure")
        return 1
    cp = json.loads((REAL / "camera_params.json").read_text())
    K = CameraIntrinsics(640, 480, cp["fx"], cp["fy"], cp["x_offset"], cp["y_offset"])
    rows = []
    for i in range(9):
        d = np.load(REAL / f"image_{i:04d}.npy", allow_pickle=True).item()
        depth, rgb = d["depth"].astype(np.float32) / 1000.0, d["rgb"]
        row = {"frame": i}
        n_off = None
        for name, params in VARIANTS.items():
            flat, total = [], []
            for _ in range(args.repeats):
                res = segment_frame(depth, K, rng=0, rgb=rgb, params=params)
                flat.append(res.timings_ms.get("flat", 0.0))
                total.append(res.timings_ms["total"])
            row[name] = {
                "flat_ms": statistics.median(flat),
                "total_ms": statistics.median(total),
                "objects": len(res.ids),
            }
            n_off = len(res.ids) if name == "off" else n_off
        rows.append(row)
        print(
            f"frame {i}: flat pass {row['on']['flat_ms']:.2f} ms (with peel "
            f"{row['on+peel']['flat_ms']:.2f}); segment {row['off']['total_ms']:.1f} -> "
            f"{row['on']['total_ms']:.1f} ms "
            f"({row['on']['total_ms'] / row['off']['total_ms']:.3f}x); "
            f"objects {n_off} -> {row['on']['objects']} (peel {row['on+peel']['objects']})"
        )
    med = {k: statistics.median(r[k]["flat_ms"] for r in rows) for k in ("on", "on+peel")}
    ratio = statistics.median(r["on"]["total_ms"] / r["off"]["total_ms"] for r in rows)
    print(
        f"median over the frames: flat pass {med['on']:.2f} ms, with peel {med['on+peel']:.2f} ms;"
        f" segment time x{ratio:.3f} with the pass"
    )
    out = ROOT / "bench" / "results" / "flat.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"repeats": args.repeats, "frames": rows}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
