"""Bounded fuzz of the log readers (hypothesis): whatever the bytes, a clean read or one line.

``test_io_corruption.py`` corrupts logs with a fixed seed; here hypothesis draws (and shrinks)
mutation programs over tiny MCAP and ROS 1 logs: cuts, bit flips, overwritten runs, spliced
ranges, schema words replaced, image sizes set to 100000. Then whole logs that are wrong by
construction: CameraInfo on the image topic, absurd image headers (100000 x 100000, steps past
32 bits, 0 x 0), unknown encodings; none may allocate the image it claims (traced peak
< 64 MiB). The longer fuzz is ``bench/bench_fuzz.py``.
"""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest
import rgbd_logs as logs
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ecgrasp.errors import EcgraspError
from ecgrasp.io.log_reader import open_log

ABSURD = 100_000
WORDS = (b"uint32", b"height", b"width", b"encoding", b"Image", b"string")
SUFFIX = {"mcap": ".mcap", "ros1": ".bag"}


def _tiny(path, fmt: str) -> bytes:
    kw = {"chunk_size": 2000, "compression": "none"} if fmt == "mcap" else {"compression": "none"}
    tf = [("base_link", "camera_color_optical_frame", np.eye(4))]
    logs.write_rgbd_log(path, fmt=fmt, n_frames=3, tf=tf, **kw)
    return path.read_bytes()


@pytest.fixture(scope="module")
def seeds(tmp_path_factory):
    d = tmp_path_factory.mktemp("seeds")
    return {fmt: _tiny(d / f"seed{SUFFIX[fmt]}", fmt) for fmt in SUFFIX}


_op = st.one_of(
    st.tuples(st.just("cut"), st.floats(0, 1)),
    st.tuples(st.just("flip"), st.floats(0, 1), st.integers(0, 7)),
    st.tuples(st.just("run"), st.floats(0, 1), st.binary(min_size=1, max_size=64)),
    st.tuples(st.just("splice"), st.floats(0, 1), st.floats(0, 1), st.integers(1, 2048)),
    st.tuples(st.just("word"), st.sampled_from(WORDS), st.integers(0, 50)),
    st.tuples(st.just("size"), st.integers(0, 50), st.sampled_from([0, 4])),
)


def _apply(data: bytes, ops) -> bytes:
    b = bytearray(data)
    for op in ops:
        n = len(b)
        if n == 0:
            break
        kind = op[0]
        if kind == "cut":
            del b[int(op[1] * n) :]
        elif kind == "flip":
            b[min(int(op[1] * n), n - 1)] ^= 1 << op[2]
        elif kind == "run":
            at = min(int(op[1] * n), n - 1)
            b[at : at + len(op[2])] = op[2][: n - at]
        elif kind == "splice":
            src, dst, m = int(op[1] * n), int(op[2] * n), op[3]
            chunk = bytes(b[src : src + m])
            b[dst : dst + len(chunk)] = chunk[: n - dst]
        elif kind == "word":
            hits = [i for i in range(n) if b.startswith(op[1], i)]
            if hits:
                i = hits[op[2] % len(hits)]
                b[i : i + len(op[1])] = b"z" * len(op[1])
        elif kind == "size":  # the (height, width) uint32 pair of a 24 x 32 image header
            pat = np.array([24, 32], "<u4").tobytes()
            hits = [i for i in range(n) if b.startswith(pat, i)]
            if hits:
                i = hits[op[1] % len(hits)] + op[2]
                b[i : i + 4] = np.array([ABSURD], "<u4").tobytes()
    return bytes(b)


def _read_or_one_line(path) -> str:
    """'read' (every frame consistent) or 'error' (an EcgraspError of one line)."""
    try:
        with open_log(path) as log:
            log.describe().to_dict()
            for fr in log.frames():
                h, w = fr.depth_m.shape
                assert fr.color_rgb.shape == (h, w, 3) and fr.color_rgb.dtype == np.uint8
                assert fr.depth_m.dtype == np.float32
                assert (fr.intrinsics.width, fr.intrinsics.height) == (w, h)
        return "read"
    except EcgraspError as e:
        assert "\n" not in str(e).strip()
        return "error"


@pytest.mark.parametrize("fmt", ["mcap", "ros1"])
def test_mutated_logs_read_or_fail_in_one_line(tmp_path, capfd, seeds, fmt):
    path = tmp_path / f"case{SUFFIX[fmt]}"
    seen: dict[str, int] = {"read": 0, "error": 0}

    @settings(
        max_examples=60,
        deadline=None,
        derandomize=True,
        database=None,
        suppress_health_check=[HealthCheck.too_slow],
    )
    @given(ops=st.lists(_op, min_size=1, max_size=4))
    def check(ops):
        path.write_bytes(_apply(seeds[fmt], ops))
        seen[_read_or_one_line(path)] += 1

    check()
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    assert seen["read"] > 0 and seen["error"] > 0, seen


def _wrong_logs():
    color_t, depth_t, info_t = logs.REALSENSE
    rgb, depth_mm = logs.scene()
    t, fr = logs.T0, "camera_color_optical_frame"
    color = logs.image_fields(rgb, "rgb8", t_ns=t, frame_id=fr)
    depth = logs.image_fields(depth_mm, "16UC1", t_ns=t, frame_id=fr)
    info = logs.camera_info_fields(logs.intrinsics(), t_ns=t, frame_id=fr)
    img, inf = logs.IMAGE, logs.INFO
    big = {"height": ABSURD, "width": ABSURD}
    return {
        "info_on_color_topic": [(color_t, inf, info), (depth_t, img, depth)],
        "image_on_info_topic": [(color_t, img, color), (depth_t, img, depth), (info_t, img, color)],
        "absurd_color": [
            (color_t, img, {**color, **big, "step": 3 * ABSURD}),
            (depth_t, img, depth),
            (info_t, inf, info),
        ],
        "absurd_depth": [
            (color_t, img, color),
            (depth_t, img, {**depth, **big, "step": 2 * ABSURD}),
            (info_t, inf, info),
        ],
        "step_past_32_bits": [
            (color_t, img, {**color, "height": 2**31, "step": 2**31}),
            (depth_t, img, depth),
            (info_t, inf, info),
        ],
        "zero_size": [
            (color_t, img, {**color, "height": 0, "width": 0, "step": 0, "data": b""}),
            (depth_t, img, {**depth, "height": 0, "width": 0, "step": 0, "data": b""}),
            (info_t, inf, info),
        ],
        "absurd_camera_info": [
            (color_t, img, color),
            (depth_t, img, depth),
            (info_t, inf, {**info, **big}),
        ],
        "unknown_encodings": [
            (color_t, img, {**color, "encoding": "yuv422_weird"}),
            (depth_t, img, {**depth, "encoding": "64FC7"}),
            (info_t, inf, info),
        ],
    }


@pytest.mark.parametrize("fmt", ["mcap", "ros1"])
@pytest.mark.parametrize("case", sorted(_wrong_logs()))
def test_wrong_types_and_absurd_sizes_fail_without_allocating(tmp_path, capfd, fmt, case):
    path = tmp_path / f"{case}{SUFFIX[fmt]}"
    with logs.writer(fmt, path) as w:
        for k in range(2):
            for topic, datatype, fields in _wrong_logs()[case]:
                w.write(topic, datatype, fields, logs.T0 + k * logs.SEC // 10)
    tracemalloc.start()
    try:
        outcome = _read_or_one_line(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert outcome == "error"  # none of these logs has a usable frame
    assert peak < 64 * 2**20, f"{peak / 2**20:.0f} MiB traced"
    out, err = capfd.readouterr()
    assert out == "" and err == ""
