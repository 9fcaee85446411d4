"""Open a recorded RGB-D log (ROS 2 MCAP / rosbag2 directory / ROS 1 bag) and stream frames.

:func:`open_log` scans the log once (message headers only, no pixel decoding) to find the
camera streams (:mod:`ecgrasp.io.topics`), check what can be checked before any frame is read
(encodings, sizes against the camera info, registration of depth to colour, calibration), pair
colour and depth images by nearest header timestamp, and chain the extrinsics. Then
:meth:`RGBDLog.frames` streams the pairs as :class:`~ecgrasp.camera.RGBDFrame` records, decoding
one colour + depth pair at a time (:mod:`ecgrasp.io.image_codec`).

Every problem with the input is a :class:`~ecgrasp.errors.LogReadError` (or
:class:`~ecgrasp.errors.ConfigError` for a bad calibration file) with a one-line message; a
truncated MCAP yields the frames before the damage and says so in :attr:`RGBDLog.warnings`.
"""

from __future__ import annotations

import bisect
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ecgrasp.camera import CameraIntrinsics, RGBDFrame
from ecgrasp.errors import LogReadError
from ecgrasp.io import image_codec, topics
from ecgrasp.io.extrinsics import chain_static_tf, load_extrinsics, transform_from_msg
from ecgrasp.io.message_source import MessageSource, RawMessage

DEFAULT_PAIR_TOLERANCE_MS = 20.0

_IMAGE = "sensor_msgs/msg/Image"
_COMPRESSED = "sensor_msgs/msg/CompressedImage"
_TF = "tf2_msgs/msg/TFMessage"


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
    """What :meth:`RGBDLog.describe` reports (``ecgrasp info``)."""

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
    start_time_ns: int  # first / last message of the whole log (log time)
    end_time_ns: int
    first_frame_ns: int  # first / last paired frame (depth header stamp)
    last_frame_ns: int
    extrinsics: dict[str, Any] | None  # {"source", "base_frame", "camera_frame", "T_..."}
    topics: dict[str, dict[str, Any]]  # every topic: {"type", "count"}
    metadata: dict[str, dict[str, str]]
    warnings: list[str] = field(default_factory=list)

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
        }


@dataclass
class _TopicScan:
    msgtype: str
    count: int = 0
    first: RawMessage | None = None
    stamps_ns: list[int] = field(default_factory=list)  # image topics only
    log_times_ns: list[int] = field(default_factory=list)


def _stamp_from_header(data: bytes | memoryview, *, cdr: bool) -> int:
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


def _attr(msg: Any, *names: str) -> Any:
    for n in names:
        if hasattr(msg, n):
            return getattr(msg, n)
    raise AttributeError(names[0])


def _header_ns(msg: Any) -> int:
    st = msg.header.stamp
    return int(st.sec) * 1_000_000_000 + int(st.nanosec)


def _list_topics(names: list[str]) -> str:
    return ", ".join(sorted(names)) if names else "none"


def _pair(color_ns: list[int], depth_ns: list[int], *, tolerance_ns: int) -> list[tuple[int, int]]:
    """One-to-one pairs (colour ordinal, depth ordinal) by nearest stamp within the tolerance.

    Candidate pairs are each depth image's nearest colour images (both neighbours in time);
    they are accepted greedily by increasing gap, so each image is used at most once and the
    closest matches win. Returned sorted by depth stamp.
    """
    order = sorted(range(len(color_ns)), key=color_ns.__getitem__)
    sorted_c = [color_ns[i] for i in order]
    cands: list[tuple[int, int, int]] = []
    for j, t in enumerate(depth_ns):
        k = bisect.bisect_left(sorted_c, t)
        for kk in (k - 1, k, k + 1):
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


def _open_source(p: Path) -> MessageSource:
    from ecgrasp.io.mcap_source import MCAP_MAGIC, McapSource
    from ecgrasp.io.ros1_bag import ROSBAG_MAGIC, Ros1BagSource

    if p.is_dir():
        return McapSource(p)
    with p.open("rb") as fh:
        head = fh.read(16)
    if head.startswith(MCAP_MAGIC):
        return McapSource(p)
    if head.startswith(ROSBAG_MAGIC):
        return Ros1BagSource(p)
    if not head:
        raise LogReadError(f"{p} is empty (0 bytes)")
    if p.suffix == ".mcap":
        return McapSource(p)  # raises its "not an MCAP file" message
    if p.suffix == ".bag":
        return Ros1BagSource(p)
    raise LogReadError(
        f"{p} is neither an MCAP file nor a ROS 1 bag (unknown magic bytes); "
        "ecgrasp reads .mcap files, rosbag2 directories and ROS 1 .bag files"
    )


class RGBDLog:
    """An opened RGB-D log; use :func:`open_log` (a context manager)."""

    def __init__(
        self,
        path: str | Path,
        *,
        color_topic: str | None = None,
        depth_topic: str | None = None,
        info_topic: str | None = None,
        extrinsics_path: str | Path | None = None,
        intrinsics: CameraIntrinsics | None = None,
        pair_tolerance_ms: float = DEFAULT_PAIR_TOLERANCE_MS,
        base_frame: str | None = None,
    ) -> None:
        from ecgrasp.io.mcap_source import file_size

        p = Path(path)
        if not p.exists():
            raise LogReadError(f"{p} does not exist; pass a .mcap file, rosbag2 directory or .bag")
        if pair_tolerance_ms < 0:
            raise LogReadError(f"pair tolerance must be >= 0 ms, got {pair_tolerance_ms}")
        self.path = p
        self.warnings: list[str] = []
        self._source = _open_source(p)
        try:
            self._size_bytes = file_size(p)
            self._setup(
                color_topic=color_topic,
                depth_topic=depth_topic,
                info_topic=info_topic,
                extrinsics_path=extrinsics_path,
                intrinsics=intrinsics,
                pair_tolerance_ms=float(pair_tolerance_ms),
                base_frame=base_frame,
            )
        except BaseException:
            self._source.close()
            raise

    # -- context manager ---------------------------------------------------------------------
    def __enter__(self) -> RGBDLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._source.close()

    @property
    def metadata(self) -> dict[str, dict[str, str]]:
        """MCAP metadata records by name (``{}`` for ROS 1 bags)."""
        return dict(self._source.metadata)

    def describe(self) -> LogInfo:
        """What the scan found: streams, frame count, intrinsics, time span, extrinsics."""
        return self._info

    # -- the scan ----------------------------------------------------------------------------
    def _scan(self) -> tuple[dict[str, _TopicScan], list[tuple[str, str, np.ndarray]], int, int]:
        cdr = self._source.kind != "ros1"
        scans: dict[str, _TopicScan] = {}
        tf_edges: list[tuple[str, str, np.ndarray]] = []
        t0: int | None = None
        t1: int | None = None
        for msg in self._source.messages():
            s = scans.get(msg.topic)
            if s is None:
                s = scans[msg.topic] = _TopicScan(msg.msgtype)
            s.count += 1
            t0 = msg.log_time_ns if t0 is None else min(t0, msg.log_time_ns)
            t1 = msg.log_time_ns if t1 is None else max(t1, msg.log_time_ns)
            if s.first is None:
                s.first = msg
            if msg.msgtype in (_IMAGE, _COMPRESSED) and topics.is_camera_topic(msg.topic):
                s.stamps_ns.append(_stamp_from_header(msg.data, cdr=cdr))
                s.log_times_ns.append(msg.log_time_ns)
            elif msg.msgtype == _TF and msg.topic.endswith("tf_static"):
                tf = self._source.decode(msg)
                for ts in tf.transforms:
                    T = transform_from_msg(ts.transform)
                    tf_edges.append((ts.header.frame_id, ts.child_frame_id, T))
        return scans, tf_edges, t0 or 0, t1 or 0

    def _stream_info(self, topic: str, s: _TopicScan) -> tuple[StreamInfo, Any]:
        """StreamInfo of an image or camera-info topic from its first (decoded) message."""
        msg = self._source.decode(s.first)
        frame_id = str(msg.header.frame_id)
        if s.msgtype == _IMAGE:
            w, h, enc = int(msg.width), int(msg.height), str(msg.encoding)
        elif s.msgtype == _COMPRESSED:
            enc = str(msg.format)
            payload = bytes(memoryview(msg.data))
            if "compresseddepth" in enc.lower() and not payload.startswith(b"\x89PNG"):
                payload = payload[12:]
            size = image_codec.encoded_image_size(payload)
            if size is None:
                raise LogReadError(
                    f"compressed image on {topic} ({enc!r}) is not PNG, JPEG or TIFF data"
                )
            w, h = size
        else:  # camera info
            w, h, enc = int(msg.width), int(msg.height), ""
        return StreamInfo(topic, s.msgtype, enc, w, h, s.count, frame_id), msg

    def _setup(
        self,
        *,
        color_topic: str | None,
        depth_topic: str | None,
        info_topic: str | None,
        extrinsics_path: str | Path | None,
        intrinsics: CameraIntrinsics | None,
        pair_tolerance_ms: float,
        base_frame: str | None,
    ) -> None:
        scans, tf_edges, t0, t1 = self._scan()
        damage = self._source.damage
        total = sum(s.count for s in scans.values())
        if total == 0:
            if damage:
                raise LogReadError(
                    f"{self.path} is truncated or damaged before its first complete message "
                    f"({damage}); nothing is readable"
                )
            raise LogReadError(f"{self.path} is an empty log: it contains no messages")
        damage_note = f" (the log is truncated or damaged: {damage})" if damage else ""

        image_topics = [
            t
            for t, s in scans.items()
            if s.msgtype in (_IMAGE, _COMPRESSED) and topics.is_camera_topic(t)
        ]
        info_topics = [
            t
            for t, s in scans.items()
            if s.msgtype == topics.CAMERA_INFO_TYPE and topics.is_camera_topic(t)
        ]
        for opt, t, kinds in (
            ("--color-topic", color_topic, (_IMAGE, _COMPRESSED)),
            ("--depth-topic", depth_topic, (_IMAGE, _COMPRESSED)),
            ("--info-topic", info_topic, (topics.CAMERA_INFO_TYPE,)),
        ):
            if t is None:
                continue
            if t not in scans:
                listed = info_topics if opt == "--info-topic" else image_topics
                raise LogReadError(
                    f"{opt} {t} is not in {self.path} (found: {_list_topics(listed)})"
                )
            if scans[t].msgtype not in kinds or not topics.is_camera_topic(t):
                raise LogReadError(f"{opt} {t} carries {scans[t].msgtype}, not {kinds[0]}")

        # Roles from the first message of each image topic.
        firsts: dict[str, tuple[StreamInfo, Any]] = {}
        roles: dict[str, str] = {}
        for t in image_topics:
            si, _ = firsts[t] = self._stream_info(t, scans[t])
            if si.msgtype == _IMAGE:
                role = image_codec.encoding_role(si.encoding)
                if role is None:  # unknown encoding: guess from the name, fail when chosen
                    role = "depth" if "depth" in t.lower() else "color"
            else:
                role = image_codec.compressed_role(si.encoding)
            roles[t] = role
        if color_topic:
            roles[color_topic] = "color"
        if depth_topic:
            roles[depth_topic] = "depth"

        sel = topics.select_topics(
            roles,
            info_topics,
            color_topic=color_topic,
            depth_topic=depth_topic,
            info_topic=info_topic,
        )
        if isinstance(sel, str):
            found = _list_topics(image_topics)
            if sel == "no depth":
                raise LogReadError(
                    f"{self.path} has no depth image stream (image topics found: {found})"
                    f"{damage_note}; {topics.RECORD_HINT}"
                )
            if sel == "no color":
                raise LogReadError(
                    f"{self.path} has no colour image stream (image topics found: {found})"
                    f"{damage_note}; record the colour camera's image topic or pass --color-topic"
                )
            raise LogReadError(
                f"{self.path} has several candidate colour/depth streams ({found}); "
                "choose with --color-topic and --depth-topic"
            )
        self.warnings.extend(sel.notes)
        color_si, _ = firsts[sel.color]
        depth_si, _ = firsts[sel.depth]
        self._color_si, self._depth_si = color_si, depth_si

        # Encodings: each chosen stream must be decodable in its role.
        for si, role in ((color_si, "color"), (depth_si, "depth")):
            what = f"{'colour' if role == 'color' else 'depth'} image on {si.topic}"
            if si.msgtype == _IMAGE:
                enc_role = image_codec.encoding_role(si.encoding)
                if enc_role is None:
                    supported = ", ".join(
                        k for k, v in image_codec.ENCODINGS.items() if v.role == role
                    )
                    raise LogReadError(
                        f"{what} has the unsupported encoding {si.encoding!r} "
                        f"(supported {role} encodings: {supported})"
                    )
                if enc_role != role:
                    raise LogReadError(
                        f"{what} has encoding {si.encoding!r}, which is {enc_role}, not {role}; "
                        "check --color-topic/--depth-topic"
                    )
            elif image_codec.compressed_role(si.encoding) != role and role == "depth":
                raise LogReadError(f"{what} has format {si.encoding!r}, which is not depth")
            image_codec.check_size(si.width, si.height, what=what)

        # Registration of depth to colour.
        same_frame = color_si.frame_id == depth_si.frame_id and color_si.frame_id != ""
        same_size = (color_si.width, color_si.height) == (depth_si.width, depth_si.height)
        aligned_name = any(h in depth_si.topic for h in topics.REGISTERED_HINTS)
        if not same_frame and not (same_size and (aligned_name or not depth_si.frame_id)):
            raise LogReadError(
                f"depth on {depth_si.topic} (frame '{depth_si.frame_id}', "
                f"{depth_si.width}x{depth_si.height}) is not registered to colour on "
                f"{color_si.topic} (frame '{color_si.frame_id}', "
                f"{color_si.width}x{color_si.height}); {topics.RECORD_HINT}"
            )
        self._resize_color = not same_size
        if self._resize_color:
            ar_c = color_si.width / color_si.height
            ar_d = depth_si.width / depth_si.height
            if abs(ar_c / ar_d - 1.0) > 0.01:
                raise LogReadError(
                    f"colour on {color_si.topic} is {color_si.width}x{color_si.height} and depth "
                    f"on {depth_si.topic} is {depth_si.width}x{depth_si.height}: same optical "
                    f"frame but different aspect ratios, so they cannot be registered; "
                    f"{topics.RECORD_HINT}"
                )
            self.warnings.append(
                f"colour {color_si.width}x{color_si.height} is resized to the depth size "
                f"{depth_si.width}x{depth_si.height} (same optical frame '{depth_si.frame_id}')"
            )

        # Intrinsics of the depth grid.
        info_si: StreamInfo | None = None
        if sel.info is not None:
            info_si, info_msg = self._stream_info(sel.info, scans[sel.info])
        dw, dh = depth_si.width, depth_si.height
        if intrinsics is not None:
            K_src = "option"
            iw, ih = intrinsics.width or dw, intrinsics.height or dh
            base = CameraIntrinsics(
                width=iw,
                height=ih,
                fx=intrinsics.fx,
                fy=intrinsics.fy,
                cx=intrinsics.cx,
                cy=intrinsics.cy,
                distortion_model=intrinsics.distortion_model,
                distortion=intrinsics.distortion,
            )
            size_from = "--intrinsics"
        else:
            if info_si is None:
                raise LogReadError(
                    f"no camera_info topic for {depth_si.topic} in {self.path} (camera_info "
                    f"topics: {_list_topics(info_topics)}); pass --info-topic, or "
                    "--intrinsics fx,fy,cx,cy"
                )
            K = [float(v) for v in _attr(info_msg, "k", "K")]
            if len(K) != 9 or K[0] == 0.0:
                raise LogReadError(
                    f"camera_info on {info_si.topic} is uncalibrated (K is all zero); pass "
                    "--intrinsics fx,fy,cx,cy (pixels) or a calibration file"
                )
            dist = tuple(float(v) for v in _attr(info_msg, "d", "D"))
            iw = info_si.width or dw
            ih = info_si.height or dh
            base = CameraIntrinsics(
                width=iw,
                height=ih,
                fx=K[0],
                fy=K[4],
                cx=K[2],
                cy=K[5],
                distortion_model=str(info_msg.distortion_model),
                distortion=dist,
            )
            K_src = "camera_info"
            size_from = f"camera_info on {info_si.topic}"
        if (iw, ih) == (dw, dh):
            self._intrinsics = base
        elif self._resize_color and (iw, ih) == (color_si.width, color_si.height):
            self._intrinsics = base.scaled(dw, dh)
        else:
            raise LogReadError(
                f"depth image on {depth_si.topic} is {dw}x{dh} but {size_from} says {iw}x{ih}; "
                "pass the camera_info of the depth (registered) image with --info-topic"
            )

        # Pairing by header stamp (log time when a stream has no stamps).
        def stamps(s: _TopicScan) -> list[int]:
            return s.stamps_ns if any(s.stamps_ns) else s.log_times_ns

        c_ns = stamps(scans[sel.color])
        d_ns = stamps(scans[sel.depth])
        tol_ns = round(pair_tolerance_ms * 1e6)
        pairs = _pair(c_ns, d_ns, tolerance_ns=tol_ns)
        if not pairs:
            if damage:
                raise LogReadError(
                    f"{self.path} is truncated or damaged before its first complete frame "
                    f"({damage}); nothing is readable"
                )
            raise LogReadError(
                f"no colour image on {sel.color} has a depth image on {sel.depth} within "
                f"{pair_tolerance_ms:g} ms ({len(c_ns)} colour, {len(d_ns)} depth images); "
                "check the recording's clocks or raise the pair tolerance"
            )
        unpaired_c = len(c_ns) - len(pairs)
        unpaired_d = len(d_ns) - len(pairs)
        if unpaired_c or unpaired_d:
            self.warnings.append(
                f"{unpaired_c} colour and {unpaired_d} depth images had no partner within "
                f"{pair_tolerance_ms:g} ms and are skipped"
            )
        if damage:
            self.warnings.append(
                f"{self.path} is truncated or damaged ({damage}); using the {len(pairs)} frames "
                "before the damage"
            )
        self._pairs = pairs
        self._depth_stamps = d_ns
        self._color_stamps = c_ns

        # Extrinsics.
        extr: dict[str, Any] | None = None
        self._T_base_from_camera: np.ndarray | None = None
        if extrinsics_path is not None:
            T = load_extrinsics(extrinsics_path)
            extr = {
                "source": "file",
                "path": str(extrinsics_path),
                "base_frame": "base",
                "camera_frame": depth_si.frame_id,
            }
            self._T_base_from_camera = T
            if tf_edges:
                self.warnings.append(
                    f"the log has /tf_static, but --extrinsics {extrinsics_path} is used instead"
                )
        elif tf_edges:
            chained = chain_static_tf(tf_edges, depth_si.frame_id, base_frame=base_frame)
            if chained is None:
                self.warnings.append(
                    f"/tf_static has no transform chain to the camera frame "
                    f"'{depth_si.frame_id}'; no extrinsics (the table frame will come from the "
                    "plane)"
                )
            else:
                bframe, T = chained
                extr = {
                    "source": "tf_static",
                    "base_frame": bframe,
                    "camera_frame": depth_si.frame_id,
                }
                self._T_base_from_camera = T
        if extr is not None:
            extr["T_base_from_camera"] = self._T_base_from_camera.tolist()

        self._info = LogInfo(
            path=str(self.path),
            format=self._source.kind,
            size_bytes=self._size_bytes,
            color=color_si,
            depth=depth_si,
            camera_info=info_si,
            selected_by=str(sel.preset),
            frame_count=len(pairs),
            width=dw,
            height=dh,
            color_resized=self._resize_color,
            intrinsics=self._intrinsics,
            intrinsics_source=K_src,
            pair_tolerance_ms=pair_tolerance_ms,
            start_time_ns=t0,
            end_time_ns=t1,
            first_frame_ns=d_ns[pairs[0][1]],
            last_frame_ns=d_ns[pairs[-1][1]],
            extrinsics=extr,
            topics={t: {"type": s.msgtype, "count": s.count} for t, s in sorted(scans.items())},
            metadata=self.metadata,
            warnings=self.warnings,
        )

    # -- frames ------------------------------------------------------------------------------
    def frames(self) -> Iterator[RGBDFrame]:
        """Stream the registered colour + depth frames, one decoded pair at a time.

        Yields
        ------
        RGBDFrame
            ``color_rgb`` (H, W, 3) uint8 RGB, ``depth_m`` (H, W) float32 metres (NaN = no
            reading), the depth grid's intrinsics, ``log_time_ns`` = depth header stamp.
        """
        c_topic, d_topic = self._color_si.topic, self._depth_si.topic
        want_c = {i: k for k, (i, _) in enumerate(self._pairs)}
        want_d = {j: k for k, (_, j) in enumerate(self._pairs)}
        pending: dict[int, dict[str, RawMessage]] = {}
        ordinal = {c_topic: 0, d_topic: 0}
        next_k = 0
        # The scan checked the CRCs already; reading the same file again need not.
        for msg in self._source.messages(topics={c_topic, d_topic}, check_crcs=False):
            n = ordinal[msg.topic]
            ordinal[msg.topic] = n + 1
            # A topic can be both colour and depth only by user choice; then it is colour.
            k = (want_c if msg.topic == c_topic else want_d).get(n)
            if k is None:
                continue
            slot = pending.setdefault(k, {})
            slot["color" if msg.topic == c_topic else "depth"] = msg
            while next_k in pending and len(pending[next_k]) == 2:
                got = pending.pop(next_k)
                yield self._frame(next_k, got["color"], got["depth"])
                next_k += 1
        if next_k < len(self._pairs) and self._source.damage:
            note = f"reading stopped at damage after {next_k} frames ({self._source.damage})"
            if note not in self.warnings:
                self.warnings.append(note)

    def _decode(self, msg: RawMessage, si: StreamInfo, role: str, index: int) -> np.ndarray:
        m = self._source.decode(msg)
        what = f"{'colour' if role == 'color' else 'depth'} image {index} on {si.topic}"
        if si.msgtype == _IMAGE:
            if (int(m.width), int(m.height)) != (si.width, si.height):
                raise LogReadError(
                    f"{what} is {m.width}x{m.height} but the first one was "
                    f"{si.width}x{si.height}; ecgrasp needs a fixed image size per stream"
                )
            return image_codec.decode_image(
                encoding=str(m.encoding),
                width=int(m.width),
                height=int(m.height),
                step=int(m.step),
                is_bigendian=bool(m.is_bigendian),
                data=m.data,
                role=role,
                what=what,
            )
        img = image_codec.decode_compressed(format=str(m.format), data=m.data, role=role, what=what)
        if (img.shape[1], img.shape[0]) != (si.width, si.height):
            raise LogReadError(
                f"{what} is {img.shape[1]}x{img.shape[0]} but the first one was "
                f"{si.width}x{si.height}; ecgrasp needs a fixed image size per stream"
            )
        return img

    def _frame(self, k: int, c_msg: RawMessage, d_msg: RawMessage) -> RGBDFrame:
        i, j = self._pairs[k]
        color = self._decode(c_msg, self._color_si, "color", k)
        depth = self._decode(d_msg, self._depth_si, "depth", k)
        if self._resize_color:
            import cv2

            h, w = depth.shape
            interp = cv2.INTER_AREA if color.shape[1] > w else cv2.INTER_LINEAR
            color = np.ascontiguousarray(cv2.resize(color, (w, h), interpolation=interp))
        T = self._T_base_from_camera
        return RGBDFrame(
            index=k,
            log_time_ns=int(self._depth_stamps[j]),
            color_rgb=color,
            depth_m=depth,
            intrinsics=self._intrinsics,
            camera_frame_id=self._depth_si.frame_id,
            T_base_from_camera=None if T is None else T.copy(),
            extras={
                "color_time_ns": int(self._color_stamps[i]),
                "color_topic": self._color_si.topic,
                "depth_topic": self._depth_si.topic,
            },
        )


def open_log(
    path: str | Path,
    *,
    color_topic: str | None = None,
    depth_topic: str | None = None,
    info_topic: str | None = None,
    extrinsics_path: str | Path | None = None,
    intrinsics: CameraIntrinsics | None = None,
    pair_tolerance_ms: float = DEFAULT_PAIR_TOLERANCE_MS,
    base_frame: str | None = None,
) -> RGBDLog:
    """Open an RGB-D log for reading (use as a context manager).

    Parameters
    ----------
    path : str or Path
        A ROS 2 ``.mcap`` file, a rosbag2 directory (with ``metadata.yaml``, MCAP storage) or
        a ROS 1 ``.bag`` file.
    color_topic, depth_topic, info_topic : str, optional
        Override topic discovery (:mod:`ecgrasp.io.topics`).
    extrinsics_path : str or Path, optional
        YAML/JSON file with a 4x4 ``T_base_from_camera`` (metres); wins over ``/tf_static``.
    intrinsics : CameraIntrinsics, optional
        Use these instead of the camera info (width/height 0 = the depth image's size).
    pair_tolerance_ms : float
        Largest colour-depth stamp gap paired into one frame.
    base_frame : str, optional
        The TF frame to express the camera in (default ``base_link``/``base``/``world``/root).

    Raises
    ------
    LogReadError
        Missing, empty, truncated-before-anything, corrupt or unsupported log; no usable
        streams; sizes that disagree; uncalibrated camera info.
    ConfigError
        A bad extrinsics file.
    """
    return RGBDLog(
        path,
        color_topic=color_topic,
        depth_topic=depth_topic,
        info_topic=info_topic,
        extrinsics_path=extrinsics_path,
        intrinsics=intrinsics,
        pair_tolerance_ms=pair_tolerance_ms,
        base_frame=base_frame,
    )
