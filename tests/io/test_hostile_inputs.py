"""Hostile inputs (issue 20): streams that would block, links out of a bag, YAML that expands,
cameras that are no cameras, strings that forge terminal lines. Each is one clear line."""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import rgbd_logs as logs

from ecgrasp.batch import scan_inputs
from ecgrasp.camera import CameraIntrinsics, intrinsics_problem
from ecgrasp.errors import ConfigError, LogReadError
from ecgrasp.io.input_path import check_input_path
from ecgrasp.io.log_reader import open_log
from ecgrasp.io.mcap_source import rosbag2_files
from ecgrasp.io.structured_text import load_json, load_yaml
from ecgrasp.viz.view import source_log_of

ECGRASP = str(Path(sys.executable).parent / "ecgrasp")


def _fifo(path: Path) -> Path:
    os.mkfifo(path)
    return path


@pytest.mark.parametrize(
    "command", [["info"], ["segment", "-o", "seg.mcap"], ["place"], ["detect", "-o", "d.mcap"]]
)
def test_a_fifo_is_refused_at_once_not_read(tmp_path, command):
    fifo = _fifo(tmp_path / "log.mcap")
    r = subprocess.run(
        [ECGRASP, command[0], str(fifo), *command[1:]],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=tmp_path,
    )
    assert r.returncode == 1
    assert r.stderr == f"error: log {fifo} is a named pipe (FIFO), not a file ecgrasp can " + (
        "read; pass a .mcap file, a rosbag2 directory or a ROS 1 .bag file\n"
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.mcap"]  # nothing written


def test_devices_sockets_and_link_loops_are_named(tmp_path):
    with pytest.raises(LogReadError, match="is a character device"):
        check_input_path("/dev/null")
    (tmp_path / "a").symlink_to(tmp_path / "b")
    (tmp_path / "b").symlink_to(tmp_path / "a")
    with pytest.raises(LogReadError, match="is a loop of symbolic links"):
        open_log(tmp_path / "a")
    link = tmp_path / "random.mcap"
    link.symlink_to("/dev/urandom")
    with pytest.raises(LogReadError, match=r"random\.mcap is a character device"):
        open_log(link)
    with pytest.raises(LogReadError, match="does not exist"):
        check_input_path(tmp_path / "nope.mcap")


def test_a_directory_of_logs_lists_what_it_skips(tmp_path):
    logs.write_rgbd_log(tmp_path / "good.mcap", n_frames=1)
    _fifo(tmp_path / "pipe.mcap")
    (tmp_path / "dangling.bag").symlink_to(tmp_path / "gone.bag")
    (tmp_path / "loop.mcap").symlink_to(tmp_path / "loop.mcap")
    (tmp_path / "dir.mcap").mkdir()
    (tmp_path / "notes.txt").write_text("not a log")
    found = scan_inputs([tmp_path])
    assert [p.name for p in found.logs] == ["good.mcap"]
    assert {p.name: why for p, why in found.skipped} == {
        "dangling.bag": "a broken link",
        "dir.mcap": "a directory without metadata.yaml",
        "loop.mcap": "a link loop",
        "pipe.mcap": "a named pipe (FIFO)",
    }


def test_batch_prints_the_skipped_entries(tmp_path):
    src = tmp_path / "in"
    src.mkdir()
    _fifo(src / "pipe.mcap")
    r = subprocess.run([ECGRASP, "place", str(src)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 1
    assert r.stderr == (
        f"error: {src} is a directory with no .mcap/.bag logs or rosbag2 bags in it "
        "(skipped: pipe.mcap, a named pipe (FIFO))\n"
    )
    logs.write_rgbd_log(src / "a.mcap", n_frames=1)
    r = subprocess.run(
        [ECGRASP, "place", str(src), "--no-detect", "-o", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert f"warning: skipped {src / 'pipe.mcap'}: a named pipe (FIFO)" in r.stderr
    assert "(1 entries skipped, listed above)" in r.stderr
    assert "1 logs: " in r.stderr  # the one log ran (a 32 x 24 frame has no table: an error)


def test_the_viewer_passes_over_a_recorded_log_that_is_a_fifo(tmp_path):
    fifo = _fifo(tmp_path / "log.mcap")
    assert source_log_of([], {"source": {"log": str(fifo)}}) is None
    real = tmp_path / "real.mcap"
    logs.write_rgbd_log(real, n_frames=1)
    assert source_log_of([], {"source": {"log": str(real)}}) == real


def _bag(tmp_path: Path, files: list[str], extra: str = "") -> Path:
    bag = tmp_path / "bag"
    bag.mkdir()
    logs.write_rgbd_log(bag / "bag_0.mcap", n_frames=1)
    listed = "\n".join(f"    - {f}" for f in files)
    (bag / "metadata.yaml").write_text(
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n"
        f"  relative_file_paths:\n{listed}\n{extra}"
    )
    return bag


@pytest.mark.parametrize("rel", ["../outside.mcap", "/etc/passwd", "sub/../../x.mcap"])
def test_bag_paths_must_stay_inside_the_bag(tmp_path, rel):
    (tmp_path / "outside.mcap").write_bytes(b"")
    bag = _bag(tmp_path, [rel])
    with pytest.raises(LogReadError, match="not inside the bag directory"):
        rosbag2_files(bag)


def test_a_bag_file_linked_out_of_the_bag_is_refused(tmp_path):
    logs.write_rgbd_log(tmp_path / "elsewhere.mcap", n_frames=1)
    bag = _bag(tmp_path, ["link.mcap"])
    (bag / "link.mcap").symlink_to(tmp_path / "elsewhere.mcap")
    with pytest.raises(LogReadError, match="leads out of the bag directory"):
        open_log(bag)


def test_a_proper_bag_still_reads(tmp_path):
    bag = _bag(tmp_path, ["bag_0.mcap"])
    with open_log(bag) as log:
        assert log.describe().frame_count == 1


def test_yaml_aliases_that_expand_are_refused_quickly(tmp_path):
    # 12 levels of 12 aliases each: 12**12 strings once expanded, in under 1 kB
    names = "abcdefghijkl"
    laughs = '  a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n'
    for prev, name in itertools.pairwise(names):
        laughs += f"  {name}: &{name} [{', '.join([f'*{prev}'] * 12)}]\n"
    bag = _bag(tmp_path, ["bag_0.mcap"], extra=laughs)
    with pytest.raises(LogReadError) as err:
        open_log(bag)
    msg = str(err.value)
    assert "more than 100 YAML aliases" in msg and len(msg) < 300 and "\n" not in msg
    with pytest.raises(ConfigError, match="nests deeper than 64"):
        load_yaml("[" * 100 + "]" * 100, error=ConfigError, what="x")
    assert load_yaml("a: &x 1\nb: *x\n", error=ConfigError, what="x") == {"a": 1, "b": 1}


def test_json_nested_too_deep_is_one_error():
    with pytest.raises(ConfigError, match="nests too deeply"):
        load_json("[" * 100_000 + "]" * 100_000, error=ConfigError, what="scene metadata")
    assert load_json('{"a": [1]}', error=ConfigError, what="x") == {"a": [1]}


def _K(**kw) -> CameraIntrinsics:
    return dataclasses.replace(CameraIntrinsics(640, 480, 600.0, 600.0, 319.5, 239.5), **kw)


@pytest.mark.parametrize(
    "change,named",
    [
        ({"fx": -600.0}, "fx = -600"),
        ({"fy": 0.0}, "fy = 0"),
        ({"fx": math.nan}, "fx = nan"),
        ({"fy": math.inf}, "fy = inf"),
        ({"cx": 1e9}, "cx = 1e+09"),
        ({"cy": -500.0}, "cy = -500"),
        ({"cx": math.nan}, "cx = nan"),
        ({"width": 0}, "width = 0"),
        ({"height": 100_000}, "height = 100000"),
        ({"distortion": (0.1, math.nan)}, "distortion has the non-finite value nan"),
    ],
)
def test_intrinsics_that_are_no_camera_are_named(change, named):
    assert named in intrinsics_problem(_K(**change))


def test_reasonable_intrinsics_pass():
    assert intrinsics_problem(_K()) is None
    assert intrinsics_problem(_K(cx=-100.0, cy=700.0)) is None  # an off-centre crop
    assert intrinsics_problem(_K(distortion=(0.1, -0.2, 0.0, 0.0, 0.01))) is None


@pytest.mark.parametrize(
    "change,named", [({"fx": -30.0}, "fx = -30"), ({"fy": 0.0}, "fy = 0"), ({"cx": 1e6}, "cx")]
)
def test_a_log_with_a_bad_camera_info_is_one_line_naming_the_field(tmp_path, change, named):
    path = tmp_path / "log.mcap"
    logs.write_rgbd_log(path, n_frames=1, camera=dataclasses.replace(logs.intrinsics(), **change))
    with pytest.raises(LogReadError) as err:
        open_log(path)
    assert "are not a camera" in str(err.value) and named in str(err.value)


def test_non_finite_tf_static_is_refused(tmp_path):
    T = np.eye(4)
    T[0, 3] = np.nan
    path = tmp_path / "log.mcap"
    logs.write_rgbd_log(path, n_frames=1, tf=[("base_link", "camera_color_optical_frame", T)])
    with pytest.raises(LogReadError, match=r"/tf_static.*non-finite"):
        open_log(path)


def test_strings_from_input_cannot_forge_terminal_lines(tmp_path):
    from ecgrasp_cli.output import one_line

    assert one_line("cup\nerror: forged\x1b[2J\u202e") == "cup\\nerror: forged\\x1b[2J\\u202e"
    assert one_line("tasse à café") == "tasse à café"
    bad = tmp_path / "a\nerror: forged.mcap"
    r = subprocess.run([ECGRASP, "info", str(bad)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 1
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("error: log ")
    assert "\\nerror: forged.mcap does not exist" in r.stderr


def _compressed_log(path: Path, width: int, height: int) -> None:
    """A log whose colour is a PNG of width x height (all black: a few kB however large)."""
    import cv2

    ok, png = cv2.imencode(".png", np.zeros((height, width, 3), np.uint8))
    assert ok
    K = logs.intrinsics(32, 24)
    fid = "camera_color_optical_frame"
    color_t, depth_t, info_t = logs.REALSENSE
    with logs.writer("mcap", path) as w:
        t = logs.T0
        w.write(
            color_t, logs.COMPRESSED, logs.compressed_fields(png, "png", t_ns=t, frame_id=fid), t
        )
        w.write(info_t, logs.INFO, logs.camera_info_fields(K, t_ns=t, frame_id=fid), t)
        _, depth = logs.scene(32, 24)
        w.write(depth_t, logs.IMAGE, logs.image_fields(depth, "16UC1", t_ns=t, frame_id=fid), t)


def test_a_small_log_of_huge_compressed_images_is_refused_from_its_headers(tmp_path):
    path = tmp_path / "bomb.mcap"
    _compressed_log(path, 8192, 6144)  # 50.3 Mpx in a log of some 200 kB
    assert path.stat().st_size < 2**20
    import resource

    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with pytest.raises(LogReadError) as err:
        open_log(path)
    assert "8192x6144 = 50.3 Mpx, over the per-image budget of 13.5 Mpx" in str(err.value)
    assert "max_image_pixels" in str(err.value)
    grown_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
    assert grown_kb < 200_000  # nothing of the 167 MB image was decoded
    with open_log(path, max_image_pixels=60_000_000) as log:  # the budget is the user's
        assert log.describe().color.width == 8192


def test_a_later_frame_larger_than_the_first_is_refused_before_decoding():
    import cv2

    from ecgrasp.io.image_codec import decode_compressed

    _, png = cv2.imencode(".png", np.zeros((600, 800, 3), np.uint8))
    with pytest.raises(LogReadError, match="is 800x600 but the first one was 64x48"):
        decode_compressed(format="png", data=png.tobytes(), role="color", expect_size=(64, 48))


def test_jobs_are_lowered_to_the_memory_budget():
    from ecgrasp.batch import workers_within_budget

    assert workers_within_budget(2, max_image_pixels=13_500_000, budget_gb=64) == (2, None)
    n, why = workers_within_budget(8, max_image_pixels=13_500_000, budget_gb=4.0)
    assert n == 2  # 1.34 GB a worker
    assert why.startswith("--jobs 8 would need up to 10.7 GB (1.34 GB a worker")
    assert "running 2 at a time within the memory budget of 4.0 GB" in why
    assert workers_within_budget(8, max_image_pixels=300_000, budget_gb=1.0)[0] == 4
    assert workers_within_budget(3, max_image_pixels=13_500_000, budget_gb=0.5)[0] == 1
    with pytest.raises(ConfigError, match="memory_budget_gb must be > 0"):
        workers_within_budget(2, max_image_pixels=1, budget_gb=0.0)


def test_messages_name_the_right_cause(tmp_path):
    from ecgrasp.detect.detector import load_detector
    from ecgrasp.errors import DetectorError

    det = load_detector()
    with pytest.raises(DetectorError, match="the colour image is 1x1: too small to detect"):
        det.detect(np.zeros((1, 1, 3), np.uint8))
    # a log cut before its camera info: the cut is the cause, not a missing topic
    full = tmp_path / "full.mcap"
    fid = "camera_color_optical_frame"
    color_t, depth_t, info_t = logs.REALSENSE
    rgb, depth = logs.scene(32, 24)
    with logs.writer("mcap", full, compression="none", chunk_size=1) as w:
        t = logs.T0
        w.write(color_t, logs.IMAGE, logs.image_fields(rgb, "rgb8", t_ns=t, frame_id=fid), t)
        w.write(depth_t, logs.IMAGE, logs.image_fields(depth, "16UC1", t_ns=t, frame_id=fid), t)
        K = logs.intrinsics()
        w.write(info_t, logs.INFO, logs.camera_info_fields(K, t_ns=t, frame_id=fid), t)
    data = full.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: data.index(b"/camera/color/camera_info") - 1])
    with pytest.raises(LogReadError) as err:
        open_log(cut)
    assert "is truncated or damaged" in str(err.value)
    assert "before any camera_info for /camera/aligned_depth_to_color" in str(err.value)


def test_negative_header_stamps_pair_by_record_time(tmp_path):
    path = tmp_path / "neg.mcap"
    fid = "camera_color_optical_frame"
    color_t, depth_t, info_t = logs.REALSENSE
    rgb, depth = logs.scene(32, 24)
    with logs.writer("mcap", path) as w:
        t = logs.T0
        for topic, arr, enc in ((color_t, rgb, "rgb8"), (depth_t, depth, "16UC1")):
            f = logs.image_fields(arr, enc, t_ns=t, frame_id=fid)
            f["header"]["stamp"] = {"sec": -5, "nanosec": 0}
            w.write(topic, logs.IMAGE, f, t)
        w.write(
            info_t, logs.INFO, logs.camera_info_fields(logs.intrinsics(), t_ns=t, frame_id=fid), t
        )
    with open_log(path) as log:
        (frame,) = log.frames()
        warnings = log.warnings
    assert frame.log_time_ns == logs.T0
    assert any(
        "are negative (before 1970): paired by the log's record times" in w for w in warnings
    )


def test_an_endless_configuration_stream_is_read_no_further():
    r = subprocess.run(
        [ECGRASP, "config", "--config", "/dev/zero"], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 1
    assert (
        r.stderr == "error: configuration file /dev/zero is over 1 MiB; that is no configuration\n"
    )
