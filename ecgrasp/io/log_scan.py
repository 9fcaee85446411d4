"""One pass over a log that reads message headers only: topics, counts, stamps, /tf_static.

Also the stamp pairing of colour and depth images (:func:`pair_by_stamp`).
"""

from __future__ import annotations

import bisect
import contextlib
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ecgrasp.errors import LogReadError
from ecgrasp.io import image_codec, topics
from ecgrasp.io.extrinsics import transform_from_msg
from ecgrasp.io.log_info import StreamInfo
from ecgrasp.io.message_source import MessageSource, RawMessage

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
TF = "tf2_msgs/msg/TFMessage"


@dataclass
class TopicScan:
    """One topic's messages as seen by the scan (stamps only for camera image topics)."""

    msgtype: str
    count: int = 0
    first: RawMessage | None = None
    stamps_ns: list[int] = field(default_factory=list)
    log_times_ns: list[int] = field(default_factory=list)

    @property
    def negative_stamps(self) -> bool:
        """Some header stamp lies before 1970: no clock a camera driver uses."""
        return any(s < 0 for s in self.stamps_ns)

    def pairing_stamps_ns(self) -> list[int]:
        """Header stamps, or log times when the driver left every stamp at zero or some stamp
        is negative (a damaged or uninitialised clock)."""
        if self.negative_stamps or not any(self.stamps_ns):
            return self.log_times_ns
        return self.stamps_ns


@dataclass
class LogScan:
    """Everything the scan collected; ``damage`` is why it stopped early (None: it did not)."""

    topics: dict[str, TopicScan]
    tf_edges: list[tuple[str, str, np.ndarray]]  # (parent, child, T_parent_from_child)
    start_time_ns: int
    end_time_ns: int
    damage: str | None
    #: damaged parts (MCAP chunks) skipped while the scan read on past them
    lost: list[str] = field(default_factory=list)

    @property
    def message_count(self) -> int:
        return sum(s.count for s in self.topics.values())

    def of_types(self, *msgtypes: str) -> list[str]:
        """Camera topics (not under /ecgrasp/) of the given types."""
        return [
            t for t, s in self.topics.items() if s.msgtype in msgtypes and topics.is_camera_topic(t)
        ]


def stamp_from_header(data: bytes | memoryview, *, cdr: bool) -> int:
    """Header stamp (ns) read straight from the serialised bytes, no decoding.

    ROS 2 CDR: 4-byte encapsulation (byte 1 = 1 for little endian), then int32 sec, uint32
    nanosec. ROS 1: uint32 seq, then uint32 sec, uint32 nsec. Either way bytes 4..12.
    """
    b = bytes(data[:12])
    if len(b) < 12:
        return 0
    order = ">" if (cdr and b[1] == 0) else "<"
    sec, nsec = struct.unpack(order + ("iI" if cdr else "II"), b[4:12])
    return int(sec) * 1_000_000_000 + int(nsec)


def scan_log(source: MessageSource) -> LogScan:
    """Read every message's topic, type and time; camera image stamps; decode /tf_static."""
    cdr = source.kind != "ros1"
    scans: dict[str, TopicScan] = {}
    tf_edges: list[tuple[str, str, np.ndarray]] = []
    t0: int | None = None
    t1: int | None = None
    for msg in source.messages():
        s = scans.get(msg.topic)
        if s is None:
            s = scans[msg.topic] = TopicScan(msg.msgtype)
        s.count += 1
        t0 = msg.log_time_ns if t0 is None else min(t0, msg.log_time_ns)
        t1 = msg.log_time_ns if t1 is None else max(t1, msg.log_time_ns)
        if s.first is None:
            s.first = msg
        if msg.msgtype in (IMAGE, COMPRESSED) and topics.is_camera_topic(msg.topic):
            s.stamps_ns.append(stamp_from_header(msg.data, cdr=cdr))
            s.log_times_ns.append(msg.log_time_ns)
        elif msg.msgtype == TF and msg.topic.endswith("tf_static"):
            tf = source.decode(msg)
            with message_fields(msg.topic, TF):
                for ts in tf.transforms:
                    T = transform_from_msg(ts.transform)
                    tf_edges.append((str(ts.header.frame_id), str(ts.child_frame_id), T))
    return LogScan(scans, tf_edges, t0 or 0, t1 or 0, source.damage, list(source.lost))


@contextlib.contextmanager
def message_fields(topic: str, msgtype: str) -> Iterator[None]:
    """Turn a decoded message that lacks the fields of its type (a corrupt schema) into a
    LogReadError instead of an AttributeError deep in the reader."""
    try:
        yield
    except (AttributeError, TypeError, ValueError, KeyError, IndexError) as err:
        raise LogReadError(
            f"a message on {topic} does not have the fields of {msgtype} "
            f"({type(err).__name__}: {err}); the log is corrupt"
        ) from err


def stream_info(source: MessageSource, topic: str, scan: TopicScan) -> tuple[StreamInfo, Any]:
    """StreamInfo of an image or camera-info topic from its first message (and that message)."""
    msg = source.decode(scan.first)
    with message_fields(topic, scan.msgtype):
        return _stream_info(msg, topic, scan)


def _stream_info(msg: Any, topic: str, scan: TopicScan) -> tuple[StreamInfo, Any]:
    frame_id = str(msg.header.frame_id)
    if scan.msgtype == IMAGE:
        w, h, enc = int(msg.width), int(msg.height), str(msg.encoding)
    elif scan.msgtype == COMPRESSED:
        enc = str(msg.format)
        payload = bytes(memoryview(msg.data))
        if "compresseddepth" in enc.lower() and not payload.startswith(b"\x89PNG"):
            payload = payload[12:]  # compressed_depth_image_transport's ConfigHeader
        size = image_codec.encoded_image_size(payload)
        if size is None:
            raise LogReadError(
                f"compressed image on {topic} ({enc!r}) is not PNG, JPEG or TIFF data"
            )
        w, h = size
    else:  # camera info
        w, h, enc = int(msg.width), int(msg.height), ""
    return StreamInfo(topic, scan.msgtype, enc, w, h, scan.count, frame_id), msg


def pair_by_stamp(
    color_ns: list[int], depth_ns: list[int], *, tolerance_ns: int
) -> list[tuple[int, int]]:
    """One-to-one pairs (colour ordinal, depth ordinal) by nearest stamp within the tolerance.

    Candidates are each depth image's nearest colour images (neighbours in time); they are
    accepted greedily by increasing gap, so each image is used at most once and the closest
    matches win. Returned sorted by depth stamp.
    """
    order = sorted(range(len(color_ns)), key=color_ns.__getitem__)
    sorted_c = [color_ns[i] for i in order]
    cands: list[tuple[int, int, int]] = []
    for j, t in enumerate(depth_ns):
        k = bisect.bisect_left(sorted_c, t)
        for kk in (k - 2, k - 1, k, k + 1):
            if 0 <= kk < len(sorted_c):
                gap = abs(sorted_c[kk] - t)
                if gap <= tolerance_ns:
                    cands.append((gap, j, order[kk]))
    cands.sort()
    used_c: set[int] = set()
    used_d: set[int] = set()
    pairs: list[tuple[int, int]] = []
    for _, j, i in cands:
        if i in used_c or j in used_d:
            continue
        used_c.add(i)
        used_d.add(j)
        pairs.append((i, j))
    pairs.sort(key=lambda p: (depth_ns[p[1]], p[1]))
    return pairs
