"""Log reading speed: ecgrasp's open (scan) + frames() against reading the container alone.

Baseline side by side, same run: one pass over every message with the container library
(mcap SeekingReader / rosbags Reader), no CDR or pixel decoding — the floor any reader pays
(decompression and I/O). ecgrasp reads the log twice (scan, then frames) and decodes pixels, so
its ratio to the floor says how much the reader adds. Medians over repeats; the machine is
shared (2 cores), so only ratios within one run mean much.
"""

from __future__ import annotations

import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from ecgrasp.camera import CameraIntrinsics  # noqa: E402
from ecgrasp.io.log_reader import open_log  # noqa: E402
from ecgrasp.io.ros2_writer import Ros2McapWriter  # noqa: E402

REAL = ROOT / ".." / "shared" / "realdata" / "ros"


def _median(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _floor(path: Path) -> None:
    if path.suffix == ".bag":
        from rosbags.rosbag1 import Reader

        with Reader(path) as r:
            for _ in r.messages():
                pass
        return
    from mcap.reader import make_reader

    files = sorted(path.glob("*.mcap")) if path.is_dir() else [path]
    for f in files:
        with f.open("rb") as fh:
            for _ in make_reader(fh).iter_messages():
                pass


def _ecgrasp(path: Path) -> tuple[float, float, int]:
    t0 = time.perf_counter()
    with open_log(path) as log:
        t1 = time.perf_counter()
        n = sum(1 for _ in log.frames())
    return t1 - t0, time.perf_counter() - t1, n


def _synthetic_hd(path: Path, n: int) -> None:
    """iai_kinect2 HD-size log: 1920x1080 bgr8 + 16UC1, zstd chunks."""
    g = np.random.default_rng(0)
    K = CameraIntrinsics(width=1920, height=1080, fx=1060.0, fy=1060.0, cx=959.5, cy=539.5)
    base = g.integers(0, 256, size=(1080, 1920, 3), dtype=np.uint8)
    depth = g.integers(500, 2000, size=(1080, 1920)).astype(np.uint16)
    with Ros2McapWriter(str(path)) as w:
        for i in range(n):
            t = 1_700_000_000_000_000_000 + i * 33_333_333
            w.write_image(
                "/kinect2/hd/image_color_rect",
                np.roll(base, i, axis=1),
                encoding="bgr8",
                t_ns=t,
                frame_id="rgb",
            )
            w.write_image(
                "/kinect2/hd/image_depth_rect", depth, encoding="16UC1", t_ns=t, frame_id="rgb"
            )
            w.write_camera_info("/kinect2/hd/camera_info", K, t_ns=t, frame_id="rgb")


def main() -> None:
    repeats = 5
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        hd = Path(tmp) / "hd.mcap"
        _synthetic_hd(hd, 20)
        cases = [
            ("real ROS 2 rosbag2, 9 x 640x480", REAL / "uois_rgbd_ros2"),
            ("real ROS 1 bag (bz2), 9 x 640x480", REAL / "uois_rgbd_ros1.bag"),
            ("synthetic MCAP zstd, 20 x 1920x1080", hd),
        ]
        for name, path in cases:
            # Interleaved (floor, ecgrasp) repeats, so load drift on the shared machine hits
            # both sides alike.
            floors, runs = [], []
            for _ in range(repeats):
                floors.append(_median(lambda p=path: _floor(p), 1))
                runs.append(_ecgrasp(path))
            floor_s = statistics.median(floors)
            open_s = statistics.median(r[0] for r in runs)
            frames_s = statistics.median(r[1] for r in runs)
            n = runs[0][2]
            total = open_s + frames_s
            rows.append(
                {
                    "case": name,
                    "frames": n,
                    "floor_read_ms": floor_s * 1e3,
                    "open_scan_ms": open_s * 1e3,
                    "frames_ms": frames_s * 1e3,
                    "ms_per_frame": total * 1e3 / n,
                    "ratio_total_to_floor": total / floor_s,
                    "ratio_open_to_floor": open_s / floor_s,
                    "ratio_frames_to_floor": frames_s / floor_s,
                }
            )
    print(
        f"{'case':<38}{'floor ms':>10}{'open ms':>10}{'frames ms':>11}{'ms/frame':>10}"
        f"{'open/fl':>9}{'frames/fl':>10}{'total/fl':>10}"
    )
    for r in rows:
        print(
            f"{r['case']:<38}{r['floor_read_ms']:>10.1f}{r['open_scan_ms']:>10.1f}"
            f"{r['frames_ms']:>11.1f}{r['ms_per_frame']:>10.1f}"
            f"{r['ratio_open_to_floor']:>8.2f}x{r['ratio_frames_to_floor']:>9.2f}x"
            f"{r['ratio_total_to_floor']:>9.2f}x"
        )
    print("floor (fl) = one pass of the container library over all messages, no decoding.")
    print("ecgrasp passes over the log twice (open = header scan, frames = decode), so the")
    print("least it can cost is ~1x per pass, ~2x in total.")
    out = ROOT / "bench" / "results" / "logs.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"repeats": repeats, "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
