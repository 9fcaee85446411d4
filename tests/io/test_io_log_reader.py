"""open_log / RGBDLog on small logs the tests write (every encoding, both containers) and on the
real ROS 2 / ROS 1 logs in ../shared/realdata/ros."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import rgbd_logs as logs
import shared_data

from ecgrasp.camera import CameraIntrinsics
from ecgrasp.errors import LogReadError
from ecgrasp.io.log_reader import open_log
from ecgrasp.transforms import make_transform, rotation_z


def _frames(path: Path, **kw):
    with open_log(path, **kw) as log:
        return log.describe(), list(log.frames()), list(log.warnings), log.metadata


@pytest.mark.parametrize("fmt", ["mcap", "ros1"])
@pytest.mark.parametrize("color_encoding", ["rgb8", "bgr8", "rgba8", "bgra8", "mono8"])
def test_every_colour_encoding_decodes_to_rgb(tmp_path, fmt, color_encoding):
    path = tmp_path / ("log.mcap" if fmt == "mcap" else "log.bag")
    truth = logs.write_rgbd_log(path, fmt=fmt, color_encoding=color_encoding)
    info, frames, warnings, _ = _frames(path)
    assert info.frame_count == 3 and len(frames) == 3
    assert info.color.encoding == color_encoding
    assert warnings == []
    for frame, (rgb, depth_mm) in zip(frames, truth, strict=True):
        want = np.repeat(rgb[:, :, 1:2], 3, axis=2) if color_encoding == "mono8" else rgb
        assert frame.color_rgb.dtype == np.uint8 and frame.color_rgb.shape == (24, 32, 3)
        np.testing.assert_array_equal(frame.color_rgb, want)
        np.testing.assert_array_equal(frame.depth_m, logs.expected_depth_m(depth_mm))


@pytest.mark.parametrize("fmt", ["mcap", "ros1"])
@pytest.mark.parametrize("depth_encoding", ["16UC1", "mono16", "32FC1"])
@pytest.mark.parametrize(("pad", "big_endian"), [(0, False), (6, False), (6, True)])
def test_depth_encodings_with_row_padding_and_byte_order(
    tmp_path, fmt, depth_encoding, pad, big_endian
):
    path = tmp_path / ("log.mcap" if fmt == "mcap" else "log.bag")
    truth = logs.write_rgbd_log(
        path, fmt=fmt, depth_encoding=depth_encoding, pad=pad, big_endian=big_endian
    )
    info, frames, _, _ = _frames(path)
    assert info.depth.encoding == depth_encoding
    for frame, (rgb, depth_mm) in zip(frames, truth, strict=True):
        assert frame.depth_m.dtype == np.float32 and frame.depth_m.shape == (24, 32)
        want = logs.expected_depth_m(depth_mm)
        np.testing.assert_allclose(frame.depth_m, want, rtol=1e-6, atol=0)
        assert np.array_equal(np.isnan(frame.depth_m), depth_mm == 0)
        np.testing.assert_array_equal(frame.color_rgb, rgb)


@pytest.mark.parametrize("compression", ["bz2", "lz4", "none"])
def test_ros1_chunk_compressions(tmp_path, compression):
    path = tmp_path / "log.bag"
    truth = logs.write_rgbd_log(path, fmt="ros1", compression=compression)
    info, frames, _, metadata = _frames(path)
    assert info.format == "ros1" and metadata == {}
    np.testing.assert_array_equal(frames[2].color_rgb, truth[2][0])


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_mcap_chunk_compressions_and_metadata(tmp_path, compression):
    path = tmp_path / "log.mcap"
    truth = logs.write_rgbd_log(path, compression=compression)
    with logs.McapLog(tmp_path / "meta.mcap", compression=compression) as w:
        w.add_metadata("ecgrasp.scene", {"target": "apple"})
        rgb, d = truth[0]
        for topic, enc, arr in ((logs.REALSENSE[0], "rgb8", rgb), (logs.REALSENSE[1], "16UC1", d)):
            w.write(
                topic, logs.IMAGE, logs.image_fields(arr, enc, t_ns=logs.T0, frame_id="c"), logs.T0
            )
        w.write(
            logs.REALSENSE[2],
            logs.INFO,
            logs.camera_info_fields(logs.intrinsics(), t_ns=logs.T0, frame_id="c"),
            logs.T0,
        )
    info, frames, _, _ = _frames(path)
    assert info.format == "mcap" and len(frames) == 3
    _, frames, _, metadata = _frames(tmp_path / "meta.mcap")
    assert metadata == {"ecgrasp.scene": {"target": "apple"}}
    assert len(frames) == 1


def _png(arr: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", arr)
    assert ok
    return buf.tobytes()


@pytest.mark.parametrize("fmt", ["mcap", "ros1"])
def test_compressed_colour_and_depth_variants(tmp_path, fmt):
    """PNG colour + compressedDepth PNG (12-byte header), JPEG colour + iai_kinect2 TIFF depth."""
    path = tmp_path / ("log.mcap" if fmt == "mcap" else "log.bag")
    rgb, depth_mm = logs.scene(rng=3)
    base_c, base_d, info_t = logs.KINECT2_SD
    K = logs.intrinsics()
    ok, tif = cv2.imencode(".tiff", depth_mm)
    # JPEG is lossy: a smooth image with distinct channels (R ramps along x, B along y).
    yy, xx = np.mgrid[0:24, 0:32]
    smooth = np.dstack([xx * 8, np.full_like(xx, 60), yy * 10]).astype(np.uint8)
    ok2, jpg = cv2.imencode(
        ".jpg", np.ascontiguousarray(smooth[:, :, ::-1]), [cv2.IMWRITE_JPEG_QUALITY, 98]
    )
    assert ok and ok2
    header = np.array([0], "<i4").tobytes() + np.array([0.0, 0.0], "<f4").tobytes()
    with logs.writer(fmt, path) as w:
        t = logs.T0
        w.write(
            base_c + "/compressed",
            logs.COMPRESSED,
            logs.compressed_fields(
                _png(rgb[:, :, ::-1]), "bgr8; png compressed bgr8", t_ns=t, frame_id="ir"
            ),
            t,
        )
        w.write(
            base_d + "/compressedDepth",
            logs.COMPRESSED,
            logs.compressed_fields(
                header + _png(depth_mm), "16UC1; compressedDepth png", t_ns=t, frame_id="ir"
            ),
            t,
        )
        w.write(info_t, logs.INFO, logs.camera_info_fields(K, t_ns=t, frame_id="ir"), t)
    info, frames, _, _ = _frames(path)
    assert info.selected_by == "iai_kinect2 sd"
    assert info.color.msgtype == logs.COMPRESSED and (info.color.width, info.color.height) == (
        32,
        24,
    )
    np.testing.assert_array_equal(frames[0].color_rgb, rgb)
    np.testing.assert_array_equal(frames[0].depth_m, logs.expected_depth_m(depth_mm))

    path2 = tmp_path / ("log2.mcap" if fmt == "mcap" else "log2.bag")
    with logs.writer(fmt, path2) as w:
        t = logs.T0
        w.write(
            base_c + "/compressed",
            logs.COMPRESSED,
            logs.compressed_fields(
                jpg.tobytes(), "rgb8; jpeg compressed bgr8", t_ns=t, frame_id="ir"
            ),
            t,
        )
        w.write(
            base_d + "/compressed",
            logs.COMPRESSED,
            logs.compressed_fields(tif.tobytes(), "16UC1; tiff compressed", t_ns=t, frame_id="ir"),
            t,
        )
        w.write(info_t, logs.INFO, logs.camera_info_fields(K, t_ns=t, frame_id="ir"), t)
    _, frames, _, _ = _frames(path2)
    err = np.abs(frames[0].color_rgb.astype(int) - smooth.astype(int))
    assert err.mean() < 3  # JPEG at quality 98; a channel swap would give ~80
    np.testing.assert_array_equal(frames[0].depth_m, logs.expected_depth_m(depth_mm))


def test_rosbag2_directory_reads_all_its_files(tmp_path):
    bag = tmp_path / "bag"
    bag.mkdir()
    logs.write_rgbd_log(bag / "part_0.mcap", n_frames=2)
    logs.write_rgbd_log(bag / "part_1.mcap", n_frames=2)
    (bag / "metadata.yaml").write_text(
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n"
        "  relative_file_paths: [part_0.mcap, part_1.mcap]\n"
    )
    info, frames, _, _ = _frames(bag)
    assert info.format == "rosbag2" and info.frame_count == 4 and len(frames) == 4
    assert [f.index for f in frames] == [0, 1, 2, 3]


def test_pairing_nearest_within_tolerance_skips_orphans(tmp_path):
    """Depth 7 ms after colour pairs at 20 ms tolerance, not at 5 ms; an orphan is skipped."""
    path = tmp_path / "log.mcap"
    truth = logs.write_rgbd_log(path, n_frames=4, depth_offset_ns=7_000_000)
    info, frames, _, _ = _frames(path)
    assert info.frame_count == 4
    assert [f.log_time_ns - f.extras["color_time_ns"] for f in frames] == [7_000_000] * 4
    np.testing.assert_array_equal(frames[3].color_rgb, truth[3][0])
    with pytest.raises(LogReadError, match=r"within 5 ms \(4 colour, 4 depth images\)"):
        open_log(path, pair_tolerance_ms=5)

    # An extra colour image with no depth partner
    path2 = tmp_path / "orphan.mcap"
    with logs.McapLog(path2) as w:
        for i, t in enumerate([0, 100, 200]):
            t_ns = logs.T0 + t * 1_000_000
            rgb, d = logs.scene(rng=i)
            w.write(
                logs.REALSENSE[0],
                logs.IMAGE,
                logs.image_fields(rgb, "rgb8", t_ns=t_ns, frame_id="c"),
                t_ns,
            )
            if i != 1:
                w.write(
                    logs.REALSENSE[1],
                    logs.IMAGE,
                    logs.image_fields(d, "16UC1", t_ns=t_ns + 3_000_000, frame_id="c"),
                    t_ns + 3_000_000,
                )
        w.write(
            logs.REALSENSE[2],
            logs.INFO,
            logs.camera_info_fields(logs.intrinsics(), t_ns=logs.T0, frame_id="c"),
            logs.T0,
        )
    info, frames, warnings, _ = _frames(path2)
    assert info.frame_count == 2
    np.testing.assert_array_equal(frames[1].color_rgb, logs.scene(rng=2)[0])
    assert warnings == ["1 colour and 0 depth images had no partner within 20 ms and are skipped"]


@pytest.mark.parametrize("fmt", ["mcap", "ros1"])
def test_tf_static_chain_gives_T_base_from_camera(tmp_path, fmt):
    path = tmp_path / ("log.mcap" if fmt == "mcap" else "log.bag")
    T_world_base = make_transform(rotation_z(0.3), [5.0, 0.0, 0.0])
    T_base_mount = make_transform(rotation_z(np.pi / 2), [0.1, 0.2, 1.0])
    R_optical = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    T_mount_cam = make_transform(R_optical, [0.0, 0.05, 0.0])
    logs.write_rgbd_log(
        path,
        fmt=fmt,
        frame_id="cam_optical",
        tf=[
            ("world", "base_link", T_world_base),
            ("base_link", "mount", T_base_mount),
            ("mount", "cam_optical", T_mount_cam),
        ],
    )
    info, frames, _, _ = _frames(path)
    assert info.extrinsics["source"] == "tf_static"
    assert info.extrinsics["base_frame"] == "base_link"
    np.testing.assert_allclose(frames[0].T_base_from_camera, T_base_mount @ T_mount_cam, atol=1e-9)
    np.testing.assert_allclose(
        np.array(info.extrinsics["T_base_from_camera"]), T_base_mount @ T_mount_cam, atol=1e-9
    )


def test_extrinsics_file_wins_over_tf_static(tmp_path):
    path = tmp_path / "log.mcap"
    logs.write_rgbd_log(path, frame_id="cam", tf=[("base_link", "cam", np.eye(4))])
    T = make_transform(rotation_z(0.5), [0.3, -0.2, 0.9])
    f = tmp_path / "T.json"
    f.write_text(json.dumps({"T_base_from_camera": T.tolist()}))
    info, frames, warnings, _ = _frames(path, extrinsics_path=f)
    assert info.extrinsics["source"] == "file"
    np.testing.assert_allclose(frames[1].T_base_from_camera, T)
    assert any("--extrinsics" in w for w in warnings)


def test_no_extrinsics_gives_none(tmp_path):
    path = tmp_path / "log.mcap"
    logs.write_rgbd_log(path)
    info, frames, _, _ = _frames(path)
    assert info.extrinsics is None and not info.has_extrinsics
    assert all(f.T_base_from_camera is None for f in frames)


def test_colour_of_another_resolution_in_the_same_frame_is_resized(tmp_path):
    """iai_kinect2-style: 64x48 colour, 32x24 depth, same optical frame, info of the colour."""
    path = tmp_path / "log.mcap"
    K_color = logs.intrinsics(64, 48)
    rgb = np.zeros((48, 64, 3), np.uint8)
    rgb[:, 32:] = (200, 10, 30)  # right half coloured
    _, d = logs.scene()
    with logs.McapLog(path) as w:
        w.write(
            "/kinect2/qhd/image_color_rect",
            logs.IMAGE,
            logs.image_fields(rgb, "rgb8", t_ns=logs.T0, frame_id="rgb"),
            logs.T0,
        )
        w.write(
            "/kinect2/qhd/image_depth_rect",
            logs.IMAGE,
            logs.image_fields(d, "16UC1", t_ns=logs.T0, frame_id="rgb"),
            logs.T0,
        )
        w.write(
            "/kinect2/qhd/camera_info",
            logs.INFO,
            logs.camera_info_fields(K_color, t_ns=logs.T0, frame_id="rgb"),
            logs.T0,
        )
    info, frames, warnings, _ = _frames(path)
    assert info.color_resized and (info.width, info.height) == (32, 24)
    assert frames[0].color_rgb.shape == (24, 32, 3)
    np.testing.assert_array_equal(
        frames[0].color_rgb[:, 16:], np.broadcast_to([200, 10, 30], (24, 16, 3))
    )
    np.testing.assert_array_equal(frames[0].color_rgb[:, :16], 0)
    want = K_color.scaled(32, 24)
    got = frames[0].intrinsics
    assert (got.width, got.height, got.fx, got.fy, got.cx, got.cy) == pytest.approx(
        (want.width, want.height, want.fx, want.fy, want.cx, want.cy)
    )
    assert info.intrinsics.fx == pytest.approx(15.0)
    assert any("resized to the depth size 32x24" in w for w in warnings)


def test_intrinsics_option_overrides_uncalibrated_camera_info(tmp_path):
    path = tmp_path / "log.mcap"
    logs.write_rgbd_log(path, zero_k=True)
    K = CameraIntrinsics(width=0, height=0, fx=100.0, fy=101.0, cx=15.5, cy=11.5)
    info, frames, _, _ = _frames(path, intrinsics=K)
    assert info.intrinsics_source == "option"
    assert frames[0].intrinsics.fx == 100.0 and frames[0].intrinsics.width == 32


def test_ecgrasp_topics_are_never_camera_streams(tmp_path):
    """Ground-truth instance masks (mono16 on /ecgrasp/...) must not be taken as depth."""
    path = tmp_path / "log.mcap"
    rgb, d = logs.scene()
    with logs.McapLog(path) as w:
        w.write(
            "/sim/rgb",
            logs.IMAGE,
            logs.image_fields(rgb, "rgb8", t_ns=logs.T0, frame_id="c"),
            logs.T0,
        )
        w.write(
            "/ecgrasp/ground_truth/instance_mask",
            logs.IMAGE,
            logs.image_fields(d, "mono16", t_ns=logs.T0, frame_id="c"),
            logs.T0,
        )
        w.write(
            "/sim/camera_info",
            logs.INFO,
            logs.camera_info_fields(logs.intrinsics(), t_ns=logs.T0, frame_id="c"),
            logs.T0,
        )
    with pytest.raises(
        LogReadError, match=r"no depth image stream \(image topics found: /sim/rgb\)"
    ):
        open_log(path)


def test_simulator_style_kinect2_log(tmp_path):
    path = tmp_path / "sim.mcap"
    truth = logs.write_rgbd_log(
        path, topics=logs.KINECT2_SD, color_encoding="bgr8", frame_id="kinect2_rgb_optical_frame"
    )
    info, frames, _, _ = _frames(path)
    assert info.selected_by == "iai_kinect2 sd"
    np.testing.assert_array_equal(frames[0].color_rgb, truth[0][0])


def test_frames_can_be_iterated_twice(tmp_path):
    path = tmp_path / "log.mcap"
    logs.write_rgbd_log(path)
    with open_log(path) as log:
        a = [f.log_time_ns for f in log.frames()]
        b = [f.log_time_ns for f in log.frames()]
    assert a == b == [logs.T0, logs.T0 + logs.SEC // 10, logs.T0 + 2 * logs.SEC // 10]


# -- real logs ---------------------------------------------------------------------------------


def _real_reference(k: int) -> tuple[np.ndarray, np.ndarray]:
    ref = np.load(shared_data.UOIS / f"image_{k:04d}.npy", allow_pickle=True).item()
    return ref["rgb"], ref["depth"]


@pytest.mark.realdata
@pytest.mark.parametrize("path", [shared_data.ROS2_LOG, shared_data.ROS1_BAG], ids=["ros2", "ros1"])
def test_real_logs_match_the_uois_stills_pixel_for_pixel(path):
    info, frames, warnings, _ = _frames(path)
    assert info.frame_count == 9 and len(frames) == 9
    assert (info.width, info.height) == (640, 480)
    assert (info.color.encoding, info.depth.encoding) == ("rgb8", "16UC1")
    assert info.intrinsics.fx == pytest.approx(612.937)
    assert info.intrinsics.cy == pytest.approx(248.158)
    assert info.extrinsics is None
    assert warnings == []
    for frame in frames:
        rgb, depth_mm = _real_reference(frame.index)
        np.testing.assert_array_equal(frame.color_rgb, rgb)
        np.testing.assert_array_equal(frame.depth_m, logs.expected_depth_m(depth_mm))
        assert frame.camera_frame_id == "camera_color_optical_frame"
        # Own, writable memory (not views of message buffers): stages may draw into them.
        assert frame.color_rgb.flags.writeable and frame.depth_m.flags.writeable
        assert frame.color_rgb.flags.c_contiguous and frame.depth_m.flags.c_contiguous
    assert frames[8].log_time_ns - frames[0].log_time_ns == 8 * logs.SEC


def test_frames_stream_with_bounded_memory(tmp_path):
    """30 frames of 160x120 (~2.9 MB of pixels): reading them never holds more than a few."""
    import tracemalloc

    path = tmp_path / "long.mcap"
    logs.write_rgbd_log(path, n_frames=30, width=160, height=120, chunk_size=64 * 1024)
    total_pixel_bytes = 30 * 160 * 120 * (3 + 2)
    with open_log(path) as log:
        for _ in log.frames():  # first pass: one-time imports and decoder generation
            pass
        tracemalloc.start()
        n = 0
        for frame in log.frames():
            n += frame.depth_m.shape[0] > 0
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    assert n == 30
    # Measured ~0.5 MB: a frame being decoded, its messages and one decompressed chunk.
    assert peak < total_pixel_bytes / 3, (peak, total_pixel_bytes)


def test_frames_subset_by_index(tmp_path):
    path = tmp_path / "log.mcap"
    truth = logs.write_rgbd_log(path, n_frames=5)
    with open_log(path) as log:
        got = list(log.frames(indices=[3, 1, 99]))
        assert list(log.frames(indices=[])) == []
    assert [f.index for f in got] == [1, 3]
    np.testing.assert_array_equal(got[1].color_rgb, truth[3][0])


@pytest.mark.realdata
@pytest.mark.parametrize("fmt", ["mcap", "ros1"])
def test_real_openni_tiffs_as_compressed_images(tmp_path, fmt):
    """The pcl-grabber Kinect v1 TIFFs (real 16-bit depth, RGB) sent as CompressedImage."""
    stems = sorted(
        p.name[: -len("_depth.tiff")] for p in (shared_data.PCL_GRABBER).glob("*_depth.tiff")
    )
    path = tmp_path / ("log.mcap" if fmt == "mcap" else "log.bag")
    K = CameraIntrinsics(width=640, height=480, fx=525.0, fy=525.0, cx=320.0, cy=240.0)
    with logs.writer(fmt, path) as w:
        for k, stem in enumerate(stems):
            t = logs.T0 + k * logs.SEC // 4
            for suffix, topic, fmt_s in (
                ("rgb", "/camera/rgb/image_rect_color/compressed", "rgb8; tiff compressed bgr8"),
                (
                    "depth",
                    "/camera/depth_registered/image_raw/compressed",
                    "16UC1; tiff compressed",
                ),
            ):
                data = (shared_data.PCL_GRABBER / f"{stem}_{suffix}.tiff").read_bytes()
                w.write(
                    topic,
                    logs.COMPRESSED,
                    logs.compressed_fields(data, fmt_s, t_ns=t, frame_id="rgb_optical"),
                    t,
                )
            w.write(
                "/camera/rgb/camera_info",
                logs.INFO,
                logs.camera_info_fields(K, t_ns=t, frame_id="rgb_optical"),
                t,
            )
    info, frames, _, _ = _frames(path)
    assert info.selected_by == "OpenNI" and info.frame_count == 3
    for frame, stem in zip(frames, stems, strict=True):
        mm = cv2.imread(str(shared_data.PCL_GRABBER / f"{stem}_depth.tiff"), cv2.IMREAD_UNCHANGED)
        bgr = cv2.imread(str(shared_data.PCL_GRABBER / f"{stem}_rgb.tiff"), cv2.IMREAD_COLOR)
        np.testing.assert_array_equal(frame.depth_m, logs.expected_depth_m(mm))
        np.testing.assert_array_equal(frame.color_rgb, bgr[:, :, ::-1])
        valid = np.isfinite(frame.depth_m)
        assert 0.3 < float(np.median(frame.depth_m[valid])) < 3.0  # a table scene, metres


def test_rosbag2_paths_with_the_directory_name(tmp_path):
    """Foxy-era metadata.yaml lists 'bag/bag_0.mcap' for a file that lies in bag/."""
    bag = tmp_path / "bag"
    bag.mkdir()
    logs.write_rgbd_log(bag / "bag_0.mcap", n_frames=2)
    (bag / "metadata.yaml").write_text(
        "rosbag2_bagfile_information:\n  storage_identifier: mcap\n"
        "  relative_file_paths: [bag/bag_0.mcap]\n"
    )
    info, frames, _, _ = _frames(bag)
    assert info.frame_count == 2 and len(frames) == 2
