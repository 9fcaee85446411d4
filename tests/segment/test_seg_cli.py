"""``ecgrasp segment`` and ``ecgrasp fit-ellipses`` end to end on tiny recorded logs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import shared_data
from synth_scene import KINECT_SD, Thing, camera_pose, render_depth

from ecgrasp.io.artifact import Artifact, ArtifactFrame, read_artifact, write_artifact
from ecgrasp.io.ros2_writer import Ros2McapWriter

ECGRASP = str(Path(sys.executable).parent / "ecgrasp")
K = KINECT_SD.scaled(256, 212)
THINGS = [
    Thing("box", (-0.10, 0.0), (0.12, 0.06, 0.08), yaw=0.3),
    Thing("cylinder", (0.05, 0.02), (0.07, 0.07, 0.12)),
    Thing("box", (0.0, -0.15), (0.10, 0.07, 0.05), yaw=-0.5),  # in front: nothing hides it
]
T0 = 1_700_000_000_000_000_000


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([ECGRASP, *args], capture_output=True, text=True)


@pytest.fixture(scope="module")
def log(tmp_path_factory) -> Path:
    """Three frames: two views of the scene and one without any depth reading."""
    path = tmp_path_factory.mktemp("logs") / "scene.mcap"
    depth = render_depth(THINGS, camera_pose(), intrinsics=K, noise_m=0.002, rng=0)
    frames = [depth, depth, np.full_like(depth, np.nan)]
    with Ros2McapWriter(str(path)) as w:
        for i, d in enumerate(frames):
            t = T0 + i * 100_000_000
            mm = np.nan_to_num(d * 1000.0, nan=0.0).round().astype(np.uint16)
            rgb = np.full((K.height, K.width, 3), 128, np.uint8)
            w.write_image("/kinect2/sd/image_color_rect", rgb, encoding="rgb8", t_ns=t,
                          frame_id="kinect2_ir_optical_frame")  # fmt: skip
            w.write_image("/kinect2/sd/image_depth_rect", mm, encoding="16UC1", t_ns=t,
                          frame_id="kinect2_ir_optical_frame")  # fmt: skip
            w.write_camera_info("/kinect2/sd/camera_info", K, t_ns=t,
                                frame_id="kinect2_ir_optical_frame")  # fmt: skip
    return path


@pytest.fixture(scope="module")
def seg(log, tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("seg") / "seg.npz"
    r = run("segment", str(log), "-o", str(out), "--json", "--min-cluster-points", "20")
    assert r.returncode == 0, r.stderr
    return out, json.loads(r.stdout)


def test_segment_json_summary_and_artifact(seg):
    out, summary = seg
    assert summary["frames"] == 3 and summary["failed"] == 1
    st = [f["status"] for f in summary["per_frame"]]
    assert st == ["ok", "ok", "failed"]
    assert summary["per_frame"][2]["reason"].startswith("only 0 pixels have a depth reading")
    assert [f["objects"] for f in summary["per_frame"]] == [3, 3, 0]
    for f in summary["per_frame"]:
        assert (f["timings_ms"]["total"] >= 0 and "plane" in f["timings_ms"]) or f["index"] == 2
    art = read_artifact(out, expect_stage="segment")
    assert [fr.index for fr in art.frames] == [0, 1, 2]
    assert [fr.log_time_ns for fr in art.frames] == [T0, T0 + 100_000_000, T0 + 200_000_000]
    assert art.provenance["stage"] == "segment" and art.provenance["input"]["size_bytes"] > 0
    assert art.provenance["source_frames"] == [fr.log_time_ns for fr in art.frames]
    fr = art.frames[0]
    assert fr.meta["status"] == "ok" and len(fr.meta["plane_camera"]) == 4
    assert np.asarray(fr.meta["T_table_from_camera"]).shape == (4, 4)
    assert fr.meta["T_base_from_table"] is None  # the log has no /tf_static
    assert fr.arrays["labels"].shape == (K.height, K.width)
    assert fr.arrays["labels"].dtype == np.int32
    tab = fr.tables["objects"]
    assert tab["id"].tolist() == [1, 2, 3] and (tab["source"] == "clustered").all()
    assert tab["point_count"].sum() == len(fr.arrays["points_table_m"])
    failed = art.frames[2]
    assert failed.meta["status"] == "failed" and failed.meta["plane_camera"] is None
    assert len(failed.tables["objects"]["id"]) == 0


@pytest.mark.parametrize("suffix", [".npz", ".mcap"])
@pytest.mark.parametrize("rect", ["pca", "min-area"])
def test_fit_ellipses_writes_the_objects_contract(seg, tmp_path, suffix, rect):
    seg_path, _ = seg
    out = tmp_path / f"objects{suffix}"
    r = run("fit-ellipses", str(seg_path), "-o", str(out), "--rect", rect, "--json")
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert [f["objects"] for f in summary["per_frame"]] == [3, 3, 0]
    assert all("fit" in f["timings_ms"] for f in summary["per_frame"])
    art = read_artifact(out, expect_stage="fit-ellipses")
    fr = art.frames[0]
    for key in ("T_table_from_camera", "plane_camera", "workspace_table_m", "intrinsics"):
        assert fr.meta[key] is not None
    assert fr.meta["status"] == "ok" and fr.meta["reason"] is None
    t = fr.tables["objects"]
    dtypes = {
        "id": np.int32, "point_count": np.int32, "score": np.float32,
        "center_table_m": np.float64, "center_base_m": np.float64, "yaw_rad": np.float64,
        "size_m": np.float64, "corners_table_m": np.float64, "ellipse_center_m": np.float64,
        "ellipse_semi_axes_m": np.float64, "ellipse_yaw_rad": np.float64,
    }  # fmt: skip
    for k, dt in dtypes.items():
        assert t[k].dtype == dt, k
    n = len(t["id"])
    assert t["corners_table_m"].shape == (n, 4, 2) and t["size_m"].shape == (n, 3)
    assert set(t["id"].tolist()) == set(np.unique(fr.arrays["labels"]).tolist()) - {0}
    assert (t["label"] == "unknown").all() and (t["source"] == "clustered").all()
    assert np.isnan(t["score"]).all() and np.isnan(t["center_base_m"]).all()
    assert ((t["yaw_rad"] > -np.pi / 2) & (t["yaw_rad"] <= np.pi / 2)).all()
    assert (t["size_m"][:, 0] >= t["size_m"][:, 1]).all()
    np.testing.assert_allclose(t["ellipse_semi_axes_m"], t["size_m"][:, :2] * np.sqrt(2) / 2)
    np.testing.assert_allclose(t["center_table_m"][:, 2], t["size_m"][:, 2] / 2)
    # the three true sizes (12x6, 7x7, 10x7 cm) come back within 1 cm
    got = sorted(t["size_m"][:, :2].round(2).tolist())
    np.testing.assert_allclose(got, [[0.07, 0.07], [0.1, 0.07], [0.12, 0.06]], atol=0.01)
    failed = art.frames[2]
    assert failed.meta["status"] == "failed" and len(failed.tables["objects"]["id"]) == 0


def test_detections_give_detected_objects(log, seg, tmp_path):
    seg_path, _ = seg
    labels = read_artifact(seg_path).frames[0].arrays["labels"]
    ys, xs = np.nonzero(labels == 1)
    # the box of object 1, and a "laptop" over the whole image (covers every object)
    h, w = labels.shape
    box = np.array(
        [[xs.min() - 3, ys.min() - 3, xs.max() + 3, ys.max() + 3], [0, 0, w, h]], np.float32
    )
    det = tmp_path / "det.npz"
    frames = [
        ArtifactFrame(
            index=i,
            log_time_ns=T0 + i * 100_000_000,
            meta={"image_width": K.width, "image_height": K.height, "status": "ok"},
            tables={
                "detections": {
                    "box_xyxy_px": box,
                    "label": np.array(["cup", "laptop"]),
                    "coco_id": np.array([47, 73], np.int32),
                    "score": np.array([0.8, 0.6], np.float32),
                }
            },
        )
        for i in range(3)
    ]
    write_artifact(det, Artifact("detect", {"stage": "detect"}, frames))
    out = tmp_path / "seg.mcap"
    r = run("segment", str(log), "--detections", str(det), "-o", str(out), "--json",
            "--frames", "0,2", "--min-cluster-points", "20")  # fmt: skip
    assert r.returncode == 0, r.stderr
    f = json.loads(r.stdout)["per_frame"][0]
    assert (f["detected"], f["clustered"], f["detections_dropped"]) == (1, 2, 1)
    fr = read_artifact(out).frames[0]
    tab = fr.tables["objects"]
    assert tab["label"][0] == "cup" and tab["source"][0] == "detected"
    assert tab["score"][0] == pytest.approx(0.8)
    assert tab["detection_index"].tolist() == [0, -1, -1]
    # every detection is listed, the dropped one with its reason
    dets = fr.tables["detections"]
    assert dets["detection_index"].tolist() == [0, 1]
    assert dets["object_id"].tolist() == [1, -1]
    assert dets["label"].tolist() == ["cup", "laptop"]
    np.testing.assert_allclose(dets["box_xyxy_px"], box)
    assert dets["reason"][0].startswith("named object 1")
    assert dets["reason"][1].startswith("covers 3 objects")
    # a failed frame (frame 2: no valid depth) drops them all, saying why
    failed = read_artifact(out).frames[1]
    assert failed.meta["status"] == "failed"
    dets = failed.tables["detections"]
    assert dets["object_id"].tolist() == [-1, -1]
    assert all(why == f"frame failed: {failed.meta['reason']}" for why in dets["reason"])


def test_frames_without_detections_are_clustered_with_a_warning(log, tmp_path):
    det = tmp_path / "det.npz"
    frame = ArtifactFrame(
        index=0,
        log_time_ns=T0,
        meta={"image_width": K.width, "image_height": K.height, "status": "ok"},
        tables={
            "detections": {
                "box_xyxy_px": np.zeros((0, 4), np.float32),
                "label": np.zeros(0, dtype=str),
                "coco_id": np.zeros(0, np.int32),
                "score": np.zeros(0, np.float32),
            }
        },
    )
    write_artifact(det, Artifact("detect", {"stage": "detect"}, [frame]))
    r = run("segment", str(log), "--detections", str(det), "-o", str(tmp_path / "s.npz"),
            "--frames", "0-1", "--json", "--min-cluster-points", "20")  # fmt: skip
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert [f["clustered"] for f in summary["per_frame"]] == [3, 3]
    assert any("no detections for frame(s) 1;" in w for w in summary["warnings"])


def test_segment_refuses_to_overwrite(log, seg):
    out, _ = seg
    r = run("segment", str(log), "-o", str(out))
    assert r.returncode == 1
    assert r.stderr.strip() == f"error: output {out} already exists; pass --overwrite to replace it"


def test_segment_bad_frame_spec(log, tmp_path):
    r = run("segment", str(log), "-o", str(tmp_path / "s.npz"), "--frames", "1,x")
    assert r.returncode == 1
    assert "--frames '1,x': expected frame indices and ranges like 0,2,5-7" in r.stderr
    assert not (tmp_path / "s.npz").exists()


def test_segment_frames_beyond_the_log(log, tmp_path):
    r = run("segment", str(log), "-o", str(tmp_path / "s.npz"), "--frames", "2-5")
    assert r.returncode == 1
    assert "--frames asks for frame 3 but" in r.stderr and "has 3 frames (0-2)" in r.stderr


def test_segment_bad_workspace_is_a_usage_error(log, tmp_path):
    r = run("segment", str(log), "-o", str(tmp_path / "s.npz"), "--workspace", "1,2,0,3")
    assert r.returncode == 2
    assert "expected XMIN,YMIN,XMAX,YMAX in metres" in r.stderr


def test_segment_height_range_is_checked(log, tmp_path):
    r = run("segment", str(log), "-o", str(tmp_path / "s.npz"), "--height-max", "0.001")
    assert r.returncode == 2
    assert "must be above --height-min" in r.stderr


def test_segment_wrong_detections_stage(log, seg, tmp_path):
    seg_path, _ = seg
    r = run("segment", str(log), "--detections", str(seg_path), "-o", str(tmp_path / "s.npz"))
    assert r.returncode == 1
    assert "is a 'segment' artifact but a 'detect' artifact is needed here" in r.stderr


def test_fit_ellipses_needs_a_segment_artifact(log, tmp_path):
    r = run("fit-ellipses", str(log), "-o", str(tmp_path / "o.npz"))
    assert r.returncode == 1
    assert "is not an ecgrasp artifact" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_fit_ellipses_wrong_stage(seg, tmp_path):
    seg_path, _ = seg
    objects = tmp_path / "o.npz"
    assert run("fit-ellipses", str(seg_path), "-o", str(objects)).returncode == 0
    r = run("fit-ellipses", str(objects), "-o", str(tmp_path / "o2.npz"))
    assert r.returncode == 1
    assert "is a 'fit-ellipses' artifact but a 'segment' artifact is needed here" in r.stderr


@pytest.mark.realdata
def test_segment_a_real_rosbag2(tmp_path):
    out = tmp_path / "seg.npz"
    r = run("segment", str(shared_data.ROS2_LOG), "-o", str(out), "--frames", "0",
            "--json")  # fmt: skip
    assert r.returncode == 0, r.stderr
    f = json.loads(r.stdout)["per_frame"][0]
    assert f["status"] == "ok" and f["objects"] >= 10


def test_segment_warns_about_objects_cut_by_height_max(log, seg, tmp_path):
    _, summary = seg
    assert not any("height_max_m" in w for w in summary["warnings"])  # 0.40 m cuts nothing
    r = run("segment", str(log), "-o", str(tmp_path / "s.npz"), "--height-max", "0.10",
            "--min-cluster-points", "20")  # fmt: skip
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if "segment.height_max_m (0.1 m)" in ln]
    # frames 0 and 1 (the same view): the 12 cm cylinder goes on above the 10 cm cap
    assert [ln.split(":")[1].strip() for ln in lines] == ["frame 0", "frame 1"]
    assert all("object(s) " in ln and "are cut there" in ln for ln in lines)
