"""Open a recorded RGB-D log (ROS 2 MCAP / rosbag2 directory / ROS 1 bag) and stream frames.

:func:`open_log` scans the log once (:mod:`ecgrasp.io.log_scan`: message headers only, no pixel
decoding), then, before any frame is read: finds the camera streams (:mod:`ecgrasp.io.topics`),
checks their encodings, the registration of depth to colour and the sizes against the camera
info, pairs colour and depth images by nearest header stamp, and chains the extrinsics
(:mod:`ecgrasp.io.extrinsics`). :meth:`RGBDLog.frames` then streams the pairs as
:class:`~ecgrasp.camera.RGBDFrame` records, decoding one colour + depth pair at a time
(:mod:`ecgrasp.io.image_codec`).

Every problem with the input is a :class:`~ecgrasp.errors.LogReadError` (or
:class:`~ecgrasp.errors.ConfigError` for a bad calibration file) with a one-line message; a
truncated MCAP yields the frames before the damage and says so in :attr:`RGBDLog.warnings`.
"""

from __future__ import annotations

from collections.abc import Collection, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ecgrasp.camera import CameraIntrinsics, RGBDFrame, intrinsics_problem
from ecgrasp.errors import ConfigError, LogReadError
from ecgrasp.io import image_codec, topics
from ecgrasp.io.extrinsics import chain_static_tf, check_rigid, load_extrinsics
from ecgrasp.io.log_info import LogInfo, StreamInfo
from ecgrasp.io.log_scan import (
    COMPRESSED,
    IMAGE,
    LogScan,
    message_fields,
    pair_by_stamp,
    scan_log,
    stream_info,
)
from ecgrasp.io.message_source import MessageSource, RawMessage

__all__ = ["DEFAULT_PAIR_TOLERANCE_MS", "LogInfo", "RGBDLog", "StreamInfo", "open_log"]

DEFAULT_PAIR_TOLERANCE_MS = 20.0


def _attr(msg: Any, *names: str) -> Any:
    """The first of ``names`` that ``msg`` has (ROS 2 ``k`` vs ROS 1 ``K``)."""
    for n in names:
        if hasattr(msg, n):
            return getattr(msg, n)
    raise AttributeError(names[0])


def _camera_info_intrinsics(
    info_si: StreamInfo, info_msg: Any, width: int, height: int
) -> CameraIntrinsics:
    """Intrinsics of a CameraInfo (ROS 2 ``k``/``d`` or ROS 1 ``K``/``D``); size 0 → given."""
    K = [float(v) for v in _attr(info_msg, "k", "K")]
    if len(K) != 9:
        raise LogReadError(f"camera_info on {info_si.topic} has {len(K)} numbers in K, not 9")
    if not any(K):  # (a zero focal length alone is named by intrinsics_problem)
        raise LogReadError(
            f"camera_info on {info_si.topic} is uncalibrated (K is all zero); pass "
            "--intrinsics fx,fy,cx,cy (pixels) or a calibration file"
        )
    return CameraIntrinsics(
        width=info_si.width or width,
        height=info_si.height or height,
        fx=K[0],
        fy=K[4],
        cx=K[2],
        cy=K[5],
        distortion_model=str(info_msg.distortion_model),
        distortion=tuple(float(v) for v in _attr(info_msg, "d", "D")),
    )


def _list_topics(names: list[str]) -> str:
    return ", ".join(sorted(names)) if names else "none"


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
        return Ros1BagSource(p)  # raises its "not a ROS 1 bag" message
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
        max_image_pixels: int = image_codec.DEFAULT_MAX_IMAGE_PIXELS,
    ) -> None:
        from ecgrasp.io.input_path import check_input_path
        from ecgrasp.io.mcap_source import file_size

        p = check_input_path(path)
        if not pair_tolerance_ms >= 0:
            raise LogReadError(f"pair tolerance must be >= 0 ms, got {pair_tolerance_ms}")
        if not (isinstance(max_image_pixels, int) and max_image_pixels > 0):
            raise LogReadError(
                f"max_image_pixels must be a positive integer, got {max_image_pixels}"
            )
        self._max_image_pixels = max_image_pixels
        self.path = p
        self.warnings: list[str] = []
        self._source = _open_source(p)
        try:
            scan = scan_log(self._source)
            self._check_not_empty(scan)
            sel = self._choose_streams(scan, color_topic, depth_topic, info_topic)
            self._check_registration()
            info_si, K_source = self._intrinsics(scan, sel, intrinsics)
            self._pair(scan, sel, float(pair_tolerance_ms))
            extrinsics = self._extrinsics(scan, extrinsics_path, base_frame)
            self._info = LogInfo(
                path=str(p),
                format=self._source.kind,
                size_bytes=file_size(p),
                color=self._color_si,
                depth=self._depth_si,
                camera_info=info_si,
                selected_by=str(sel.preset),
                frame_count=len(self._pairs),
                width=self._depth_si.width,
                height=self._depth_si.height,
                color_resized=self._resize_color,
                intrinsics=self._intrinsics_out,
                intrinsics_source=K_source,
                pair_tolerance_ms=float(pair_tolerance_ms),
                start_time_ns=scan.start_time_ns,
                end_time_ns=scan.end_time_ns,
                first_frame_ns=self._depth_ns[self._pairs[0][1]],
                last_frame_ns=self._depth_ns[self._pairs[-1][1]],
                extrinsics=extrinsics,
                topics={
                    t: {"type": s.msgtype, "count": s.count} for t, s in sorted(scan.topics.items())
                },
                metadata=self.metadata,
                warnings=self.warnings,
            )
        except BaseException:
            self._source.close()
            raise

    # -- context manager / accessors ---------------------------------------------------------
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

    # -- checks made at open -----------------------------------------------------------------
    def _check_not_empty(self, scan: LogScan) -> None:
        if scan.message_count:
            return
        if scan.damage:
            raise LogReadError(
                f"{self.path} is truncated or damaged before its first complete message "
                f"({scan.damage}); nothing is readable"
            )
        raise LogReadError(f"{self.path} is an empty log: it contains no messages")

    def _choose_streams(
        self,
        scan: LogScan,
        color_topic: str | None,
        depth_topic: str | None,
        info_topic: str | None,
    ) -> topics.Selection:
        """Pick the colour/depth/info topics and check the chosen images can be decoded."""
        image_topics = scan.of_types(IMAGE, COMPRESSED)
        info_topics = scan.of_types(topics.CAMERA_INFO_TYPE)
        if color_topic is not None and color_topic == depth_topic:
            raise LogReadError(
                f"--color-topic and --depth-topic are both {color_topic}; name two topics"
            )
        for opt, t, kinds in (
            ("--color-topic", color_topic, (IMAGE, COMPRESSED)),
            ("--depth-topic", depth_topic, (IMAGE, COMPRESSED)),
            ("--info-topic", info_topic, (topics.CAMERA_INFO_TYPE,)),
        ):
            if t is None:
                continue
            if t not in scan.topics:
                listed = info_topics if opt == "--info-topic" else image_topics
                raise LogReadError(
                    f"{opt} {t} is not in {self.path} (found: {_list_topics(listed)})"
                )
            if not topics.is_camera_topic(t):
                raise LogReadError(
                    f"{opt} {t} is one of ecgrasp's own channels ({topics.RESERVED_PREFIX}...), "
                    "never a camera stream"
                )
            if scan.topics[t].msgtype not in kinds:
                raise LogReadError(f"{opt} {t} carries {scan.topics[t].msgtype}, not {kinds[0]}")

        # Roles from the first message of each image topic.
        firsts: dict[str, StreamInfo] = {}
        roles: dict[str, str] = {}
        for t in image_topics:
            si = firsts[t] = stream_info(self._source, t, scan.topics[t])[0]
            if si.msgtype == IMAGE:
                role = image_codec.encoding_role(si.encoding)
                if role is None:  # unknown encoding: guess from the name, fail when chosen
                    role = "depth" if "depth" in t.lower() else "color"
            else:
                role = image_codec.compressed_role(si.encoding, t)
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
            damage = f" (the log is truncated or damaged: {scan.damage})" if scan.damage else ""
            if sel == "no depth":
                raise LogReadError(
                    f"{self.path} has no depth image stream (image topics found: {found})"
                    f"{damage}; {topics.RECORD_HINT}"
                )
            if sel == "no color":
                raise LogReadError(
                    f"{self.path} has no colour image stream (image topics found: {found})"
                    f"{damage}; record the colour camera's image topic or pass --color-topic"
                )
            raise LogReadError(
                f"{self.path} has several candidate colour/depth streams ({found}); "
                "choose with --color-topic and --depth-topic"
            )
        self.warnings.extend(sel.notes)
        self._color_si, self._depth_si = firsts[sel.color], firsts[sel.depth]
        for si, role in ((self._color_si, "color"), (self._depth_si, "depth")):
            self._check_decodable(si, role)
            self._check_budget(si, role)
        return sel

    @staticmethod
    def _check_decodable(si: StreamInfo, role: str) -> None:
        what = f"{'colour' if role == 'color' else 'depth'} image on {si.topic}"
        if si.msgtype == IMAGE:
            enc_role = image_codec.encoding_role(si.encoding)
            if enc_role is None:
                supported = ", ".join(k for k, v in image_codec.ENCODINGS.items() if v.role == role)
                raise LogReadError(
                    f"{what} has the unsupported encoding {si.encoding!r} "
                    f"(supported {role} encodings: {supported})"
                )
            if enc_role != role:
                raise LogReadError(
                    f"{what} has encoding {si.encoding!r}, which is {enc_role}, not {role}; "
                    "check --color-topic/--depth-topic"
                )
        elif role == "depth" and image_codec.compressed_role(si.encoding, si.topic) != "depth":
            raise LogReadError(f"{what} has format {si.encoding!r}, which is not depth")
        image_codec.check_size(si.width, si.height, what=what)

    def _check_budget(self, si: StreamInfo, role: str) -> None:
        """The stream's image size (from its first header) within the per-image budget."""
        if si.width * si.height > self._max_image_pixels:
            what = f"the {'colour' if role == 'color' else 'depth'} image on {si.topic}"
            raise LogReadError(
                f"{what} is {si.width}x{si.height} = {si.width * si.height / 1e6:.1f} Mpx, over "
                f"the per-image budget of {self._max_image_pixels / 1e6:.1f} Mpx (checked from "
                "its header, before decoding); raise [reader] max_image_pixels if the camera is"
                " real"
            )

    def _check_registration(self) -> None:
        """Depth must be in the colour camera's frame; resize colour of another resolution."""
        c, d = self._color_si, self._depth_si
        same_frame = c.frame_id == d.frame_id and c.frame_id != ""
        same_size = (c.width, c.height) == (d.width, d.height)
        aligned_name = any(h in d.topic for h in topics.REGISTERED_HINTS)
        if not same_frame and not (same_size and (aligned_name or not d.frame_id)):
            raise LogReadError(
                f"depth on {d.topic} (frame '{d.frame_id}', {d.width}x{d.height}) is not "
                f"registered to colour on {c.topic} (frame '{c.frame_id}', "
                f"{c.width}x{c.height}); {topics.RECORD_HINT}"
            )
        self._resize_color = not same_size
        if not self._resize_color:
            return
        if abs((c.width / c.height) / (d.width / d.height) - 1.0) > 0.01:
            raise LogReadError(
                f"colour on {c.topic} is {c.width}x{c.height} and depth on {d.topic} is "
                f"{d.width}x{d.height}: same optical frame but different aspect ratios, so "
                f"they cannot be registered; {topics.RECORD_HINT}"
            )
        self.warnings.append(
            f"colour {c.width}x{c.height} is resized to the depth size {d.width}x{d.height} "
            f"(same optical frame '{d.frame_id}')"
        )

    def _intrinsics(
        self, scan: LogScan, sel: topics.Selection, given: CameraIntrinsics | None
    ) -> tuple[StreamInfo | None, str]:
        """Intrinsics of the depth grid, from the option or the camera info; checks sizes."""
        info_si: StreamInfo | None = None
        info_msg: Any = None
        if sel.info is not None:
            info_si, info_msg = stream_info(self._source, sel.info, scan.topics[sel.info])
        dw, dh = self._depth_si.width, self._depth_si.height
        if given is not None:
            base = CameraIntrinsics(
                width=given.width or dw,
                height=given.height or dh,
                fx=given.fx,
                fy=given.fy,
                cx=given.cx,
                cy=given.cy,
                distortion_model=given.distortion_model,
                distortion=given.distortion,
            )
            source, size_from = "option", "--intrinsics"
        else:
            if info_si is None and scan.damage:
                raise LogReadError(
                    f"{self.path} is truncated or damaged ({scan.damage}) before any camera_info "
                    f"for {self._depth_si.topic} was read; pass --intrinsics fx,fy,cx,cy"
                )
            if info_si is None:
                raise LogReadError(
                    f"no camera_info topic for {self._depth_si.topic} in {self.path} "
                    f"(camera_info topics: {_list_topics(scan.of_types(topics.CAMERA_INFO_TYPE))}"
                    "); pass --info-topic, or --intrinsics fx,fy,cx,cy"
                )
            with message_fields(info_si.topic, info_si.msgtype):
                base = _camera_info_intrinsics(info_si, info_msg, dw, dh)
            source, size_from = "camera_info", f"camera_info on {info_si.topic}"
        iw, ih = base.width, base.height
        c = self._color_si
        if (iw, ih) == (dw, dh):
            self._intrinsics_out = base
        elif self._resize_color and (iw, ih) == (c.width, c.height):
            self._intrinsics_out = base.scaled(dw, dh)
        else:
            raise LogReadError(
                f"depth image on {self._depth_si.topic} is {dw}x{dh} but {size_from} says "
                f"{iw}x{ih}; pass the camera_info of the depth (registered) image with "
                "--info-topic"
            )
        problem = intrinsics_problem(self._intrinsics_out)
        if problem is not None:
            fix = "fix it" if source == "option" else "pass --intrinsics fx,fy,cx,cy (pixels)"
            raise LogReadError(
                f"the intrinsics from {size_from} are not a camera: {problem}; {fix}"
            )
        return info_si, source

    def _pair(self, scan: LogScan, sel: topics.Selection, tolerance_ms: float) -> None:
        c_ns = scan.topics[sel.color].pairing_stamps_ns()
        d_ns = scan.topics[sel.depth].pairing_stamps_ns()
        for t in (sel.color, sel.depth):
            if scan.topics[t].negative_stamps:
                self.warnings.append(
                    f"header stamps on {t} are negative (before 1970): paired by the log's "
                    "record times instead"
                )
        pairs = pair_by_stamp(c_ns, d_ns, tolerance_ns=round(tolerance_ms * 1e6))
        if not pairs:
            if scan.damage:
                raise LogReadError(
                    f"{self.path} is truncated or damaged before its first complete frame "
                    f"({scan.damage}); nothing is readable"
                )
            raise LogReadError(
                f"no colour image on {sel.color} has a depth image on {sel.depth} within "
                f"{tolerance_ms:g} ms ({len(c_ns)} colour, {len(d_ns)} depth images); "
                "check the recording's clocks or raise the pair tolerance"
            )
        unpaired_c, unpaired_d = len(c_ns) - len(pairs), len(d_ns) - len(pairs)
        if unpaired_c or unpaired_d:
            self.warnings.append(
                f"{unpaired_c} colour and {unpaired_d} depth images had no partner within "
                f"{tolerance_ms:g} ms and are skipped"
            )
        if scan.lost:
            more = f"; and {len(scan.lost) - 1} more" if len(scan.lost) > 1 else ""
            self.warnings.append(
                f"{self.path} has {len(scan.lost)} damaged chunk(s), skipped: their messages "
                f"are lost, the other chunks' frames are read ({scan.lost[0]}{more})"
            )
        if scan.damage:
            self.warnings.append(
                f"{self.path} is truncated or damaged ({scan.damage}); using the {len(pairs)} "
                "frames before the damage"
            )
        self._pairs, self._color_ns, self._depth_ns = pairs, c_ns, d_ns

    def _extrinsics(
        self, scan: LogScan, extrinsics_path: str | Path | None, base_frame: str | None
    ) -> dict[str, Any] | None:
        """T_base_from_camera from the file, else from /tf_static, else None."""
        camera = self._depth_si.frame_id
        self._T_base_from_camera: np.ndarray | None = None
        if extrinsics_path is not None:
            self._T_base_from_camera = load_extrinsics(extrinsics_path)
            out: dict[str, Any] = {
                "source": "file",
                "path": str(extrinsics_path),
                "base_frame": "base",
                "camera_frame": camera,
            }
            if scan.tf_edges:
                self.warnings.append(
                    f"the log has /tf_static, but --extrinsics {extrinsics_path} is used instead"
                )
        elif scan.tf_edges:
            chained = chain_static_tf(scan.tf_edges, camera, base_frame=base_frame)
            if chained is None:
                self.warnings.append(
                    f"/tf_static has no transform chain to the camera frame '{camera}'; no "
                    "extrinsics (the table frame will come from the plane)"
                )
                return None
            bframe, T = chained
            try:
                self._T_base_from_camera = check_rigid(
                    T, what=f"/tf_static's transform from '{bframe}' to '{camera}'"
                )
            except ConfigError as err:
                raise LogReadError(f"{err}; pass --extrinsics FILE instead") from None
            out = {"source": "tf_static", "base_frame": bframe, "camera_frame": camera}
        else:
            return None
        out["T_base_from_camera"] = self._T_base_from_camera.tolist()
        return out

    # -- frames ------------------------------------------------------------------------------
    def frames(self, *, indices: Collection[int] | None = None) -> Iterator[RGBDFrame]:
        """Stream the registered colour + depth frames, one decoded pair at a time.

        Parameters
        ----------
        indices : collection of int, optional
            Only these frame indices (0-based, as in ``RGBDFrame.index``); the other images
            are skipped without being decoded. Indices past the last frame are ignored.

        Yields
        ------
        RGBDFrame
            In index order: ``color_rgb`` (H, W, 3) uint8 RGB, ``depth_m`` (H, W) float32
            metres (NaN = no reading), the depth grid's intrinsics, ``log_time_ns`` = depth
            header stamp, ``T_base_from_camera`` (4, 4) or None; ``extras`` has
            ``color_time_ns``.
        """
        n_pairs = len(self._pairs)
        order = sorted(set(range(n_pairs)) if indices is None else
                       {int(k) for k in indices if 0 <= int(k) < n_pairs})  # fmt: skip
        if not order:
            return
        wanted = set(order)
        c_topic, d_topic = self._color_si.topic, self._depth_si.topic
        want_c = {i: k for k, (i, _) in enumerate(self._pairs) if k in wanted}
        want_d = {j: k for k, (_, j) in enumerate(self._pairs) if k in wanted}
        pending: dict[int, dict[str, RawMessage]] = {}
        ordinal = {c_topic: 0, d_topic: 0}
        pos = 0  # next position in ``order`` to yield
        # The scan checked the CRCs already; reading the same file again need not.
        for msg in self._source.messages(topics={c_topic, d_topic}, check_crcs=False):
            n = ordinal[msg.topic]
            ordinal[msg.topic] = n + 1
            role = "color" if msg.topic == c_topic else "depth"
            k = (want_c if role == "color" else want_d).get(n)
            if k is None:
                continue
            pending.setdefault(k, {})[role] = msg
            while pos < len(order) and len(pending.get(order[pos], ())) == 2:
                got = pending.pop(order[pos])
                yield self._frame(order[pos], got["color"], got["depth"])
                pos += 1
            if pos == len(order):  # nothing after the last wanted pair is needed
                return
        if self._source.damage:
            note = f"reading stopped at damage after {pos} frames ({self._source.damage})"
            if note not in self.warnings:
                self.warnings.append(note)

    def _decode(self, msg: RawMessage, si: StreamInfo, role: str, index: int) -> np.ndarray:
        m = self._source.decode(msg)
        with message_fields(si.topic, si.msgtype):
            return self._decode_fields(m, si, role, index)

    def _decode_fields(self, m: Any, si: StreamInfo, role: str, index: int) -> np.ndarray:
        what = f"{'colour' if role == 'color' else 'depth'} image {index} on {si.topic}"
        if si.msgtype == IMAGE:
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
        img = image_codec.decode_compressed(
            format=str(m.format),
            data=m.data,
            role=role,
            what=what,
            expect_size=(si.width, si.height),
        )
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
            log_time_ns=int(self._depth_ns[j]),
            color_rgb=color,
            depth_m=depth,
            intrinsics=self._intrinsics_out,
            camera_frame_id=self._depth_si.frame_id,
            T_base_from_camera=None if T is None else T.copy(),
            extras={
                "color_time_ns": int(self._color_ns[i]),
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
    max_image_pixels: int = image_codec.DEFAULT_MAX_IMAGE_PIXELS,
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
    max_image_pixels : int
        Per-image budget (width x height of each stream, checked from the first message's
        header before anything is decoded; every later frame must have the same size, also
        checked from its header): bounds the memory a log can make ecgrasp use.

    Returns
    -------
    RGBDLog
        ``describe()``, ``frames()``, ``metadata``, ``warnings``.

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
        max_image_pixels=max_image_pixels,
    )
