"""Every intact frame kept (issue 20): a damaged MCAP chunk loses that chunk's messages only,
and the chunk-by-chunk reader yields exactly what the mcap library does on an intact file."""

from __future__ import annotations

from pathlib import Path

import pytest
import shared_data

from ecgrasp.io.log_reader import open_log
from ecgrasp.io.mcap_source import McapSource

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data" / "experiment3.mcap"


def _library_order(path: Path) -> list[tuple[str, int, bytes]]:
    from mcap.reader import make_reader

    with path.open("rb") as fh:
        return [
            (ch.topic, m.log_time, bytes(m.data[:32]))
            for _, ch, m in make_reader(fh).iter_messages(log_time_order=True)
        ]


def _our_order(path: Path, topics=None) -> list[tuple[str, int, bytes]]:
    src = McapSource(path)
    try:
        return [(m.topic, m.log_time_ns, bytes(m.data[:32])) for m in src.messages(topics)]
    finally:
        src.close()


def test_the_chunk_reader_matches_the_library_on_intact_logs():
    assert _our_order(SAMPLE) == _library_order(SAMPLE)
    some = {"/kinect2/sd/image_depth_rect"}
    assert _our_order(SAMPLE, some) == [m for m in _library_order(SAMPLE) if m[0] in some]


@pytest.mark.realdata
def test_the_chunk_reader_matches_the_library_on_the_real_bag():
    shared_data.require("realdata")
    (mcap,) = sorted((shared_data.ROS / "uois_rgbd_ros2").glob("*.mcap"))
    assert _our_order(mcap) == _library_order(mcap)


def _chunks(path: Path):
    from mcap.reader import make_reader

    with path.open("rb") as fh:
        return make_reader(fh).get_summary().chunk_indexes


def _frames_of(path: Path) -> list[int]:
    with open_log(path) as log:
        return [int(fr.log_time_ns) for fr in log.frames()]


@pytest.mark.parametrize("k", range(4))
def test_one_flipped_bit_in_a_chunk_loses_at_most_that_chunks_frames(tmp_path, k):
    chunks = _chunks(SAMPLE)
    assert len(chunks) == 4
    intact = _frames_of(SAMPLE)
    ci = chunks[k]
    data = bytearray(SAMPLE.read_bytes())
    data[ci.chunk_start_offset + ci.chunk_length // 2] ^= 0x10
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with open_log(bad) as log:
        got = [int(fr.log_time_ns) for fr in log.frames()]
        warnings = list(log.warnings)
    # exactly the frames whose colour or depth image was in the damaged chunk are lost
    in_chunk = _image_times_in_chunk(SAMPLE, ci)
    assert in_chunk, "every chunk of the sample holds an image"
    assert set(intact) - set(got) == set(intact) & in_chunk
    assert got == [t for t in intact if t not in in_chunk]
    assert any("1 damaged chunk(s), skipped" in w for w in warnings)


def _image_times_in_chunk(path: Path, ci) -> set[int]:
    from mcap.records import Message

    from ecgrasp.io.mcap_source import _chunk_records

    src = McapSource(path)
    try:
        f = src._files[0]
        topics = {c.id: c.topic for c in f.summary.channels.values()}
        return {
            int(r.log_time)
            for r in _chunk_records(f, ci, check_crcs=True)
            if isinstance(r, Message) and "image" in topics[r.channel_id]
        }
    finally:
        src.close()


@pytest.mark.realdata
def test_the_bag_reader_matches_rosbags_and_a_bag_one_byte_short_keeps_every_frame(tmp_path):
    from rosbags.rosbag1 import Reader

    from ecgrasp.io.ros1_bag import Ros1BagSource

    shared_data.require("realdata")
    bag = shared_data.ROS / "uois_rgbd_ros1.bag"
    with Reader(bag) as r:
        expected = [(c.topic, t, bytes(d[:32])) for c, t, d in r.messages()]
    src = Ros1BagSource(bag)
    try:
        got = [(m.topic, m.log_time_ns, bytes(m.data[:32])) for m in src.messages()]
    finally:
        src.close()
    assert got == expected
    short = tmp_path / "short.bag"
    short.write_bytes(bag.read_bytes()[:-1])
    with open_log(bag) as log:
        intact = [(f.log_time_ns, f.depth_m.tobytes()) for f in log.frames()]
    with open_log(short) as log:
        frames = [(f.log_time_ns, f.depth_m.tobytes()) for f in log.frames()]
        warnings = list(log.warnings)
    assert len(intact) == 9 and frames == intact
    assert any("no readable index" in w for w in warnings)
