"""Detector speed: the 300x300 network on each backend, and one whole frame per ROI mode.

Per backend (onnxruntime and opencv = the shipped ONNX model in onnxruntime and cv2.dnn,
torch = the weights file), 2 CPU threads: median of one forward pass on a preprocessed 300x300
input. Baseline side by side: the reference ONNX (``../shared/reference/detector``) in
onnxruntime, 2 threads, idle threads not spinning (as ecgrasp's session). Then
``Detector.detect`` on a real 640x480 uois frame (resize + network + NMS) with ``--roi full``
/ ``table`` (plane fit included) / ``tiles`` (5 crops in one batch). The machine is shared
(2 cores): compare within one run only.

Targets: issue 6, <= 30 ms median per 300x300 frame for the fastest backend; issue 18, the
default (onnxruntime) within 10 % of the reference ONNX in onnxruntime.
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

REF = ROOT / ".." / "shared" / "reference" / "detector"
UOIS = ROOT / ".." / "shared" / "realdata" / "uois"
THREADS = 2


def main() -> None:
    import cv2
    import torch

    from ecgrasp.camera import CameraIntrinsics
    from ecgrasp.detect.detector import load_detector, preprocess
    from ecgrasp.detect.roi import detect_with_roi

    torch.set_num_threads(THREADS)
    cv2.setNumThreads(THREADS)
    rounds = 8
    frame = np.load(UOIS / "image_0000.npy", allow_pickle=True).item()
    rgb, depth = frame["rgb"], frame["depth"].astype(np.float32) / 1000
    cp = json.loads((UOIS / "camera_params.json").read_text())
    K = CameraIntrinsics(
        width=640, height=480, fx=cp["fx"], fy=cp["fy"], cx=cp["x_offset"], cy=cp["y_offset"]
    )
    x = preprocess([rgb])
    # Every case runs once per round, round after round, so that the load of the shared
    # machine hits all of them alike; medians over rounds.
    cases: list[tuple[str, str, object, int]] = []
    try:
        import onnxruntime as ort

        so = ort.SessionOptions()
        so.intra_op_num_threads = THREADS
        so.inter_op_num_threads = 1
        # no busy-waiting of its idle threads: they would steal the next case's cores
        so.add_session_config_entry("session.intra_op.allow_spinning", "0")
        sess = ort.InferenceSession(str(REF / "ssdlite_mobilenet_v2_coco_300.onnx"), so)
        cases.append(
            ("network 300x300", "reference ONNX, onnxruntime",
             lambda: sess.run(None, {"image": x}), rounds)
        )  # fmt: skip
    except Exception as err:  # the reference model is in ../shared
        print(f"(no onnxruntime baseline: {type(err).__name__})")
    baseline = bool(cases)
    dets = {
        b: load_detector(backend=b, num_threads=THREADS) for b in ("onnxruntime", "opencv", "torch")
    }
    for b, det in dets.items():
        cases.append(("network 300x300", f"ecgrasp {b}", lambda d=det: d.raw(x), rounds))

    def torch_one_thread() -> None:
        # torch's 2 OpenMP threads thrash when the 2 cores are busy with other work; one
        # thread is the robust choice on a loaded machine (`ecgrasp detect --threads 1`).
        torch.set_num_threads(1)
        try:
            dets["torch"].raw(x)
        finally:
            torch.set_num_threads(THREADS)

    cases.append(("network 300x300", "ecgrasp torch, 1 thread", torch_one_thread, rounds))
    for mode in ("full", "table", "tiles"):
        for b, det in dets.items():
            fn = lambda d=det, m=mode: detect_with_roi(  # noqa: E731
                d, rgb, mode=m, depth_m=depth, intrinsics=K, score_threshold=0.4
            )
            cases.append((f"detect 640x480 --roi {mode}", f"ecgrasp {b}", fn, rounds // 2))
    # Rounds of blocks: each case runs `block` times in a row (the first call of a block is
    # not timed: it pays for the previous case's threads going idle), round after round, so
    # that the load of the shared machine hits every case alike. Medians over timed calls.
    block = 4
    times: list[list[float]] = [[] for _ in cases]
    for r in range(rounds):
        for k, (_, _, fn, n) in enumerate(cases):
            if r >= n:
                continue
            for j in range(block):
                t0 = time.perf_counter()
                fn()
                if j:
                    times[k].append(time.perf_counter() - t0)
    rows = [
        (c, i, statistics.median(t) * 1e3) for (c, i, _, _), t in zip(cases, times, strict=True)
    ]
    baseline_ms = rows[0][2] if baseline else None
    ref_ms = baseline_ms or rows[0][2]
    print(f"{'case':<30}{'implementation':<32}{'median ms':>10}{'ratio':>8}")
    out = []
    for case, impl, ms in rows:
        ratio = ms / ref_ms
        print(f"{case:<30}{impl:<32}{ms:>10.1f}{ratio:>8.2f}")
        out.append({"case": case, "implementation": impl, "median_ms": ms, "ratio": ratio})
    fastest = min(
        ms
        for case, impl, ms in rows
        if case == "network 300x300" and "ecgrasp" in impl and "1 thread" not in impl
    )
    print(
        f"fastest ecgrasp backend: {fastest:.1f} ms per 300x300 frame (target <= 30 ms); "
        f"ratio column: to the {'onnxruntime reference' if baseline_ms else 'first row'}"
    )
    res = ROOT / "bench" / "results"
    res.mkdir(parents=True, exist_ok=True)
    (res / "detect.json").write_text(
        json.dumps(
            {
                "threads": THREADS,
                "rounds": rounds,
                "block": block,
                "baseline": "reference ONNX in onnxruntime" if baseline_ms else None,
                "rows": out,
                "fastest_network_ms": fastest,
                "torch": torch.__version__,
                "opencv": cv2.__version__,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
