"""Tiny RGB-D logs for the reader tests: ROS 2 MCAP (ecgrasp's writer) and ROS 1 bags (rosbags).

Both writers take the same ROS 2 style field dicts (lowercase CameraInfo fields); the ROS 1
writer maps them to ROS 1 types (uppercase ``K``/``D``/``R``/``P``, ``Header.seq``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ecgrasp.camera import CameraIntrinsics
from ecgrasp.io.ros2_writer import WRITE_ENCODINGS
from ecgrasp.transforms import matrix_to_quaternion

SEC = 1_000_000_000
T0 = 1_700_000_000 * SEC


def scene(width: int = 32, height: int = 24, *, rng: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A random RGB image (H, W, 3) uint8 and depth in mm (H, W) uint16 with some holes."""
    g = np.random.default_rng(rng)
    rgb = g.integers(0, 256, size=(height, width, 3), dtype=np.uint8)
    depth_mm = g.integers(300, 3000, size=(height, width)).astype(np.uint16)
    depth_mm[g.random((height, width)) < 0.1] = 0
    return rgb, depth_mm


def expected_depth_m(depth_mm: np.ndarray) -> np.ndarray:
    d = depth_mm.astype(np.float32) / np.float32(1000)
    d[depth_mm == 0] = np.nan
    return d


def encode_color(rgb: np.ndarray, encoding: str) -> np.ndarray:
    """The stored array of an RGB image under a colour encoding."""
    if encoding in ("rgb8",):
        return rgb
    if encoding == "bgr8":
        return rgb[:, :, ::-1]
    if encoding == "rgba8":
        return np.dstack([rgb, np.full(rgb.shape[:2], 255, np.uint8)])
    if encoding == "bgra8":
        return np.dstack([rgb[:, :, ::-1], np.full(rgb.shape[:2], 7, np.uint8)])
    if encoding == "mono8":
        return rgb[:, :, 1]
    raise ValueError(encoding)


def intrinsics(width: int = 32, height: int = 24) -> CameraIntrinsics:
    return CameraIntrinsics(
        width=width, height=height, fx=30.0, fy=31.0, cx=width / 2 - 0.5, cy=height / 2 - 0.5
    )


def header(t_ns: int, frame_id: str) -> dict[str, Any]:
    return {"stamp": {"sec": t_ns // SEC, "nanosec": t_ns % SEC}, "frame_id": frame_id}


def image_fields(
    array: np.ndarray,
    encoding: str,
    *,
    t_ns: int,
    frame_id: str,
    pad: int = 0,
    big_endian: bool = False,
    width: int | None = None,
    height: int | None = None,
) -> dict[str, Any]:
    """``sensor_msgs/Image`` fields; ``pad`` bytes of row padding, optional big-endian rows."""
    dtype = WRITE_ENCODINGS.get(encoding, ("u1", 0))[0]
    arr = np.ascontiguousarray(
        array, dtype=np.dtype(dtype).newbyteorder(">" if big_endian else "<")
    )
    h, w = arr.shape[:2]
    row = arr.reshape(h, -1).view(np.uint8)
    if pad:
        row = np.hstack([row, np.full((h, pad), 0xAB, np.uint8)])
    return {
        "header": header(t_ns, frame_id),
        "height": h if height is None else height,
        "width": w if width is None else width,
        "encoding": encoding,
        "is_bigendian": int(big_endian),
        "step": row.shape[1],
        "data": row.tobytes(),
    }


def compressed_fields(data: bytes, fmt: str, *, t_ns: int, frame_id: str) -> dict[str, Any]:
    return {"header": header(t_ns, frame_id), "format": fmt, "data": bytes(data)}


def camera_info_fields(
    K: CameraIntrinsics, *, t_ns: int, frame_id: str, zero_k: bool = False
) -> dict[str, Any]:
    fx, fy, cx, cy = (0.0, 0.0, 0.0, 0.0) if zero_k else (K.fx, K.fy, K.cx, K.cy)
    return {
        "header": header(t_ns, frame_id),
        "height": K.height,
        "width": K.width,
        "distortion_model": "plumb_bob",
        "d": [0.0] * 5,
        "k": [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0 if not zero_k else 0.0],
        "r": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        "p": [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
        "binning_x": 0,
        "binning_y": 0,
        "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False},
    }


def tf_fields(transforms: list[tuple[str, str, np.ndarray]], *, t_ns: int) -> dict[str, Any]:
    out = []
    for parent, child, T in transforms:
        qx, qy, qz, qw = matrix_to_quaternion(np.asarray(T)[:3, :3])
        tx, ty, tz = (float(v) for v in np.asarray(T)[:3, 3])
        out.append(
            {
                "header": header(t_ns, parent),
                "child_frame_id": child,
                "transform": {
                    "translation": {"x": tx, "y": ty, "z": tz},
                    "rotation": {"x": qx, "y": qy, "z": qz, "w": qw},
                },
            }
        )
    return {"transforms": out}


IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
INFO = "sensor_msgs/msg/CameraInfo"
TF = "tf2_msgs/msg/TFMessage"


class McapLog:
    """Context manager writing a ROS 2 MCAP from field dicts."""

    def __init__(self, path: Path, **kw: Any) -> None:
        from ecgrasp.io.ros2_writer import Ros2McapWriter

        self._w = Ros2McapWriter(str(path), **kw)

    def __enter__(self) -> McapLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self._w.finish()

    def write(self, topic: str, datatype: str, fields: dict[str, Any], t_ns: int) -> None:
        self._w.write(topic, datatype, fields, t_ns)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._w.add_metadata(name, data)


_TF_ROS1 = "geometry_msgs/TransformStamped[] transforms\n"


class Ros1Log:
    """Context manager writing a ROS 1 bag (``compression`` "bz2", "lz4" or "none")."""

    def __init__(
        self, path: Path, *, compression: str = "bz2", chunk_threshold: int | None = None
    ) -> None:
        from rosbags.rosbag1 import Writer
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        self.ts = get_typestore(Stores.ROS1_NOETIC)
        self.ts.register(get_types_from_msg(_TF_ROS1, "tf2_msgs/msg/TFMessage"))
        self._w = Writer(path)
        if compression != "none":
            self._w.set_compression(
                {"bz2": Writer.CompressionFormat.BZ2, "lz4": Writer.CompressionFormat.LZ4}[
                    compression
                ]
            )
        if chunk_threshold is not None:
            self._w.chunk_threshold = chunk_threshold
        self._w.open()
        self._conns: dict[str, Any] = {}
        self._seq = 0

    def __enter__(self) -> Ros1Log:
        return self

    def __exit__(self, *exc: object) -> None:
        self._w.close()

    def _header(self, h: dict[str, Any]) -> Any:
        T = self.ts.types
        self._seq += 1
        return T["std_msgs/msg/Header"](
            seq=self._seq,
            stamp=T["builtin_interfaces/msg/Time"](
                sec=h["stamp"]["sec"], nanosec=h["stamp"]["nanosec"]
            ),
            frame_id=h["frame_id"],
        )

    def _message(self, datatype: str, f: dict[str, Any]) -> Any:
        T = self.ts.types
        u8 = lambda b: np.frombuffer(b, dtype=np.uint8)  # noqa: E731
        if datatype == IMAGE:
            return T[IMAGE](
                header=self._header(f["header"]),
                height=f["height"],
                width=f["width"],
                encoding=f["encoding"],
                is_bigendian=f["is_bigendian"],
                step=f["step"],
                data=u8(f["data"]),
            )
        if datatype == COMPRESSED:
            return T[COMPRESSED](
                header=self._header(f["header"]), format=f["format"], data=u8(f["data"])
            )
        if datatype == INFO:
            roi = f["roi"]
            return T[INFO](
                header=self._header(f["header"]),
                height=f["height"],
                width=f["width"],
                distortion_model=f["distortion_model"],
                D=np.array(f["d"], dtype=np.float64),
                K=np.array(f["k"], dtype=np.float64),
                R=np.array(f["r"], dtype=np.float64),
                P=np.array(f["p"], dtype=np.float64),
                binning_x=0,
                binning_y=0,
                roi=T["sensor_msgs/msg/RegionOfInterest"](**roi),
            )
        if datatype == TF:
            out = []
            for ts in f["transforms"]:
                tr, rot = ts["transform"]["translation"], ts["transform"]["rotation"]
                out.append(
                    T["geometry_msgs/msg/TransformStamped"](
                        header=self._header(ts["header"]),
                        child_frame_id=ts["child_frame_id"],
                        transform=T["geometry_msgs/msg/Transform"](
                            translation=T["geometry_msgs/msg/Vector3"](**tr),
                            rotation=T["geometry_msgs/msg/Quaternion"](**rot),
                        ),
                    )
                )
            return T[TF](transforms=out)
        raise ValueError(datatype)

    def write(self, topic: str, datatype: str, fields: dict[str, Any], t_ns: int) -> None:
        if topic not in self._conns:
            self._conns[topic] = self._w.add_connection(topic, datatype, typestore=self.ts)
        raw = self.ts.serialize_ros1(self._message(datatype, fields), datatype)
        self._w.write(self._conns[topic], t_ns, raw)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:  # ROS 1 has none
        pass


def writer(fmt: str, path: Path, **kw: Any) -> McapLog | Ros1Log:
    return McapLog(path, **kw) if fmt == "mcap" else Ros1Log(path, **kw)


REALSENSE = (
    "/camera/color/image_raw",
    "/camera/aligned_depth_to_color/image_raw",
    "/camera/color/camera_info",
)
KINECT2_SD = (
    "/kinect2/sd/image_color_rect",
    "/kinect2/sd/image_depth_rect",
    "/kinect2/sd/camera_info",
)
AZURE = ("/rgb/image_raw", "/depth_to_rgb/image_raw", "/rgb/camera_info")


def write_rgbd_log(
    path: Path,
    *,
    fmt: str = "mcap",
    n_frames: int = 3,
    width: int = 32,
    height: int = 24,
    color_encoding: str = "rgb8",
    depth_encoding: str = "16UC1",
    topics: tuple[str, str, str] = REALSENSE,
    frame_id: str = "camera_color_optical_frame",
    depth_frame_id: str | None = None,
    tf: list[tuple[str, str, np.ndarray]] | None = None,
    pad: int = 0,
    big_endian: bool = False,
    depth_offset_ns: int = 0,
    info: bool = True,
    zero_k: bool = False,
    info_size: tuple[int, int] | None = None,
    period_ns: int = SEC // 10,
    camera: CameraIntrinsics | None = None,
    **writer_kw: Any,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Write a log of ``n_frames`` random frames; returns the (rgb, depth_mm) ground truth.
    ``camera``: the camera info's intrinsics (default :func:`intrinsics` of the size)."""
    color_t, depth_t, info_t = topics
    truth = []
    K = camera if camera is not None else intrinsics(*(info_size or (width, height)))
    with writer(fmt, path, **writer_kw) as w:
        if tf is not None:
            w.write("/tf_static", TF, tf_fields(tf, t_ns=T0), T0)
        for i in range(n_frames):
            rgb, depth_mm = scene(width, height, rng=i)
            truth.append((rgb, depth_mm))
            t = T0 + i * period_ns
            w.write(
                color_t,
                IMAGE,
                image_fields(
                    encode_color(rgb, color_encoding),
                    color_encoding,
                    t_ns=t,
                    frame_id=frame_id,
                    pad=pad,
                    big_endian=big_endian,
                ),
                t,
            )
            if info:
                w.write(
                    info_t, INFO, camera_info_fields(K, t_ns=t, frame_id=frame_id, zero_k=zero_k), t
                )
            depth = depth_mm if depth_encoding != "32FC1" else depth_mm.astype(np.float32) / 1000
            td = t + depth_offset_ns
            w.write(
                depth_t,
                IMAGE,
                image_fields(
                    depth,
                    depth_encoding,
                    t_ns=td,
                    frame_id=frame_id if depth_frame_id is None else depth_frame_id,
                    pad=pad,
                    big_endian=big_endian,
                ),
                td,
            )
    return truth
