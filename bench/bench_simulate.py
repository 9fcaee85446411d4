"""Speed of the Kinect scene simulator (`ecgrasp simulate`); the budget is 2 s per frame for
`ecgrasp simulate --random 8 --seed 1` on the 2-core machine.

Side by side in the same run:
- the whole command (cold process: Python, Open3D import, layout, ray cast, noise, MCAP write),
  1 frame and 10 frames (the per-frame cost once the scene is cast);
- the ray cast (centre ray per pixel, 2x2 sub-pixel rays at geometry edges, shadow rays, shading:
  what the simulator does) against the
  baseline of one ray per pixel with Open3D's own ``create_rays_pinhole`` (the least any
  ray-cast renderer does), and the per-frame noise;
- random layout generation (used without rendering by the placement benchmarks);
- a cold ``python -c "import open3d"``: most of a 1-frame command's wall time is this import.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXE = Path(sys.executable).parent / "ecgrasp"


def _median(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _child_cpu_s(fn, repeats: int) -> float:
    """Median CPU time (user + sys) of the child processes ``fn`` runs: on a loaded shared
    machine wall time mostly measures the other users, CPU time does not."""
    import resource

    times = []
    for _ in range(repeats):
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        fn()
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        times.append((r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime))
    return statistics.median(times)


def _cli(frames: int, out: Path) -> None:
    subprocess.run(
        [
            str(EXE),
            "simulate",
            "--random",
            "8",
            "--seed",
            "1",
            "--frames",
            str(frames),
            "-o",
            str(out),
            "--overwrite",
        ],
        check=True,
        stdout=subprocess.DEVNULL,
    )


def main() -> None:
    import numpy as np
    import open3d as o3d

    from ecgrasp.simulate import random_layout
    from ecgrasp.simulate.kinect import SD_INTRINSICS as K
    from ecgrasp.simulate.render import cast_view, object_mesh, render_frame

    res: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "b.mcap"
        res["cli_1_frame_s"] = _median(lambda: _cli(1, out), 5)
        res["cli_10_frames_s"] = _median(lambda: _cli(10, out), 3)
        res["cli_1_frame_cpu_s"] = _child_cpu_s(lambda: _cli(1, out), 3)
        res["cli_10_frames_cpu_s"] = _child_cpu_s(lambda: _cli(10, out), 3)
    res["cli_per_extra_frame_s"] = (res["cli_10_frames_s"] - res["cli_1_frame_s"]) / 9
    res["import_open3d_s"] = _median(
        lambda: subprocess.run([sys.executable, "-c", "import open3d"], check=True), 5
    )
    res["import_open3d_cpu_s"] = _child_cpu_s(
        lambda: subprocess.run([sys.executable, "-c", "import open3d"], check=True), 3
    )
    res["load_average_1min"] = os.getloadavg()[0]

    scene = random_layout(8, rng=1)
    res["cast_sd_supersample2_s"] = _median(lambda: cast_view(scene, resolution="sd"), 5)
    res["cast_qhd_supersample2_s"] = _median(lambda: cast_view(scene, resolution="qhd"), 3)
    view = cast_view(scene)
    res["noise_per_frame_s"] = _median(lambda: render_frame(scene, view=view, rng=0), 7)

    def baseline():
        rc = o3d.t.geometry.RaycastingScene()
        for o in scene.objects:
            v, t = object_mesh(o)
            rc.add_triangles(
                o3d.core.Tensor(v.astype(np.float32)), o3d.core.Tensor(t.astype(np.uint32))
            )
        T_cam_from_table = np.linalg.inv(scene.T_table_from_camera)
        rays = o3d.t.geometry.RaycastingScene.create_rays_pinhole(
            o3d.core.Tensor(K.K), o3d.core.Tensor(T_cam_from_table), K.width, K.height
        )
        rc.cast_rays(rays)["t_hit"].numpy()

    res["baseline_one_ray_per_pixel_s"] = _median(baseline, 5)
    res["random_layout_8_s"] = _median(lambda: random_layout(8, rng=1), 11)
    res["random_layout_8_nocam_s"] = _median(
        lambda: random_layout(8, rng=1, random_camera=False), 11
    )

    rows = [
        ("ecgrasp simulate --random 8 --seed 1 (1 frame)", res["cli_1_frame_s"]),
        ("  same, --frames 10", res["cli_10_frames_s"]),
        ("  per extra frame", res["cli_per_extra_frame_s"]),
        ("baseline: python -c 'import open3d' (cold)", res["import_open3d_s"]),
        ("CPU time (user+sys): 1-frame command", res["cli_1_frame_cpu_s"]),
        ("CPU time: 10-frame command", res["cli_10_frames_cpu_s"]),
        ("CPU time: python -c 'import open3d'", res["import_open3d_cpu_s"]),
        ("cast_view sd (adaptive 2x2 + shadows)", res["cast_sd_supersample2_s"]),
        ("baseline: 1 ray/pixel, create_rays_pinhole", res["baseline_one_ray_per_pixel_s"]),
        ("cast_view qhd (adaptive 2x2 + shadows)", res["cast_qhd_supersample2_s"]),
        ("ToF noise + colour noise, one sd frame", res["noise_per_frame_s"]),
        ("random_layout(8) incl. camera draw", res["random_layout_8_s"]),
        ("random_layout(8, random_camera=False)", res["random_layout_8_nocam_s"]),
    ]
    print(f"{'what':<48}{'median (ms)':>14}")
    for name, s in rows:
        print(f"{name:<48}{s * 1e3:>14.1f}")
    ratio = res["cast_sd_supersample2_s"] / res["baseline_one_ray_per_pixel_s"]
    print(f"ratio cast_view sd / 1-ray baseline: {ratio:.2f}x")
    print(
        f"load average (1 min) during the run: {res['load_average_1min']:.1f} "
        f"on {os.cpu_count()} cores"
    )
    print(
        f"budget 2 s per frame (1-frame command, cold start included): "
        f"{'met' if res['cli_1_frame_s'] < 2.0 else 'NOT met'} ({res['cli_1_frame_s']:.2f} s)"
    )
    print(
        f"1-frame command minus the open3d import: "
        f"{res['cli_1_frame_s'] - res['import_open3d_s']:.2f} s"
    )
    res["ratio_cast_vs_baseline"] = ratio
    out_json = ROOT / "bench" / "results" / "simulate.json"
    out_json.parent.mkdir(parents=True, exist_ok=True)
    out_json.write_text(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
