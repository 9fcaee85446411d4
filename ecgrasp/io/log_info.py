"""What a scan of an RGB-D log found: :class:`StreamInfo` per stream, :class:`LogInfo` overall.

``LogInfo.to_dict()`` is exactly what ``ecgrasp info --json`` prints; its ``scenes`` come from
:func:`log_scenes` (a second pass over the frames' depth), which ``describe()`` leaves out.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ecgrasp.camera import CameraIntrinsics
from ecgrasp.fusion import scene_ranges


@dataclass(frozen=True)
class StreamInfo:
    """One stream of the log as found by the scan.

    Attributes
    ----------
    topic, msgtype : str
        Topic name and ROS 2 style type (``sensor_msgs/msg/Image``).
    encoding : str
        ``Image.encoding``, or ``CompressedImage.format``; ``""`` for camera info.
    width, height : int
        Of the first message, pixels (camera info: its ``width``/``height``).
    count : int
        Messages on the topic.
    frame_id : str
        ``header.frame_id`` of the first message.
    """

    topic: str
    msgtype: str
    encoding: str
    width: int
    height: int
    count: int
    frame_id: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "topic": self.topic,
            "type": self.msgtype,
            "encoding": self.encoding,
            "width": self.width,
            "height": self.height,
            "count": self.count,
            "frame_id": self.frame_id,
        }


@dataclass(frozen=True)
class LogInfo:
    """What :meth:`ecgrasp.io.log_reader.RGBDLog.describe` reports (``ecgrasp info``).

    Times are integer nanoseconds; ``start_time_ns``/``end_time_ns`` span every message of the
    log (log time), ``first_frame_ns``/``last_frame_ns`` the paired frames (depth stamps).
    ``extrinsics`` is None or ``{"source": "tf_static"|"file", "base_frame", "camera_frame",
    "T_base_from_camera": 4x4 list (metres)}``.
    """

    path: str
    format: str  # "mcap", "rosbag2" or "ros1"
    size_bytes: int
    color: StreamInfo
    depth: StreamInfo
    camera_info: StreamInfo | None
    selected_by: str  # preset name, "options" or "single pair"
    frame_count: int  # registered colour + depth pairs
    width: int  # of the frames (= depth image)
    height: int
    color_resized: bool  # colour was resampled to the depth size
    intrinsics: CameraIntrinsics
    intrinsics_source: str  # "camera_info" or "option"
    pair_tolerance_ms: float
    start_time_ns: int
    end_time_ns: int
    first_frame_ns: int
    last_frame_ns: int
    extrinsics: dict[str, Any] | None
    topics: dict[str, dict[str, Any]]  # every topic: {"type", "count"}
    metadata: dict[str, dict[str, str]]
    warnings: list[str] = field(default_factory=list)
    scenes: list[tuple[int, int]] | None = None

    @property
    def has_extrinsics(self) -> bool:
        return self.extrinsics is not None

    def to_dict(self) -> dict[str, Any]:
        return {
            "path": self.path,
            "format": self.format,
            "size_bytes": self.size_bytes,
            "frame_count": self.frame_count,
            "width": self.width,
            "height": self.height,
            "color": self.color.to_dict(),
            "depth": self.depth.to_dict(),
            "camera_info": self.camera_info.to_dict() if self.camera_info else None,
            "selected_by": self.selected_by,
            "color_resized": self.color_resized,
            "intrinsics": self.intrinsics.to_dict(),
            "intrinsics_source": self.intrinsics_source,
            "pair_tolerance_ms": self.pair_tolerance_ms,
            "time_span": {
                "start_ns": self.start_time_ns,
                "end_ns": self.end_time_ns,
                "duration_s": (self.end_time_ns - self.start_time_ns) / 1e9,
                "first_frame_ns": self.first_frame_ns,
                "last_frame_ns": self.last_frame_ns,
            },
            "has_extrinsics": self.has_extrinsics,
            "extrinsics": self.extrinsics,
            "topics": self.topics,
            "metadata": self.metadata,
            "warnings": list(self.warnings),
            "scenes": None
            if self.scenes is None
            else [{"first_frame": a, "last_frame": b, "frames": b - a + 1} for a, b in self.scenes],
        }


def log_scenes(log: Any) -> list[tuple[int, int]]:
    """The scenes of an open log (:class:`~ecgrasp.io.log_reader.RGBDLog`): frame ranges.

    Reads every frame once (one frame in memory at a time) and compares its depth with the
    first frame of the current scene on 1/16 of the pixels (:func:`ecgrasp.fusion.scene_ranges`);
    about 2 ms a 640x480 frame on top of decoding it.

    Returns
    -------
    list of (first, last)
        0-based inclusive frame indices, in log order.
    """
    return scene_ranges(fr.depth_m for fr in log.frames())
