"""Perception benchmark: speed of segment + fit-ellipses, and accuracy on simulated scenes.

1. Speed on one simulated 512x424 Kinect v2 frame with 8 objects (median of repeats).
2. Speed on the 9 real 640x480 ``uois`` frames, side by side with the straightforward Open3D
   pipeline (``segment_plane`` + ``cluster_dbscan`` + ``get_minimal_oriented_bounding_box``),
   with the ratio.
   Then the same frames at twice their size (1280x960): segment + fit binned to 640x480 (the
   default, ``work_pixels``) against the same at their own size, and which give the 640x480
   object count.
3. Real 6dof-graspnet frames: IoU of each object's best cluster with its true mask (target
   >= 0.85 in every frame).
4. Accuracy over N seeded random scenes of 8 objects with 1-3 cm gaps (ground truth from the
   simulator's instance masks): objects found (no merge, split, miss), phantoms, centre, yaw
   and size errors.

Timings exclude process start and file I/O (the arrays are in memory). The machine is shared:
compare the two pipelines only within one run.

Usage: .venv/bin/python bench/bench_perception.py [--scenes 50] [--first-seed 0] [--repeats 15]
[--depth-only] [--resolution sd|qhd|d435|d435_hd] [--standoff kinect|near]
(scenes 0-149, ``--first-seed`` 0, 50 and 100, were all used to tune and diagnose the
clustering; ``--first-seed 150`` gives scenes no step was tuned or looked at on)
Writes bench/results/perception.json (perception_heldout.json for --first-seed 50,
perception_seeds<N>.json for other first seeds; ``_depth_only`` and ``_qhd`` added for
those options, ``_d435`` and ``_near`` likewise: ``--resolution qhd`` renders the accuracy
scenes as the Kinect's colour camera sees them, 960x540; ``--resolution d435`` as a RealSense
D435 (active stereo, docs/simulate.md), with ``--standoff near`` from RealSense distances).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import statistics
import sys
import time
from functools import partial
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ecgrasp.camera import CameraIntrinsics, back_project  # noqa: E402
from ecgrasp.segment.segmenter import segment_frame  # noqa: E402
from tests.segment.behaviour_hashes import run_segment_fit  # noqa: E402

REAL = ROOT / ".." / "shared" / "realdata" / "uois"
GRASPNET = ROOT / ".." / "shared" / "realdata" / "6dof-graspnet"


def ours(depth, K, T_bc=None, rng=0, rgb=None):
    """The default segment + fit, as the behaviour record runs it."""
    return run_segment_fit(depth, K, rgb=rgb, T_base_from_camera=T_bc, rng=rng)


def open3d_pipeline(depth, K):
    """What a roboticist would write with Open3D (the brief's baseline)."""
    import open3d as o3d

    pts = back_project(depth, K).reshape(-1, 3)
    pts = pts[np.isfinite(pts[:, 2])].astype(np.float64)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    plane, _inliers = pcd.segment_plane(distance_threshold=0.01, ransac_n=3, num_iterations=1000)
    n = np.asarray(plane[:3])
    d = plane[3]
    if d < 0:
        n, d = -n, -d
    h = pts @ n + d
    keep = (h > 0.005) & (h < 0.40)
    objs = pcd.select_by_index(np.flatnonzero(keep).tolist())
    labels = np.asarray(objs.cluster_dbscan(eps=0.01, min_points=10))
    boxes = []
    for k in range(labels.max() + 1 if len(labels) else 0):
        idx = np.flatnonzero(labels == k)
        if len(idx) < 40:
            continue
        cl = objs.select_by_index(idx.tolist())
        with contextlib.suppress(RuntimeError):
            boxes.append(cl.get_minimal_oriented_bounding_box())
    return boxes


def uois_frames():
    cp = json.loads((REAL / "camera_params.json").read_text())
    K = CameraIntrinsics(640, 480, cp["fx"], cp["fy"], cp["x_offset"], cp["y_offset"])
    out = []
    for i in range(9):
        d = np.load(REAL / f"image_{i:04d}.npy", allow_pickle=True).item()
        out.append((d["depth"].astype(np.float32) / 1000.0, K, d["rgb"]))
    return out


def large_frames(frames, reps):
    """The uois frames at twice their size (each reading on 2 x 2 pixels, the colour
    interpolated): segment + fit binned to 640x480 (the default, ``work_pixels``) against
    the same at the frame's own size, and whether each gives the 640x480 object count."""
    import cv2

    from ecgrasp.segment.params import SegmentParams

    own_size = SegmentParams(work_pixels=0)
    rows = []
    for depth, K, rgb in frames:
        h, w = depth.shape
        d2 = cv2.resize(depth, (2 * w, 2 * h), interpolation=cv2.INTER_NEAREST)
        c2 = cv2.resize(rgb, (2 * w, 2 * h), interpolation=cv2.INTER_LINEAR)
        K2 = CameraIntrinsics(2 * w, 2 * h, 2 * K.fx, 2 * K.fy, 2 * K.cx + 0.5, 2 * K.cy + 0.5)
        n = len(segment_frame(depth, K, rng=0, rgb=rgb).ids)
        counts, wall = [], []
        for q in (None, own_size):
            counts.append(len(segment_frame(d2, K2, rng=0, rgb=c2, params=q).ids))
            wall.append(median_ms(partial(run_segment_fit, d2, K2, rgb=c2, params=q), reps)[0])
        rows.append((n, *counts, *wall))
    same = [sum(r[0] == r[k] for r in rows) for k in (1, 2)]
    med = [statistics.median(r[k] for r in rows) for k in (3, 4)]
    print("\nthe 9 uois frames at 1280x960: segment + fit binned (default) / at their own size")
    print(f"  wall ms median {med[0]:.1f} / {med[1]:.1f} (ratio {med[1] / med[0]:.2f})")
    print(f"  frames giving the 640x480 object count: {same[0]} / {same[1]} of {len(rows)}")
    return {
        "binned_ms_median": round(med[0], 1),
        "own_size_ms_median": round(med[1], 1),
        "frames_same_count_binned": same[0],
        "frames_same_count_own_size": same[1],
        "frames": len(rows),
    }


def graspnet_ious(use_rgb=True):
    """{name: IoU of the best cluster with the object's true mask} over the 10 frames."""
    out = {}
    for path in sorted(GRASPNET.glob("*.npy")):
        d = np.load(path, allow_pickle=True, encoding="latin1").item()
        Km = d["intrinsics_matrix"]
        K = CameraIntrinsics(640, 480, Km[0, 0], Km[1, 1], Km[0, 2], Km[1, 2])
        pc = d["smoothed_object_pc"]
        u = np.round(pc[:, 0] / pc[:, 2] * Km[0, 0] + Km[0, 2]).astype(int)
        v = np.round(pc[:, 1] / pc[:, 2] * Km[1, 1] + Km[1, 2]).astype(int)
        ok = (u >= 0) & (u < 640) & (v >= 0) & (v < 480)
        truth = np.zeros((480, 640), bool)
        truth[v[ok], u[ok]] = True
        res = segment_frame(d["depth"], K, rng=0, rgb=d["image"] if use_rgb else None)
        ious = [
            ((res.labels == k) & truth).sum() / ((res.labels == k) | truth).sum() for k in res.ids
        ]
        out[path.stem] = round(float(max(ious, default=0.0)), 4)
    return out


def median_ms(fn, repeats):
    """Median wall-clock and CPU (this process) milliseconds of ``fn()``."""
    ts, cs = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        ts.append((time.perf_counter() - t0) * 1000)
        cs.append((time.process_time() - c0) * 1000)
    return statistics.median(ts), statistics.median(cs)


def _yaw_err_deg(a, b):
    return abs(np.degrees((a - b + np.pi / 2) % np.pi - np.pi / 2))


def evaluate_scene(scene, frame, res, tab):
    """Per-object outcome and errors of one simulated frame."""
    inst = frame.instance_mask.astype(np.int64)
    visible = np.bincount(
        inst[np.isfinite(frame.depth_m)].ravel(), minlength=len(scene.objects) + 1
    )
    majority, purity = {}, {}
    phantoms = 0
    for k in res.ids:
        sel = res.labels == k
        b = np.bincount(inst[sel], minlength=len(scene.objects) + 1)
        j = int(b.argmax())
        if j == 0:
            phantoms += 1
            continue
        majority.setdefault(j, []).append(int(k))
        purity[int(k)] = b[j] / sel.sum()
    rows = []
    T_bt_true = scene.T_base_from_table
    for o in scene.objects:
        if visible[o.id] < 40:
            continue
        ks = majority.get(o.id, [])
        if not ks:
            outcome = "missed"
        elif len(ks) > 1:
            outcome = "split"
        elif purity[ks[0]] < 0.8:
            outcome = "merged"
        else:
            outcome = "found"
        row = {
            "scene": scene.seed,
            "id": o.id,
            "shape": o.shape,
            "outcome": outcome,
            "visible_px": int(visible[o.id]),
        }
        if outcome == "found":
            r = int(np.flatnonzero(tab["id"] == ks[0])[0])
            c_true = (T_bt_true @ np.r_[o.center_table_m, 1.0])[:2]
            row["center_err_m"] = float(np.linalg.norm(tab["center_base_m"][r, :2] - c_true))
            l, w = tab["size_m"][r, :2]
            row["length_err_m"] = float(abs(l - o.size_m[0]))
            row["width_err_m"] = float(abs(w - o.size_m[1]))
            if o.shape == "box" and o.size_m[0] / o.size_m[1] >= 1.3:
                # both frames' X axes are the base X: the table-frame yaws compare directly
                row["yaw_err_deg"] = float(_yaw_err_deg(tab["yaw_rad"][r], o.yaw_rad))
        rows.append(row)
    return rows, phantoms


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=50)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument(
        "--depth-only",
        action="store_true",
        help="segment without the colour images (no split of touching objects)",
    )
    ap.add_argument(
        "--resolution",
        choices=("sd", "qhd", "d435", "d435_hd"),
        default="sd",
        help="the simulated stream of the accuracy scenes: the Kinect v2's sd (512x424, the "
        "depth camera's) or qhd (960x540, registered to the colour camera), or a RealSense "
        "D435's d435 (640x480 active stereo, registered to the colour camera) or d435_hd "
        "(1280x720, binned by 2 by default)",
    )
    ap.add_argument(
        "--standoff",
        choices=("kinect", "near"),
        default="kinect",
        help="the random camera's stand-off: kinect (objects 1.1-1.7 m away) or near "
        "(0.45-0.8 m above the table, framing the objects, as RealSense frames are taken)",
    )
    args = ap.parse_args()
    from ecgrasp.simulate import random_layout, render_frame
    from ecgrasp.simulate.render import stream_intrinsics

    results: dict = {"machine_note": "shared 2-core machine; compare within this run only"}

    # 1. one simulated 512x424 frame with 8 objects
    scene = random_layout(8, rng=0, gap_range_m=(0.01, 0.03))
    fr = render_frame(scene, rng=0)
    for _ in range(3):
        ours(fr.depth_m, fr.intrinsics, fr.T_base_from_camera)
    seg_ms, seg_cpu = median_ms(
        lambda: segment_frame(fr.depth_m, fr.intrinsics, T_base_from_camera=fr.T_base_from_camera),
        args.repeats,
    )
    both_ms, both_cpu = median_ms(
        lambda: ours(fr.depth_m, fr.intrinsics, fr.T_base_from_camera), args.repeats
    )
    res, _ = ours(fr.depth_m, fr.intrinsics, fr.T_base_from_camera)
    load = os.getloadavg()[0]
    results["load_average_1min_at_start"] = round(load, 2)
    results["sim_512x424_8_objects"] = {
        "segment_ms_median": round(seg_ms, 2),
        "segment_plus_fit_ms_median": round(both_ms, 2),
        "segment_cpu_ms_median": round(seg_cpu, 2),
        "segment_plus_fit_cpu_ms_median": round(both_cpu, 2),
        "objects_found": len(res.ids),
        "target_ms": 30.0,
        "repeats": args.repeats,
    }
    print(
        f"\nspeed, one simulated 512x424 frame, 8 objects (median of {args.repeats}; "
        f"load average {load:.1f} on {os.cpu_count()} cores)"
    )
    print(f"  {'':20} {'wall ms':>8} {'cpu ms':>8}")
    print(f"  {'segment':20} {seg_ms:8.1f} {seg_cpu:8.1f}")
    print(f"  {'segment + fit':20} {both_ms:8.1f} {both_cpu:8.1f}   (target <= 30 ms)")

    # 2. real uois frames vs Open3D
    if REAL.is_dir():
        frames = uois_frames()
        o3d_ms, our_ms, o3d_cpu, our_cpu, d_ms, d_cpu = [], [], [], [], [], []
        import open3d  # noqa: F401  (import outside the timing)

        reps = max(3, args.repeats // 3)
        for depth, K, rgb in frames:
            rgb = None if args.depth_only else rgb
            ours(depth, K, rgb=rgb)  # warm
            w, c = median_ms(lambda d=depth, k=K, c=rgb: ours(d, k, rgb=c), reps)
            our_ms.append(w)
            our_cpu.append(c)
            # the same without the colour image (what Open3D's pipeline sees)
            w, c = median_ms(lambda d=depth, k=K: ours(d, k), reps)
            d_ms.append(w)
            d_cpu.append(c)
            w, c = median_ms(lambda d=depth, k=K: open3d_pipeline(d, k), 3)
            o3d_ms.append(w)
            o3d_cpu.append(c)
        mo, mu, md = (statistics.median(v) for v in (o3d_ms, our_ms, d_ms))
        co, cu, cd = (statistics.median(v) for v in (o3d_cpu, our_cpu, d_cpu))
        results["uois_640x480"] = {
            "frames": len(frames),
            "colour": not args.depth_only,
            "open3d_ms_per_frame": [round(v, 1) for v in o3d_ms],
            "ecgrasp_ms_per_frame": [round(v, 2) for v in our_ms],
            "ecgrasp_depth_only_ms_per_frame": [round(v, 2) for v in d_ms],
            "open3d_ms_median": round(mo, 1),
            "ecgrasp_ms_median": round(mu, 2),
            "ecgrasp_depth_only_ms_median": round(md, 2),
            "speedup_median": round(mo / mu, 1),
            "speedup_depth_only_median": round(mo / md, 1),
            "open3d_cpu_ms_median": round(co, 1),
            "ecgrasp_cpu_ms_median": round(cu, 2),
            "ecgrasp_depth_only_cpu_ms_median": round(cd, 2),
            "cpu_speedup_median": round(co / cu, 1),
            "cpu_speedup_depth_only_median": round(co / cd, 1),
            "target_speedup": 10.0,
        }
        label = "depth" if args.depth_only else "colour"
        print("\nspeed, 9 real uois frames 640x480 (wall ms, median of repeats; Open3D: 3 repeats)")
        print(
            f"  {'frame':>5} {'open3d':>10} {'ecgrasp':>10} {'ratio':>6}"
            f" {'depth only':>11} {'ratio':>6}"
        )
        for i, (a, b, c) in enumerate(zip(o3d_ms, our_ms, d_ms, strict=True)):
            print(f"  {i:5d} {a:10.1f} {b:10.1f} {a / b:6.1f} {c:11.1f} {a / c:6.1f}")
        print(
            f"  {'med':>5} {mo:10.1f} {mu:10.1f} {mo / mu:6.1f} {md:11.1f} {mo / md:6.1f}"
            f"   (ecgrasp with {label}; target ratio >= 10)"
        )
        print(
            f"  {'cpu':>5} {co:10.1f} {cu:10.1f} {co / cu:6.1f} {cd:11.1f} {co / cd:6.1f}"
            "   (CPU ms, this process)"
        )

        results["uois_1280x960_binned"] = large_frames(frames, reps)

    # 3. real 6dof-graspnet frames
    if GRASPNET.is_dir():
        ious = graspnet_ious(use_rgb=not args.depth_only)
        results["graspnet_iou"] = {
            "per_frame": ious,
            "min": min(ious.values()),
            "frames_ge_0.85": sum(v >= 0.85 for v in ious.values()),
            "frames": len(ious),
            "target_min": 0.85,
        }
        print("\n6dof-graspnet real frames: IoU of the object's cluster with its true mask")
        for name, v in ious.items():
            print(f"  {name:12} {v:6.3f}")
        print(f"  {'min':12} {min(ious.values()):6.3f}   (target >= 0.85 in every frame)")

    # 4. accuracy over seeded random scenes
    rows, phantoms, n_scenes = [], 0, 0
    t0 = time.perf_counter()
    for seed in range(args.first_seed, args.first_seed + args.scenes):
        sc = random_layout(
            8,
            rng=seed,
            gap_range_m=(0.01, 0.03),
            camera_intrinsics=stream_intrinsics(args.resolution),
            camera_standoff=args.standoff,
        )
        f = render_frame(sc, rng=seed, resolution=args.resolution)
        res, tab = ours(
            f.depth_m,
            f.intrinsics,
            f.T_base_from_camera,
            rng=seed,
            rgb=None if args.depth_only else f.color_rgb,
        )
        r, p = evaluate_scene(sc, f, res, tab)
        rows += r
        phantoms += p
        n_scenes += 1
    outcomes = {
        k: sum(1 for r in rows if r["outcome"] == k) for k in ("found", "missed", "split", "merged")
    }
    n = len(rows)

    def med(key):
        v = [r[key] for r in rows if key in r]
        return (float(np.median(v)), len(v)) if v else (float("nan"), 0)

    ce, _cn = med("center_err_m")
    ye, yn = med("yaw_err_deg")
    le, _ = med("length_err_m")
    we, _ = med("width_err_m")
    results["accuracy_sim_8_objects"] = {
        "scenes": n_scenes,
        "first_seed": args.first_seed,
        "objects_visible": n,
        **outcomes,
        "phantoms": phantoms,
        "found_rate": round(outcomes["found"] / max(n, 1), 4),
        "center_err_mm_median": round(ce * 1000, 2),
        "yaw_err_deg_median_boxes_ratio_ge_1.3": round(ye, 2),
        "yaw_objects": yn,
        "length_err_mm_median": round(le * 1000, 2),
        "width_err_mm_median": round(we * 1000, 2),
        "targets": {"found_rate": 0.98, "center_mm": 5, "yaw_deg": 3, "size_mm": 8},
        "seconds": round(time.perf_counter() - t0, 1),
        "center_err_mm_median_by_shape": {
            sh: round(
                1000
                * float(
                    np.median(
                        [
                            r["center_err_m"]
                            for r in rows
                            if r["shape"] == sh and "center_err_m" in r
                        ]
                    )
                ),
                2,
            )
            for sh in sorted({r["shape"] for r in rows if "center_err_m" in r})
        },
        "outcomes_by_shape": {
            s: {k: sum(1 for r in rows if r["shape"] == s and r["outcome"] == k) for k in outcomes}
            for s in sorted({r["shape"] for r in rows})
        },
    }
    a = results["accuracy_sim_8_objects"]
    print(
        f"\naccuracy, {n_scenes} simulated scenes (seeds {args.first_seed}-"
        f"{args.first_seed + n_scenes - 1}) x 8 objects, gaps 1-3 cm ({n} visible objects), "
        f"stream {args.resolution}, stand-off {args.standoff}"
    )
    print(
        f"  found {a['found']}  missed {a['missed']}  split {a['split']}  merged {a['merged']}"
        f"  phantoms {phantoms}   found rate {a['found_rate']:.3f} (target >= 0.98)"
    )
    print(f"  centre error median  {a['center_err_mm_median']:6.2f} mm  (target <= 5)")
    print(
        f"  yaw error median     {a['yaw_err_deg_median_boxes_ratio_ge_1.3']:6.2f} deg "
        f"({yn} boxes with l/w >= 1.3; target <= 3)"
    )
    print(f"  length error median  {a['length_err_mm_median']:6.2f} mm  (target <= 8)")
    print(f"  width error median   {a['width_err_mm_median']:6.2f} mm  (target <= 8)")
    print(f"  centre error median by shape (mm): {a['center_err_mm_median_by_shape']}")
    print(f"  by shape: {a['outcomes_by_shape']}")

    results["objects"] = rows
    name = {0: "perception.json", 50: "perception_heldout.json"}.get(
        args.first_seed, f"perception_seeds{args.first_seed}.json"
    )
    if args.depth_only:
        name = name.replace(".json", "_depth_only.json")
    if args.resolution != "sd":
        name = name.replace(".json", f"_{args.resolution}.json")
    if args.standoff != "kinect":
        name = name.replace(".json", f"_{args.standoff}.json")
    results["colour_images_used"] = not args.depth_only
    results["accuracy_resolution"] = args.resolution
    results["accuracy_standoff"] = args.standoff
    out = ROOT / "bench" / "results" / name
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2) + "\n")
    print(f"\nwrote {out.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
