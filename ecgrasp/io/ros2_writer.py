"""Write ROS 2 MCAP logs (CDR, rosbag2 layout) of RGB-D streams: images, camera info, TF.

Used by the simulator to record what a real driver records, and by tests to make small logs of
every encoding the readers must take.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import IO, Any

import numpy as np

from ecgrasp.camera import CameraIntrinsics
from ecgrasp.io.ros_schemas import MSGDEFS
from ecgrasp.transforms import matrix_to_quaternion

# encoding -> (dtype, channels), the subset ecgrasp writes
WRITE_ENCODINGS: dict[str, tuple[str, int]] = {
    "rgb8": ("u1", 3),
    "bgr8": ("u1", 3),
    "rgba8": ("u1", 4),
    "bgra8": ("u1", 4),
    "mono8": ("u1", 1),
    "16UC1": ("u2", 1),
    "mono16": ("u2", 1),
    "32FC1": ("f4", 1),
}


def _stamp(t_ns: int) -> dict[str, int]:
    return {"sec": int(t_ns // 1_000_000_000), "nanosec": int(t_ns % 1_000_000_000)}


class Ros2McapWriter:
    """Context manager writing a ROS 2 MCAP file (profile ``ros2``, CDR messages).

    Parameters
    ----------
    output : file object or path
        Where to write.
    compression : {"zstd", "lz4", "none"}
        Chunk compression.
    chunk_size : int
        Bytes of messages per chunk (small chunks let tests cut a file between frames).
    """

    def __init__(
        self, output: str | IO[Any], *, compression: str = "zstd", chunk_size: int = 1024 * 1024
    ) -> None:
        from mcap.writer import CompressionType
        from mcap_ros2.writer import Writer

        comp = {
            "zstd": CompressionType.ZSTD,
            "lz4": CompressionType.LZ4,
            "none": CompressionType.NONE,
        }[compression]
        self._writer = Writer(output, compression=comp, chunk_size=chunk_size)
        self._schemas: dict[str, Any] = {}
        self._seq: dict[str, int] = {}
        self._json_channels: dict[str, int] = {}

    def __enter__(self) -> Ros2McapWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.finish()

    def finish(self) -> None:
        if self._writer is not None:
            self._writer.finish()
            self._writer = None

    def _schema(self, datatype: str) -> Any:
        if datatype not in self._schemas:
            self._schemas[datatype] = self._writer.register_msgdef(datatype, MSGDEFS[datatype])
        return self._schemas[datatype]

    def write(self, topic: str, datatype: str, message: dict[str, Any], t_ns: int) -> None:
        """Write one message (a dict of the message's fields) at log time ``t_ns``."""
        seq = self._seq.get(topic, 0)
        self._seq[topic] = seq + 1
        self._writer.write_message(
            topic, self._schema(datatype), message, log_time=t_ns, publish_time=t_ns, sequence=seq
        )

    def write_image(
        self, topic: str, image: np.ndarray, *, encoding: str, t_ns: int, frame_id: str
    ) -> None:
        """``sensor_msgs/msg/Image`` from an (H, W) or (H, W, C) array, little-endian rows."""
        dtype, channels = WRITE_ENCODINGS[encoding]
        arr = np.ascontiguousarray(image, dtype=np.dtype(dtype).newbyteorder("<"))
        h, w = arr.shape[:2]
        if (arr.shape[2] if arr.ndim == 3 else 1) != channels:
            raise ValueError(
                f"{encoding} needs {channels} channels, the array has shape {arr.shape}"
            )
        self.write(
            topic,
            "sensor_msgs/msg/Image",
            {
                "header": {"stamp": _stamp(t_ns), "frame_id": frame_id},
                "height": h,
                "width": w,
                "encoding": encoding,
                "is_bigendian": 0,
                "step": w * channels * arr.dtype.itemsize,
                "data": arr.tobytes(),
            },
            t_ns,
        )

    def write_compressed_image(
        self, topic: str, data: bytes, *, format: str, t_ns: int, frame_id: str
    ) -> None:
        """``sensor_msgs/msg/CompressedImage`` with already-encoded bytes."""
        self.write(
            topic,
            "sensor_msgs/msg/CompressedImage",
            {
                "header": {"stamp": _stamp(t_ns), "frame_id": frame_id},
                "format": format,
                "data": bytes(data),
            },
            t_ns,
        )

    def write_camera_info(
        self, topic: str, intrinsics: CameraIntrinsics, *, t_ns: int, frame_id: str
    ) -> None:
        """``sensor_msgs/msg/CameraInfo`` of a rectified pinhole camera."""
        fx, fy, cx, cy = intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy
        d = list(intrinsics.distortion) or [0.0] * 5
        self.write(
            topic,
            "sensor_msgs/msg/CameraInfo",
            {
                "header": {"stamp": _stamp(t_ns), "frame_id": frame_id},
                "height": intrinsics.height,
                "width": intrinsics.width,
                "distortion_model": intrinsics.distortion_model or "plumb_bob",
                "d": d,
                "k": [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
                "r": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                "p": [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
                "binning_x": 0,
                "binning_y": 0,
                "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False},
            },
            t_ns,
        )

    def write_tf_static(
        self,
        transforms: Sequence[tuple[str, str, np.ndarray]],
        *,
        t_ns: int,
        topic: str = "/tf_static",
    ) -> None:
        """``tf2_msgs/msg/TFMessage``: (parent_frame, child_frame, T_parent_from_child) triples."""
        msgs = []
        for parent, child, T in transforms:
            qx, qy, qz, qw = matrix_to_quaternion(np.asarray(T)[:3, :3])
            tx, ty, tz = (float(v) for v in np.asarray(T)[:3, 3])
            msgs.append(
                {
                    "header": {"stamp": _stamp(t_ns), "frame_id": parent},
                    "child_frame_id": child,
                    "transform": {
                        "translation": {"x": tx, "y": ty, "z": tz},
                        "rotation": {"x": qx, "y": qy, "z": qz, "w": qw},
                    },
                }
            )
        self.write(topic, "tf2_msgs/msg/TFMessage", {"transforms": msgs}, t_ns)

    def write_json(
        self,
        topic: str,
        payload: dict[str, Any],
        *,
        t_ns: int,
        schema_name: str,
        schema: dict[str, Any] | None = None,
    ) -> None:
        """A JSON-encoded message on a non-ROS channel (e.g. ``/ecgrasp/ground_truth``)."""
        raw = self._writer._writer  # the underlying mcap.writer.Writer
        if topic not in self._json_channels:
            sid = raw.register_schema(
                name=schema_name,
                encoding="jsonschema",
                data=json.dumps(schema or {"type": "object"}).encode(),
            )
            self._json_channels[topic] = raw.register_channel(
                topic=topic, message_encoding="json", schema_id=sid
            )
        seq = self._seq.get(topic, 0)
        self._seq[topic] = seq + 1
        raw.add_message(
            self._json_channels[topic],
            log_time=t_ns,
            publish_time=t_ns,
            data=json.dumps(payload, sort_keys=True).encode(),
            sequence=seq,
        )

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """An MCAP metadata record (string → string), e.g. the simulated scene's target."""
        self._writer._writer.add_metadata(name, data)
