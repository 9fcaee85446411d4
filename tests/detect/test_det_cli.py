"""``ecgrasp detect`` and ``ecgrasp detector`` end to end (CliRunner on ecgrasp_cli.app.app)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import shared_data
from detect_logs import load_reference_image, write_log
from typer.testing import CliRunner

from ecgrasp.detect.postprocess import box_iou
from ecgrasp_cli.app import app

runner = CliRunner()


@pytest.fixture(scope="module")
def plain_log(tmp_path_factory):
    """Two frames of grey noise the size of coffee.png (600x400) over the synthetic table: for
    the options and errors, which need a log but no cup (no shared data)."""
    img = np.random.default_rng(0).integers(100, 140, (400, 600, 3)).astype(np.uint8)
    p = tmp_path_factory.mktemp("plain") / "plain.mcap"
    return write_log(p, [img, img])


@pytest.fixture(scope="module")
def coffee_log(tmp_path_factory):
    """coffee.png and its mirror image (tests using it are marked ``realdata("reference/
    detector")``)."""
    img = load_reference_image("coffee.png")
    p = tmp_path_factory.mktemp("log") / "coffee.mcap"
    return write_log(p, [img, img[:, ::-1].copy()])


@pytest.fixture(scope="module")
def detected(coffee_log, tmp_path_factory):
    out = tmp_path_factory.mktemp("det") / "det.mcap"
    r = runner.invoke(app, ["detect", str(coffee_log), "-o", str(out), "--roi", "full", "--json"])
    assert r.exit_code == 0, r.output
    return out, json.loads(r.stdout)


@pytest.mark.realdata("reference/detector")
def test_detect_finds_the_cup_in_every_frame(detected):
    from ecgrasp.io.artifact import read_artifact

    out, summary = detected
    assert summary["frame_count"] == 2
    art = read_artifact(out, expect_stage="detect")
    assert [f.index for f in art.frames] == [0, 1]
    for k, fr in enumerate(art.frames):
        t = fr.tables["detections"]
        assert t["box_xyxy_px"].dtype == np.float32 and t["box_xyxy_px"].shape[1] == 4
        assert t["coco_id"].dtype == np.int32 and t["score"].dtype == np.float32
        i = list(t["label"]).index("cup")
        box = t["box_xyxy_px"][i].astype(float)
        if k == 0:
            assert abs(float(t["score"][i]) - 0.962) < 0.01
            np.testing.assert_allclose(box, [173, 21, 413, 249], atol=4)
        else:  # frame 1 is mirrored: the cup is found at the mirrored place (the network is
            # not exactly mirror-symmetric, hence IoU rather than equality)
            assert float(t["score"][i]) > 0.9
            assert box_iou(np.array([600 - 413, 21, 600 - 173, 249.0]), box[None])[0] > 0.9
        assert "dining table" not in set(t["label"])  # excluded by default (0.78 on frame 0)
        assert fr.meta["image_width"] == 600 and fr.meta["image_height"] == 400
        assert fr.meta["status"] == "ok" and "total" in fr.meta["timings_ms"]
    assert art.provenance["stage"] == "detect"
    assert art.provenance["parameters"]["roi"] == "full"
    assert len(art.provenance["source_frames"]) == 2


@pytest.mark.realdata("reference/detector")
def test_detect_writes_image_annotations(detected):
    from mcap.reader import make_reader

    out, _ = detected
    with open(out, "rb") as f:
        msgs = list(make_reader(f).iter_messages(topics=["/ecgrasp/detect/annotations"]))
    assert len(msgs) == 2
    schema, _, msg = msgs[0]
    assert schema.name == "foxglove.ImageAnnotations"
    payload = json.loads(msg.data)
    texts = [t["text"] for t in payload["texts"]]
    assert any(t.startswith("cup 0.9") for t in texts)
    assert all(len(p["points"]) == 4 and p["type"] == 2 for p in payload["points"])


@pytest.mark.realdata("reference/detector")
def test_classes_filter_and_npz_output(coffee_log, tmp_path):
    from ecgrasp.io.artifact import read_artifact

    out = tmp_path / "cups.npz"
    r = runner.invoke(
        app, ["detect", str(coffee_log), "-o", str(out), "--classes", "cup", "--roi", "full"]
    )
    assert r.exit_code == 0, r.output
    art = read_artifact(out)
    for fr in art.frames:
        assert set(fr.tables["detections"]["label"]) == {"cup"}


def test_zero_detections_are_zero_length_columns(plain_log, tmp_path):
    from ecgrasp.io.artifact import read_artifact

    out = tmp_path / "none.npz"
    r = runner.invoke(
        app, ["detect", str(plain_log), "-o", str(out), "--classes", "apple", "--roi", "full"]
    )
    assert r.exit_code == 0, r.output
    t = read_artifact(out).frames[0].tables["detections"]
    assert t["box_xyxy_px"].shape == (0, 4) and t["score"].shape == (0,)
    assert t["coco_id"].dtype == np.int32


def test_roi_table_crops_to_the_table(plain_log, tmp_path):
    from ecgrasp.io.artifact import read_artifact

    out = tmp_path / "table.mcap"
    r = runner.invoke(app, ["detect", str(plain_log), "-o", str(out), "--frames", "0"])
    assert r.exit_code == 0, r.output
    fr = read_artifact(out).frames[0]
    assert fr.meta["roi"] == "table" and fr.meta["reason"] is None
    x0, y0, x1, y1 = fr.meta["crops_xyxy_px"][0]
    assert 20 < x0 < 60 and 120 < y0 < 150 and 540 < x1 < 580 and y1 == 400


def test_existing_output_needs_overwrite(plain_log, tmp_path):
    out = tmp_path / "det.mcap"
    out.write_bytes(b"")
    r = runner.invoke(app, ["detect", str(plain_log), "-o", str(out)])
    assert r.exit_code == 1
    assert "already exists; pass --overwrite" in str(r.exception)


def test_unknown_class_is_named(plain_log, tmp_path):
    r = runner.invoke(app, ["detect", str(plain_log), "-o", str(tmp_path / "x.mcap"),
                            "--classes", "cups"])  # fmt: skip
    assert "class 'cups' is not one the detector knows (did you mean cup?)" in str(r.exception)
    assert not (tmp_path / "x.mcap").exists()


def test_bad_roi_is_a_usage_error(plain_log, tmp_path):
    r = runner.invoke(app, ["detect", str(plain_log), "-o", str(tmp_path / "x.mcap"),
                            "--roi", "middle"])  # fmt: skip
    assert r.exit_code == 2


def test_missing_weights_is_a_usage_error(plain_log, tmp_path):
    r = runner.invoke(app, ["detect", str(plain_log), "-o", str(tmp_path / "x.mcap"),
                            "--weights", str(tmp_path / "w.pt")])  # fmt: skip
    assert r.exit_code == 2 and "does not exist" in r.output


def test_corrupt_weights_via_subprocess_give_one_line(plain_log, tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"garbage")
    exe = Path(sys.executable).parent / "ecgrasp"
    p = subprocess.run(
        [
            str(exe),
            "detect",
            str(plain_log),
            "-o",
            str(tmp_path / "x.mcap"),
            "--weights",
            str(bad),
        ],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 1
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: cannot read detector weights")
    assert "sha256" in lines[0] and "Traceback" not in p.stderr


def test_detector_info_lists_coco_classes():
    r = runner.invoke(app, ["detector", "info", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["num_classes"] == 90 and len(d["classes"]) == 80
    names = {c["name"]: c["coco_id"] for c in d["classes"]}
    assert names["apple"] == 53 and names["cup"] == 47 and names["bottle"] == 44


def test_detector_convert_rejects_a_foreign_package(tmp_path):
    pkg = tmp_path / "x.tgz"
    pkg.write_bytes(b"not a tarball")
    r = runner.invoke(
        app, ["detector", "convert", "--package", str(pkg), "-o", str(tmp_path / "w.pt")]
    )
    assert r.exit_code == 1 and "has integrity sha512-" in str(r.exception)


@pytest.mark.realdata("realdata", "reference/detector")
def test_real_ros2_log_frame_matches_the_reference(tmp_path, reference_detections):
    """The rosbag2 of the uois frames (pixels identical to the .npy stills), end to end."""
    from ecgrasp.io.artifact import read_artifact

    log = shared_data.ROS2_LOG
    out = tmp_path / "real.npz"
    r = runner.invoke(
        app,
        [
            "detect",
            str(log),
            "-o",
            str(out),
            "--frames",
            "0",
            "--roi",
            "full",
            "--score",
            "0.3",
            "--exclude",
            "",
        ],
    )
    assert r.exit_code == 0, r.output
    t = read_artifact(out).frames[0].tables["detections"]
    ref = reference_detections["uois/image_0000.npy"]
    assert sorted(t["label"]) == sorted(d["label"] for d in ref)
    np.testing.assert_allclose(np.sort(t["score"]), np.sort([d["score"] for d in ref]), atol=0.01)


def test_unknown_excluded_class_is_named(plain_log, tmp_path):
    r = runner.invoke(app, ["detect", str(plain_log), "-o", str(tmp_path / "x.mcap"),
                            "--exclude", "tables"])  # fmt: skip
    assert r.exit_code == 1 and "class 'tables' is not one the detector knows" in str(r.exception)
