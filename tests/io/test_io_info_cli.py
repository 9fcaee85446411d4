"""``ecgrasp info`` end to end: real logs, --json, and one test per bad-input message."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import rgbd_logs as logs
import shared_data

from ecgrasp.errors import LogReadError
from ecgrasp.io.log_reader import open_log

ROOT = Path(__file__).resolve().parents[2]
ECGRASP = str(Path(sys.executable).parent / "ecgrasp")


def run(args: list[str], capsys, monkeypatch) -> tuple[int, str, str]:
    """Run the console entry point in-process; returns (exit code, stdout, stderr)."""
    from ecgrasp_cli import app as app_module

    monkeypatch.setattr(sys, "argv", ["ecgrasp", *map(str, args)])
    code = 0
    try:
        app_module.main()
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    out = capsys.readouterr()
    return code, out.out, out.err


def assert_error(result: tuple[int, str, str], fragment: str) -> None:
    code, out, err = result
    assert code == 1, (code, out, err)
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert fragment in lines[0], lines[0]
    assert "Traceback" not in err


# -- real logs (the done-when) ---------------------------------------------------------


@pytest.mark.realdata
@pytest.mark.parametrize("name", ["uois_rgbd_ros2", "uois_rgbd_ros1.bag"])
def test_info_json_on_the_real_logs(name):
    r = subprocess.run(
        [ECGRASP, "info", str(shared_data.ROS / name), "--json"],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)  # only JSON on stdout
    assert d["frame_count"] == 9
    assert (d["width"], d["height"]) == (640, 480)
    assert (d["color"]["encoding"], d["depth"]["encoding"]) == ("rgb8", "16UC1")
    assert d["intrinsics"]["fx"] == pytest.approx(612.9, abs=0.05)
    assert d["has_extrinsics"] is False
    assert d["time_span"]["duration_s"] == pytest.approx(8.0, abs=1e-6)
    assert d["format"] == ("ros1" if name.endswith(".bag") else "rosbag2")


@pytest.mark.realdata
def test_info_human_output_is_short(capsys, monkeypatch):
    code, out, err = run(["info", shared_data.ROS2_LOG], capsys, monkeypatch)
    assert code == 0 and err == ""
    lines = out.splitlines()
    assert len(lines) <= 10
    assert "9 x 640x480" in lines[1]
    assert "fx 612.937" in out and "rgb8" in out and "16UC1" in out
    assert "extrinsics  none" in out


def test_info_reports_tf_extrinsics_and_metadata(tmp_path, capsys, monkeypatch):
    path = tmp_path / "log.mcap"
    T = np.eye(4)
    T[:3, 3] = [0.1, -0.2, 0.8]
    logs.write_rgbd_log(path, frame_id="cam", tf=[("base_link", "cam", T)])
    code, out, _ = run(["info", path, "--json"], capsys, monkeypatch)
    d = json.loads(out)
    assert code == 0 and d["has_extrinsics"] is True
    assert d["extrinsics"]["base_frame"] == "base_link"
    assert np.allclose(np.array(d["extrinsics"]["T_base_from_camera"]), T)
    code, out, _ = run(["info", path], capsys, monkeypatch)
    assert "extrinsics  tf_static: base_link <- cam  t = (0.100, -0.200, 0.800) m" in out


# -- truncated / damaged logs ------------------------------------------------------------------


def _chunked_log(path: Path, n: int = 6) -> list:
    # One message per chunk, uncompressed: the file can be cut between frames.
    return logs.write_rgbd_log(path, n_frames=n, compression="none", chunk_size=1)


def test_truncated_mcap_yields_the_frames_before_the_damage(tmp_path, capsys, monkeypatch):
    full = tmp_path / "full.mcap"
    truth = _chunked_log(full)
    data = full.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    with open_log(cut) as log:
        frames = list(log.frames())
        warnings = list(log.warnings)
    assert 1 <= len(frames) < 6
    for f in frames:
        np.testing.assert_array_equal(f.color_rgb, truth[f.index][0])
    assert any(
        "is truncated or damaged" in w and f"the {len(frames)} frames" in w for w in warnings
    )

    code, out, err = run(["info", cut, "--json"], capsys, monkeypatch)
    assert code == 0
    assert json.loads(out)["frame_count"] == len(frames)
    code, out, err = run(["info", cut], capsys, monkeypatch)
    assert code == 0 and "warning: " in err and "is truncated or damaged" in err


def test_damaged_chunk_in_an_indexed_mcap_is_skipped_and_the_rest_read(tmp_path):
    path = tmp_path / "log.mcap"
    truth = _chunked_log(path)
    data = bytearray(path.read_bytes())
    # Flip bytes inside the 4th colour image's pixels: its chunk CRC no longer matches.
    rgb3 = logs.encode_color(truth[3][0], "rgb8").tobytes()
    at = bytes(data).index(rgb3[:64])
    data[at + 10 : at + 20] = bytes(10)
    path.write_bytes(bytes(data))
    with open_log(path) as log:
        frames = list(log.frames())
        warnings = log.warnings
    # the frames of every intact chunk: all but the 4th (its depth is left without a partner)
    assert len(frames) == 5
    for f, k in zip(frames, [0, 1, 2, 4, 5], strict=True):
        np.testing.assert_array_equal(f.color_rgb, truth[k][0])
        np.testing.assert_array_equal(f.depth_m, logs.expected_depth_m(truth[k][1]))
    assert any("1 damaged chunk(s), skipped" in w and "CRCValidationError" in w for w in warnings)
    assert "0 colour and 1 depth images had no partner within 20 ms and are skipped" in warnings


def test_truncated_mcap_with_nothing_readable(tmp_path, capsys, monkeypatch):
    full = tmp_path / "full.mcap"
    logs.write_rgbd_log(full)  # one chunk holds everything
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(full.read_bytes()[:300])
    assert_error(
        run(["info", cut], capsys, monkeypatch),
        "is truncated or damaged before its first complete message",
    )


def test_corrupt_mcap(tmp_path, capsys, monkeypatch):
    p = tmp_path / "noise.mcap"
    p.write_bytes(np.random.default_rng(0).bytes(5000))
    assert_error(run(["info", p], capsys, monkeypatch), "is not an MCAP file")


def test_corrupt_bag(tmp_path, capsys, monkeypatch):
    p = tmp_path / "noise.bag"
    p.write_bytes(np.random.default_rng(1).bytes(5000))
    assert_error(run(["info", p], capsys, monkeypatch), "is not a ROS 1 bag")


def test_bag_with_valid_magic_but_garbage(tmp_path, capsys, monkeypatch):
    p = tmp_path / "garbage.bag"
    p.write_bytes(b"#ROSBAG V2.0\n" + np.random.default_rng(2).bytes(5000))
    assert_error(run(["info", p], capsys, monkeypatch), "is not a readable ROS 1 bag")


def test_truncated_bag(tmp_path, capsys, monkeypatch):
    full = tmp_path / "full.bag"
    logs.write_rgbd_log(full, fmt="ros1")
    cut = tmp_path / "cut.bag"
    data = full.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    assert_error(run(["info", cut], capsys, monkeypatch), "rosbag reindex")


def test_unknown_file_format(tmp_path, capsys, monkeypatch):
    p = tmp_path / "log.dat"
    p.write_bytes(b"hello world, not a log")
    assert_error(run(["info", p], capsys, monkeypatch), "is neither an MCAP file nor a ROS 1 bag")


def test_zero_byte_file(tmp_path, capsys, monkeypatch):
    p = tmp_path / "empty.mcap"
    p.write_bytes(b"")
    assert_error(run(["info", p], capsys, monkeypatch), "is empty (0 bytes)")


# -- paths -------------------------------------------------------------------------------------


def test_nonexistent_path(tmp_path, capsys, monkeypatch):
    assert_error(run(["info", tmp_path / "nope.mcap"], capsys, monkeypatch), "does not exist")


def test_directory_without_metadata_yaml(tmp_path, capsys, monkeypatch):
    (tmp_path / "bag").mkdir()
    assert_error(
        run(["info", tmp_path / "bag"], capsys, monkeypatch),
        "is a directory without metadata.yaml",
    )


def test_rosbag2_sqlite_storage_is_refused(tmp_path, capsys, monkeypatch):
    d = tmp_path / "bag"
    d.mkdir()
    (d / "metadata.yaml").write_text(
        "rosbag2_bagfile_information:\n  storage_identifier: sqlite3\n"
        "  relative_file_paths: [bag_0.db3]\n"
    )
    assert_error(run(["info", d], capsys, monkeypatch), "uses rosbag2 storage 'sqlite3'")


# -- content problems --------------------------------------------------------------------------


def test_empty_log(tmp_path, capsys, monkeypatch):
    p = tmp_path / "empty.mcap"
    with logs.McapLog(p):
        pass
    assert_error(run(["info", p], capsys, monkeypatch), "is an empty log: it contains no messages")


def test_empty_bag(tmp_path, capsys, monkeypatch):
    p = tmp_path / "empty.bag"
    with logs.Ros1Log(p):
        pass
    assert_error(run(["info", p], capsys, monkeypatch), "is an empty log: it contains no messages")


def test_no_depth_stream_lists_the_image_topics(tmp_path, capsys, monkeypatch):
    p = tmp_path / "log.mcap"
    rgb, _ = logs.scene()
    with logs.McapLog(p) as w:
        w.write(
            "/cam/image",
            logs.IMAGE,
            logs.image_fields(rgb, "rgb8", t_ns=logs.T0, frame_id="c"),
            logs.T0,
        )
        w.write(
            "/cam/ir",
            logs.IMAGE,
            logs.image_fields(rgb[:, :, 0], "mono8", t_ns=logs.T0, frame_id="c"),
            logs.T0,
        )
    assert_error(
        run(["info", p], capsys, monkeypatch),
        "has no depth image stream (image topics found: /cam/image, /cam/ir)",
    )


def test_unknown_encoding(tmp_path, capsys, monkeypatch):
    p = tmp_path / "log.mcap"
    rgb, d = logs.scene()
    with logs.McapLog(p) as w:
        w.write(
            logs.REALSENSE[0],
            logs.IMAGE,
            logs.image_fields(rgb[:, :, :2], "yuv422", t_ns=logs.T0, frame_id="c"),
            logs.T0,
        )
        w.write(
            logs.REALSENSE[1],
            logs.IMAGE,
            logs.image_fields(d, "16UC1", t_ns=logs.T0, frame_id="c"),
            logs.T0,
        )
        w.write(
            logs.REALSENSE[2],
            logs.INFO,
            logs.camera_info_fields(logs.intrinsics(), t_ns=logs.T0, frame_id="c"),
            logs.T0,
        )
    assert_error(
        run(["info", p], capsys, monkeypatch),
        "colour image on /camera/color/image_raw has the unsupported encoding 'yuv422'",
    )


def test_size_mismatch_with_camera_info(tmp_path, capsys, monkeypatch):
    p = tmp_path / "log.mcap"
    logs.write_rgbd_log(p, info_size=(64, 48))
    assert_error(
        run(["info", p], capsys, monkeypatch),
        "depth image on /camera/aligned_depth_to_color/image_raw is 32x24 but camera_info on "
        "/camera/color/camera_info says 64x48",
    )


def test_uncalibrated_camera_info(tmp_path, capsys, monkeypatch):
    p = tmp_path / "log.bag"
    logs.write_rgbd_log(p, fmt="ros1", zero_k=True)
    assert_error(
        run(["info", p], capsys, monkeypatch),
        "camera_info on /camera/color/camera_info is uncalibrated (K is all zero); "
        "pass --intrinsics",
    )
    code, out, _ = run(
        ["info", p, "--intrinsics", "30,31,15.5,11.5", "--json"], capsys, monkeypatch
    )
    assert code == 0 and json.loads(out)["intrinsics"]["fx"] == 30.0


def test_no_camera_info(tmp_path, capsys, monkeypatch):
    p = tmp_path / "log.mcap"
    logs.write_rgbd_log(p, info=False)
    assert_error(run(["info", p], capsys, monkeypatch), "no camera_info topic for")


def test_depth_not_registered_to_colour(tmp_path, capsys, monkeypatch):
    p = tmp_path / "log.mcap"
    rgb, d = logs.scene()
    with logs.McapLog(p) as w:
        w.write(
            "/a/color",
            logs.IMAGE,
            logs.image_fields(rgb, "rgb8", t_ns=logs.T0, frame_id="rgb"),
            logs.T0,
        )
        w.write(
            "/a/depth",
            logs.IMAGE,
            logs.image_fields(d, "16UC1", t_ns=logs.T0, frame_id="ir"),
            logs.T0,
        )
        w.write(
            "/a/camera_info",
            logs.INFO,
            logs.camera_info_fields(logs.intrinsics(), t_ns=logs.T0, frame_id="ir"),
            logs.T0,
        )
    assert_error(
        run(["info", p], capsys, monkeypatch),
        "depth on /a/depth (frame 'ir', 32x24) is not registered to colour on /a/color "
        "(frame 'rgb', 32x24); record a depth topic registered to the colour camera",
    )


def test_oversized_image_header_is_refused_before_allocating(tmp_path, capsys, monkeypatch):
    p = tmp_path / "log.mcap"
    rgb, d = logs.scene()
    with logs.McapLog(p) as w:
        w.write(
            logs.REALSENSE[0],
            logs.IMAGE,
            logs.image_fields(rgb, "rgb8", t_ns=logs.T0, frame_id="c"),
            logs.T0,
        )
        w.write(
            logs.REALSENSE[1],
            logs.IMAGE,
            logs.image_fields(d, "16UC1", t_ns=logs.T0, frame_id="c", width=100000, height=100000),
            logs.T0,
        )
        w.write(
            logs.REALSENSE[2],
            logs.INFO,
            logs.camera_info_fields(logs.intrinsics(), t_ns=logs.T0, frame_id="c"),
            logs.T0,
        )
    assert_error(run(["info", p], capsys, monkeypatch), "claims a size of 100000x100000")


def test_image_shorter_than_its_header_claims(tmp_path):
    p = tmp_path / "log.mcap"
    rgb, d = logs.scene()
    f = logs.image_fields(d, "16UC1", t_ns=logs.T0, frame_id="c")
    f["data"] = f["data"][:-100]
    with logs.McapLog(p) as w:
        w.write(
            logs.REALSENSE[0],
            logs.IMAGE,
            logs.image_fields(rgb, "rgb8", t_ns=logs.T0, frame_id="c"),
            logs.T0,
        )
        w.write(logs.REALSENSE[1], logs.IMAGE, f, logs.T0)
        w.write(
            logs.REALSENSE[2],
            logs.INFO,
            logs.camera_info_fields(logs.intrinsics(), t_ns=logs.T0, frame_id="c"),
            logs.T0,
        )
    with open_log(p) as log, pytest.raises(LogReadError, match="= 1536 bytes but carries 1436"):
        list(log.frames())


def test_several_candidate_streams(tmp_path, capsys, monkeypatch):
    p = tmp_path / "log.mcap"
    rgb, d = logs.scene()
    with logs.McapLog(p) as w:
        for cam in ("/left", "/right"):
            w.write(
                f"{cam}/image",
                logs.IMAGE,
                logs.image_fields(rgb, "rgb8", t_ns=logs.T0, frame_id="c"),
                logs.T0,
            )
            w.write(
                f"{cam}/depth",
                logs.IMAGE,
                logs.image_fields(d, "16UC1", t_ns=logs.T0, frame_id="c"),
                logs.T0,
            )
    assert_error(
        run(["info", p], capsys, monkeypatch), "has several candidate colour/depth streams"
    )
    code, out, _ = run(
        ["info", p, "--color-topic", "/left/image", "--depth-topic", "/left/depth",
         "--intrinsics", "30,31,15.5,11.5", "--json"],
        capsys,
        monkeypatch,
    )  # fmt: skip
    assert code == 0 and json.loads(out)["depth"]["topic"] == "/left/depth"


def test_topic_option_not_in_log(tmp_path, capsys, monkeypatch):
    p = tmp_path / "log.mcap"
    logs.write_rgbd_log(p)
    assert_error(
        run(["info", p, "--depth-topic", "/nope"], capsys, monkeypatch),
        "--depth-topic /nope is not in",
    )


def test_extrinsics_file_not_rigid(tmp_path, capsys, monkeypatch):
    p = tmp_path / "log.mcap"
    logs.write_rgbd_log(p)
    f = tmp_path / "T.yaml"
    f.write_text("T_base_from_camera:\n" + "".join(f"  - [{r}]\n" for r in [
        "2, 0, 0, 0", "0, 1, 0, 0", "0, 0, 1, 0", "0, 0, 0, 1"]))  # fmt: skip
    assert_error(run(["info", p, "--extrinsics", f], capsys, monkeypatch), "is not rigid")


def test_negative_pair_tolerance_is_a_usage_error(tmp_path, capsys, monkeypatch):
    p = tmp_path / "log.mcap"
    logs.write_rgbd_log(p)
    code, _, err = run(["info", p, "--pair-tolerance-ms", "-1"], capsys, monkeypatch)
    assert code == 2 and "Traceback" not in err


def test_mcap_magic_followed_by_garbage(tmp_path, capsys, monkeypatch):
    from ecgrasp.io.mcap_source import MCAP_MAGIC

    p = tmp_path / "garbage.mcap"
    p.write_bytes(MCAP_MAGIC + np.random.default_rng(3).bytes(5000))
    assert_error(
        run(["info", p], capsys, monkeypatch),
        "is truncated or damaged before its first complete message",
    )


def test_damaged_bz2_chunk_in_a_bag_loses_only_its_frame(tmp_path, capsys, monkeypatch):
    p = tmp_path / "log.bag"
    truth = logs.write_rgbd_log(p, fmt="ros1", n_frames=6, chunk_threshold=1)
    data = bytearray(p.read_bytes())
    # bz2 streams start with "BZh9"; wreck the 12th chunk's (frame 4) compressed bytes.
    starts = [i for i in range(len(data)) if data[i : i + 4] == b"BZh9"]
    at = starts[12] + 40
    data[at : at + 30] = bytes(30)
    p.write_bytes(bytes(data))
    with open_log(p) as log:
        frames = list(log.frames())
        warnings = list(log.warnings)
    # the 13th chunk held frame 4's colour image: every other frame is read
    assert len(frames) == 5
    for f, k in zip(frames, [0, 1, 2, 3, 5], strict=True):
        np.testing.assert_array_equal(f.color_rgb, truth[k][0])
    assert any("1 damaged chunk(s), skipped" in w for w in warnings), warnings
    code, _, err = run(["info", p], capsys, monkeypatch)
    assert code == 0 and "warning: " in err and "damaged chunk" in err


def test_a_bag_cut_before_its_index_is_read_chunk_by_chunk(tmp_path):
    full = tmp_path / "full.bag"
    truth = logs.write_rgbd_log(full, fmt="ros1", n_frames=6, chunk_threshold=1)
    data = full.read_bytes()
    one_short = tmp_path / "one_short.bag"
    one_short.write_bytes(data[:-1])  # the index is damaged, every chunk intact
    with open_log(one_short) as log:
        frames = list(log.frames())
        warnings = list(log.warnings)
    assert len(frames) == 6
    for f in frames:
        np.testing.assert_array_equal(f.color_rgb, truth[f.index][0])
        np.testing.assert_array_equal(f.depth_m, logs.expected_depth_m(truth[f.index][1]))
    assert any("no readable index" in w and "read chunk by chunk" in w for w in warnings)
    # cut inside the 4th frame's chunks: the three frames before the cut
    bz2_starts = [i for i in range(len(data)) if data[i : i + 4] == b"BZh9"]
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: bz2_starts[10] + 20])
    with open_log(cut) as log:
        frames = list(log.frames())
        warnings = list(log.warnings)
    assert [f.log_time_ns for f in frames] == [f.log_time_ns for f in _frames_of(full)][:3]
    assert any("truncated or damaged" in w and "stopped at byte" in w for w in warnings)


def _frames_of(path):
    with open_log(path) as log:
        return list(log.frames())


def test_topic_option_of_the_wrong_type_or_reserved(tmp_path, capsys, monkeypatch):
    p = tmp_path / "log.mcap"
    logs.write_rgbd_log(p)
    _, d = logs.scene()
    with logs.McapLog(tmp_path / "gt.mcap") as w:
        for topic in (*logs.REALSENSE[:2], "/ecgrasp/ground_truth/instance_mask"):
            w.write(
                topic,
                logs.IMAGE,
                logs.image_fields(d, "16UC1", t_ns=logs.T0, frame_id="c"),
                logs.T0,
            )
    assert_error(
        run(["info", p, "--color-topic", logs.REALSENSE[2]], capsys, monkeypatch),
        "--color-topic /camera/color/camera_info carries sensor_msgs/msg/CameraInfo, not "
        "sensor_msgs/msg/Image",
    )
    assert_error(
        run(["info", tmp_path / "gt.mcap", "--depth-topic", "/ecgrasp/ground_truth/instance_mask"],
            capsys, monkeypatch),
        "is one of ecgrasp's own channels",
    )  # fmt: skip


def test_info_human_output_lists_the_other_image_topics(tmp_path, capsys, monkeypatch):
    p = tmp_path / "log.mcap"
    logs.write_rgbd_log(p)
    rgb, _ = logs.scene()
    with logs.McapLog(tmp_path / "more.mcap") as w:
        for topic in ("/camera/color/image_raw", "/camera/infra1/image_rect_raw"):
            w.write(
                topic,
                logs.IMAGE,
                logs.image_fields(rgb, "rgb8", t_ns=logs.T0, frame_id="c"),
                logs.T0,
            )
        _, d = logs.scene()
        w.write(
            logs.REALSENSE[1],
            logs.IMAGE,
            logs.image_fields(d, "16UC1", t_ns=logs.T0, frame_id="c"),
            logs.T0,
        )
        w.write(
            logs.REALSENSE[2],
            logs.INFO,
            logs.camera_info_fields(logs.intrinsics(), t_ns=logs.T0, frame_id="c"),
            logs.T0,
        )
    code, out, _ = run(["info", tmp_path / "more.mcap"], capsys, monkeypatch)
    assert code == 0
    assert "  other images /camera/infra1/image_rect_raw" in out
    code, out, _ = run(["info", p], capsys, monkeypatch)
    assert "other images" not in out


def test_same_topic_for_colour_and_depth(tmp_path, capsys, monkeypatch):
    p = tmp_path / "log.mcap"
    logs.write_rgbd_log(p)
    t = logs.REALSENSE[0]
    assert_error(
        run(["info", p, "--color-topic", t, "--depth-topic", t], capsys, monkeypatch),
        f"--color-topic and --depth-topic are both {t}",
    )
