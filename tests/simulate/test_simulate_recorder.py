"""The simulated MCAP: read by the real log reader, ground truth round trip, determinism, CLI."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from ecgrasp.errors import ArtifactError, ConfigError, LogReadError
from ecgrasp.io.log_reader import open_log
from ecgrasp.simulate import LAYOUT_NAMES, named_layout, random_layout, read_ground_truth
from ecgrasp.simulate.kinect import SD_INTRINSICS
from ecgrasp.simulate.recorder import EPOCH_NS, FRAME_PERIOD_NS, depth_to_16uc1, record_scene
from ecgrasp.simulate.render import cast_view, render_frame
from ecgrasp_cli.app import app

ECGRASP = str(Path(sys.executable).parent / "ecgrasp")
SAMPLE = Path(__file__).resolve().parents[2] / "sample_data" / "experiment3.mcap"


@pytest.fixture(scope="module")
def exp3_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("sim") / "exp3.mcap"
    summary = record_scene(named_layout("experiment3"), path, frames=2, seed=5)
    return path, summary


def test_the_real_reader_reads_the_simulated_log(exp3_log):
    path, summary = exp3_log
    scene = named_layout("experiment3")
    view = cast_view(scene)
    gen = np.random.default_rng([5, 1])
    expected = [render_frame(scene, view=view, rng=gen) for _ in range(2)]
    with open_log(path) as log:
        info = log.describe().to_dict()
        frames = list(log.frames())
        meta = log.metadata
    assert info["selected_by"] == "iai_kinect2 sd"
    assert info["frame_count"] == 2 and (info["width"], info["height"]) == (512, 424)
    assert info["color"]["encoding"] == "bgr8" and info["depth"]["encoding"] == "16UC1"
    assert meta["ecgrasp.scene"]["target"] == "apple"
    assert meta["ecgrasp.scene"]["layout"] == "experiment3"
    assert meta["ecgrasp.scene"]["seed"] == "5"
    for k, (fr, exp) in enumerate(zip(frames, expected, strict=True)):
        assert fr.log_time_ns == EPOCH_NS + k * FRAME_PERIOD_NS
        assert fr.intrinsics.fx == SD_INTRINSICS.fx and fr.intrinsics.cx == SD_INTRINSICS.cx
        assert fr.camera_frame_id == "kinect2_ir_optical_frame"
        np.testing.assert_allclose(fr.T_base_from_camera, scene.T_base_from_camera, atol=1e-9)
        assert np.array_equal(fr.color_rgb, exp.color_rgb)
        mm = depth_to_16uc1(exp.depth_m)
        got = np.nan_to_num(fr.depth_m, nan=0.0)
        np.testing.assert_allclose(got, mm / 1000.0, atol=1e-6)
    assert summary["size_bytes"] == os.path.getsize(path)
    assert oct(os.stat(path).st_mode & 0o077) != "0o0"  # not a private 0600 temp file


def test_ground_truth_round_trip(exp3_log):
    path, _ = exp3_log
    gt = read_ground_truth(path)
    scene = named_layout("experiment3")
    assert gt.scene.objects == scene.objects
    assert gt.scene.target_id == 1 and gt.metadata["target"] == "apple"
    np.testing.assert_array_equal(gt.scene.T_base_from_camera, scene.T_base_from_camera)
    assert len(gt.instance_masks) == 2
    view = cast_view(scene)
    for _t_ns, mask in gt.instance_masks:
        assert mask.dtype == np.uint16 and np.array_equal(mask, view.instance_mask)
    assert [t for t, _ in gt.instance_masks] == [EPOCH_NS, EPOCH_NS + FRAME_PERIOD_NS]
    objs = {o["label"]: o for o in gt.payload["objects"]}
    assert objs["cup"]["interferes"] and objs["box"]["interferes"]
    assert not objs["beverage"]["interferes"] and not objs["apple"]["interferes"]
    # base and table frames differ by the table height only
    for o in gt.payload["objects"]:
        dz = o["center_base_m"][2] - o["center_table_m"][2]
        assert dz == pytest.approx(-0.04)
        assert o["center_table_m"][2] == pytest.approx(o["height_m"] / 2)
    assert gt.payload["camera"]["frame_id"] == "kinect2_ir_optical_frame"
    assert gt.payload["workspace_base_m"] == gt.payload["workspace_table_m"]


def test_random_scene_round_trip_and_target_label(tmp_path):
    scene = random_layout(6, rng=11)
    path = tmp_path / "r.mcap"
    record_scene(scene, path, frames=1, seed=11)
    gt = read_ground_truth(path, masks=False)
    assert gt.scene.objects == scene.objects and gt.instance_masks == []
    assert gt.scene.target_id == scene.target_id
    assert gt.metadata["target"] == scene.target_label and gt.metadata["seed"] == "11"


def test_qhd_recording(tmp_path):
    path = tmp_path / "q.mcap"
    record_scene(named_layout("experiment1"), path, resolution="qhd")
    with open_log(path) as log:
        info = log.describe().to_dict()
        fr = next(iter(log.frames()))
    assert info["selected_by"] == "iai_kinect2 qhd"
    assert fr.color_rgb.shape == (540, 960, 3) and fr.intrinsics.fx == pytest.approx(540.686)
    assert fr.camera_frame_id == "kinect2_rgb_optical_frame"
    np.testing.assert_allclose(
        fr.T_base_from_camera, named_layout("experiment1").T_base_from_camera_for("qhd"), atol=1e-9
    )


def test_same_arguments_give_identical_bytes(tmp_path):
    a, b, c = tmp_path / "a.mcap", tmp_path / "b.mcap", tmp_path / "c.mcap"
    scene = named_layout("ring")
    record_scene(scene, a, frames=2, seed=3)
    record_scene(scene, b, frames=2, seed=3)
    record_scene(scene, c, frames=1, seed=4)
    assert a.read_bytes() == b.read_bytes()
    assert a.read_bytes() != c.read_bytes()


def test_record_errors(tmp_path, exp3_log):
    path, _ = exp3_log
    scene = named_layout("experiment3")
    with pytest.raises(ArtifactError, match="already exists; pass --overwrite"):
        record_scene(scene, path)
    with pytest.raises(ArtifactError, match="does not exist; create it first"):
        record_scene(scene, tmp_path / "nope" / "x.mcap")
    with pytest.raises(ConfigError, match="frames must be at least 1, got 0"):
        record_scene(scene, tmp_path / "x.mcap", frames=0)
    with pytest.raises(ConfigError, match="resolution must be one of sd, qhd, got 'hd'"):
        record_scene(scene, tmp_path / "x.mcap", resolution="hd")
    assert not (tmp_path / "x.mcap").exists()


def test_read_ground_truth_errors(tmp_path):
    with pytest.raises(LogReadError, match="does not exist or is not a file"):
        read_ground_truth(tmp_path / "missing.mcap")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap at all")
    with pytest.raises(LogReadError, match="is not a readable MCAP file"):
        read_ground_truth(junk)
    from ecgrasp.io.ros2_writer import Ros2McapWriter

    plain = tmp_path / "plain.mcap"
    with open(plain, "wb") as f, Ros2McapWriter(f) as w:
        w.write_camera_info("/kinect2/sd/camera_info", SD_INTRINSICS, t_ns=1, frame_id="x")
    with pytest.raises(LogReadError, match="has no /ecgrasp/ground_truth channel"):
        read_ground_truth(plain)


def test_cli_simulate_json_and_info(tmp_path):
    out = tmp_path / "s.mcap"
    r = subprocess.run(
        [ECGRASP, "simulate", "--random", "4", "--seed", "2", "-o", str(out), "--json"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["n_objects"] == 4 and d["seed"] == 2 and d["layout"] == "random"
    assert d["size_bytes"] == out.stat().st_size and len(d["timings_ms"]["frames"]) == 1
    assert read_ground_truth(out).scene.objects == random_layout(4, rng=2).objects
    r = subprocess.run([ECGRASP, "info", str(out), "--json"], capture_output=True, text=True)
    assert r.returncode == 0 and json.loads(r.stdout)["frame_count"] == 1
    # human output, then refusing to overwrite
    r = CliRunner().invoke(
        app, ["simulate", "--layout", "touching", "-o", str(tmp_path / "t.mcap")]
    )
    assert r.exit_code == 0 and "touching" in r.stdout and "target apple (id 1)" in r.stdout
    r = subprocess.run(
        [ECGRASP, "simulate", "--layout", "touching", "-o", str(tmp_path / "t.mcap")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 1 and "already exists; pass --overwrite" in r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["--layout", "experiment1", "--random", "3"],
            "give exactly one of --layout NAME or --random N",
        ),
        ([], "give exactly one of --layout NAME or --random N"),
        (["--layout", "kitchen"], "unknown layout 'kitchen'"),
        (["--random", "0"], "Invalid value for '--random'"),
        (["--layout", "ring", "--resolution", "hd"], "'hd' is not one of"),
    ],
)
def test_cli_usage_errors(tmp_path, args, message):
    r = subprocess.run(
        [ECGRASP, "simulate", "-o", str(tmp_path / "u.mcap"), *args], capture_output=True, text=True
    )
    assert r.returncode == 2, r.stderr
    assert message in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "u.mcap").exists()


def test_cli_layout_list_matches_the_library():
    from ecgrasp_cli.commands_simulate import _LAYOUTS

    assert _LAYOUTS == LAYOUT_NAMES


def _writer_library(path) -> str:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return make_reader(f).get_header().library


def _messages(path) -> list[tuple[str, int, bytes]]:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        reader = make_reader(f)
        msgs = [(ch.topic, m.log_time, bytes(m.data)) for _, ch, m in reader.iter_messages()]
        meta = [(r.name, dict(r.metadata)) for r in reader.iter_metadata()]
    return [*msgs, *((n, 0, repr(sorted(d.items())).encode()) for n, d in meta)]


def test_sample_data_regenerates_byte_identical(tmp_path):
    """sample_data/experiment3.mcap is `make sample-data`; regenerate with that if this fails."""
    out = tmp_path / "experiment3.mcap"
    r = subprocess.run(
        [ECGRASP, "simulate", "--layout", "experiment3", "--frames", "3", "-o", str(out)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    assert SAMPLE.stat().st_size <= 5_000_000
    if _writer_library(out) == _writer_library(SAMPLE):
        assert out.read_bytes() == SAMPLE.read_bytes(), (
            "run `make sample-data` and commit the result"
        )
    else:
        # another mcap release (make test-latest) writes its own name and may chunk
        # differently: the content must still be the same, message for message
        assert _messages(out) == _messages(SAMPLE), "run `make sample-data` and commit the result"
    gt = read_ground_truth(SAMPLE)
    assert len(gt.instance_masks) == 3 and gt.metadata["target"] == "apple"
    cup = next(o for o in gt.scene.objects if o.label == "cup")
    assert math.dist(cup.center_xy_table_m, gt.scene.target.center_xy_table_m) < 0.15
