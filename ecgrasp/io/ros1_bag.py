"""ROS 1 bags (v2.0, uncompressed, bz2 or lz4 chunks) as a message stream.

Reading uses ``rosbags.rosbag1.Reader`` (chunk by chunk, in time order) and deserialises with a
``rosbags.typesys`` ROS 1 typestore (Noetic types, plus any type whose definition the bag's
connection headers carry, e.g. ``tf2_msgs/TFMessage``). Note ROS 1 field names where they
differ from ROS 2: ``CameraInfo.K``, ``.D``, ``.P`` (uppercase).
"""

from __future__ import annotations

import contextlib
from collections.abc import Collection, Iterator
from pathlib import Path
from typing import Any

from ecgrasp.errors import LogReadError
from ecgrasp.io.message_source import RawMessage

ROSBAG_MAGIC = b"#ROSBAG V2.0\n"


def _first_line(err: BaseException) -> str:
    text = str(err).splitlines()[0] if str(err) else ""
    return text or type(err).__name__


class Ros1BagSource:
    """Message stream of a ROS 1 ``.bag`` file."""

    kind = "ros1"

    def __init__(self, path: str | Path) -> None:
        from rosbags.rosbag1 import Reader
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        self.path = Path(path)
        if self.path.stat().st_size == 0:
            raise LogReadError(f"{self.path} is empty (0 bytes)")
        with self.path.open("rb") as fh:
            head = fh.read(len(ROSBAG_MAGIC))
        if head != ROSBAG_MAGIC:
            raise LogReadError(
                f"{self.path} is not a ROS 1 bag (it does not start with '#ROSBAG V2.0'); "
                "is it corrupt, or a different format?"
            )
        self.metadata: dict[str, dict[str, str]] = {}
        self.damage: str | None = None
        self.lost: list[str] = []
        self._typestore = get_typestore(Stores.ROS1_NOETIC)
        self._get_types = get_types_from_msg
        self._bad_chunks: set[int] = set()
        #: None: read through the bag's index (rosbags); else why it is read chunk by chunk
        self.no_index: str | None = None
        self._reader = Reader(self.path)
        try:
            self._reader.open()
        except Exception as err:  # rosbags raises ReaderError, and asserts on some damage
            msg = _first_line(err)
            with contextlib.suppress(Exception):
                self._reader.close()
            if not self._chunks_readable():
                if "not indexed" in msg or "index" in msg.lower():
                    raise LogReadError(
                        f"{self.path} has no readable index ({msg}) and no readable chunk; "
                        f"run 'rosbag reindex {self.path}' and retry"
                    ) from err
                raise LogReadError(f"{self.path} is not a readable ROS 1 bag: {msg}") from err
            # a recording cut off before its index: read chunk by chunk (ros1_records.py)
            self.no_index = msg
            return
        for conn in self._reader.connections:
            self._register(conn.msgtype, conn.msgdef.data)

    def _register(self, msgtype: str, msgdef: str) -> None:
        if msgtype in self._typestore.fielddefs:
            return
        # An unusable definition only matters if that topic is decoded (and then says so).
        with contextlib.suppress(Exception):
            self._typestore.register(self._get_types(msgdef, msgtype))

    def _chunks_readable(self) -> bool:
        """Whether a chunk-by-chunk read finds any message (a bag without an index)."""
        from ecgrasp.io.ros1_records import ChunkScan, scan_chunks

        with self.path.open("rb") as fh:
            return next(scan_chunks(fh, ChunkScan()), None) is not None

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self._reader.close()

    def messages(
        self, topics: Collection[str] | None = None, *, check_crcs: bool = True
    ) -> Iterator[RawMessage]:
        """Stream messages in time order. A chunk that does not decompress or parse is skipped
        and named in :attr:`lost` (its messages are lost, the others read); a bag without a
        readable index is read chunk by chunk (file order) up to where it was cut off, which
        :attr:`damage` then says.

        ROS 1 bags carry no checksums; ``check_crcs`` exists for the common interface.
        """
        self.damage = None
        self.lost = []
        if self.no_index is not None:
            yield from self._scanned(topics)
        else:
            yield from self._indexed(topics)

    def _indexed(self, topics: Collection[str] | None) -> Iterator[RawMessage]:
        """Through the index, as rosbags' ``Reader.messages`` (the index entries of the wanted
        connections merged by time), but a damaged chunk is skipped instead of ending it."""
        import heapq
        import io

        from ecgrasp.io.ros1_records import (
            OP_MSG_DATA,
            RecordError,
            field_u32,
            read_record,
            record_op,
        )

        r = self._reader
        conns = {c.id: c for c in r.connections if topics is None or c.topic in topics}
        if not conns:
            return
        current: tuple[int, io.BytesIO | None] = (-1, None)
        for entry in heapq.merge(*(r.indexes[cid] for cid in conns)):
            pos = entry.chunk_pos
            if pos in self._bad_chunks:
                continue
            try:
                if current[0] != pos:
                    chunk = r.chunks[pos]
                    r.bio.seek(chunk.datapos)
                    current = (pos, io.BytesIO(chunk.decompressor(r.bio.read(chunk.datasize))))
                buf = current[1]
                buf.seek(entry.offset)
                while True:  # connection records may precede the message
                    rec = read_record(buf)
                    if rec is None:
                        raise RecordError("the index points past the chunk's end")
                    fields, data = rec
                    if record_op(fields) == OP_MSG_DATA:
                        break
                conn = conns.get(field_u32(fields, "conn"))
                if conn is None:
                    raise RecordError("a message of another connection where the index points")
            except Exception as err:  # bz2/lz4 errors, RecordError, a short read
                self._bad_chunks.add(pos)
                self.lost.append(f"chunk at byte {pos} ({_first_line(err)})")
                current = (-1, None)
                continue
            yield RawMessage(conn.topic, conn.msgtype, int(entry.time), data, conn)

    def _scanned(self, topics: Collection[str] | None) -> Iterator[RawMessage]:
        from ecgrasp.io.message_source import normalise_msgtype
        from ecgrasp.io.ros1_records import ChunkScan, scan_chunks

        scan = ChunkScan()
        with self.path.open("rb") as fh:
            for cid, t_ns, data in scan_chunks(fh, scan):
                c = scan.connections.get(cid)
                if c is None or (topics is not None and c.topic not in topics):
                    continue
                msgtype = normalise_msgtype(c.msgtype)
                self._register(msgtype, c.msgdef)
                yield RawMessage(c.topic, msgtype, t_ns, data, c)
        self.lost = list(scan.skipped)
        self.damage = f"no readable index ({self.no_index}), read chunk by chunk" + (
            f"; stopped {scan.stopped}" if scan.stopped else ""
        )

    def decode(self, message: RawMessage) -> Any:
        try:
            return self._typestore.deserialize_ros1(message.data, message.msgtype)
        except Exception as err:
            raise LogReadError(
                f"message on {message.topic} at {message.log_time_ns} ns cannot be decoded as "
                f"{message.msgtype} ({_first_line(err)}); the bag is corrupt"
            ) from err
