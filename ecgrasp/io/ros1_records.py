"""ROS 1 bag v2.0 records, read without the bag's index: what a cut-off recording still holds.

A bag is the magic line ``#ROSBAG V2.0\\n`` and then records, each ``header_len`` (uint32 LE),
a header of fields (``field_len`` uint32, ``name=value``), ``data_len`` (uint32) and the data.
The header's ``op`` field says what the record is: 0x03 bag header, 0x05 chunk (its data, bz2,
lz4 or plain, holds 0x07 connection and 0x02 message records), 0x04 index data (after each
chunk), and at ``index_pos`` the 0x07 connections and 0x06 chunk infos. A recording cut off
before its index (killed ``rosbag record``, a copy one byte short) has no index: rosbags
refuses it, ``rosbag reindex`` rebuilds it. :func:`scan_chunks` reads such a bag chunk by
chunk from the start instead, so every complete chunk's messages are kept, and says where and
why it stopped and which chunks it skipped.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import IO

OP_MSG_DATA = 0x02
OP_BAG_HEADER = 0x03
OP_INDEX_DATA = 0x04
OP_CHUNK = 0x05
OP_CHUNK_INFO = 0x06
OP_CONNECTION = 0x07

#: Largest header or chunk read, bytes (a damaged length must not allocate gigabytes)
MAX_RECORD_BYTES = 256 * 2**20


class RecordError(Exception):
    """A record that does not parse (internal to this module's readers)."""


@dataclass(frozen=True)
class Ros1Connection:
    """A connection as its record describes it."""

    id: int
    topic: str
    msgtype: str  # as the bag names it, e.g. "sensor_msgs/Image"
    msgdef: str


@dataclass
class ChunkScan:
    """What :func:`scan_chunks` found, filled in while it runs."""

    connections: dict[int, Ros1Connection] = field(default_factory=dict)
    skipped: list[str] = field(default_factory=list)  # damaged chunks passed over
    stopped: str | None = None  # why the scan ended before the end of the file


def _fields(header: bytes) -> dict[str, bytes]:
    out: dict[str, bytes] = {}
    pos = 0
    while pos < len(header):
        if pos + 4 > len(header):
            raise RecordError("a header field is cut short")
        (n,) = struct.unpack_from("<I", header, pos)
        pos += 4
        item = header[pos : pos + n]
        if len(item) != n or b"=" not in item:
            raise RecordError("a header field is malformed")
        name, value = item.split(b"=", 1)
        out[name.decode("ascii", "replace")] = value
        pos += n
    return out


def read_record(fh: IO[bytes], *, limit: int = MAX_RECORD_BYTES) -> tuple[dict, bytes] | None:
    """The next record of ``fh``: (header fields, data); None at a clean end of file.

    Raises RecordError for a record cut short or with absurd lengths.
    """
    head = fh.read(4)
    if not head:
        return None
    if len(head) < 4:
        raise RecordError("a record is cut short")
    (n_header,) = struct.unpack("<I", head)
    if n_header > limit:
        raise RecordError(f"a record header claims {n_header} bytes")
    header = fh.read(n_header)
    size = fh.read(4)
    if len(header) != n_header or len(size) != 4:
        raise RecordError("a record is cut short")
    (n_data,) = struct.unpack("<I", size)
    if n_data > limit:
        raise RecordError(f"a record claims {n_data} bytes of data")
    data = fh.read(n_data)
    if len(data) != n_data:
        raise RecordError("a record is cut short")
    return _fields(header), data


def record_op(fields: dict[str, bytes]) -> int:
    """The record's ``op`` code (one byte)."""
    op = fields.get("op")
    if op is None or len(op) != 1:
        raise RecordError("a record has no op")
    return op[0]


def field_u32(fields: dict[str, bytes], name: str) -> int:
    """The uint32 (little endian) header field ``name``."""
    v = fields.get(name)
    if v is None or len(v) != 4:
        raise RecordError(f"a record has no {name}")
    return struct.unpack("<I", v)[0]


def field_time_ns(fields: dict[str, bytes]) -> int:
    """A message record's ``time`` field (uint32 sec, uint32 nsec), nanoseconds."""
    v = fields.get("time")
    if v is None or len(v) != 8:
        raise RecordError("a message has no time")
    sec, nsec = struct.unpack("<II", v)
    return sec * 1_000_000_000 + nsec


def decompress(compression: str, data: bytes, size: int) -> bytes:
    """A chunk's records: ``none``, ``bz2`` or ``lz4`` (frame format) data of ``size`` bytes."""
    if size > MAX_RECORD_BYTES:
        raise RecordError(f"a chunk claims {size} bytes uncompressed")
    if compression == "none":
        out = data
    elif compression == "bz2":
        import bz2

        out = bz2.BZ2Decompressor().decompress(data, max_length=size + 1)
    elif compression == "lz4":
        import lz4.frame

        out = lz4.frame.LZ4FrameDecompressor().decompress(data, max_length=size + 1)
    else:
        raise RecordError(f"unknown chunk compression {compression!r}")
    if len(out) != size:
        raise RecordError(f"a chunk decompresses to {len(out)} bytes, not {size}")
    return out


def _connection(fields: dict[str, bytes], data: bytes) -> Ros1Connection:
    conn = field_u32(fields, "conn")
    topic = fields.get("topic", b"").decode("utf-8", "replace")
    info = _fields(data)
    msgtype = info.get("type", b"").decode("utf-8", "replace")
    if not topic or not msgtype:
        raise RecordError("a connection record names no topic or type")
    return Ros1Connection(conn, topic, msgtype, info.get("message_definition", b"").decode())


def chunk_messages(records: bytes, scan: ChunkScan) -> list[tuple[int, int, bytes]]:
    """(connection id, time ns, data) of the message records in a chunk's records, in their
    order; connection records met are added to ``scan.connections``."""
    import io

    fh = io.BytesIO(records)
    out = []
    while True:
        rec = read_record(fh)
        if rec is None:
            return out
        fields, data = rec
        op = record_op(fields)
        if op == OP_CONNECTION:
            c = _connection(fields, data)
            scan.connections.setdefault(c.id, c)
        elif op == OP_MSG_DATA:
            out.append((field_u32(fields, "conn"), field_time_ns(fields), data))


def scan_chunks(fh: IO[bytes], scan: ChunkScan) -> Iterator[tuple[int, int, bytes]]:
    """Every message of every complete, readable chunk of the bag ``fh``, chunk by chunk in
    file order (a chunk's messages by time): (connection id, time ns, data).

    A chunk that does not decompress or parse is skipped (``scan.skipped``); the scan stops at
    a record cut short or not a record at all (``scan.stopped``), or at the index.
    """
    fh.seek(0)
    if fh.readline(64) != b"#ROSBAG V2.0\n":
        scan.stopped = "not a ROS 1 bag v2.0"
        return
    while True:
        at = fh.tell()
        try:
            rec = read_record(fh)
        except RecordError as err:
            scan.stopped = f"at byte {at}: {err}"
            return
        if rec is None:
            return
        fields, data = rec
        try:
            op = record_op(fields)
        except RecordError as err:
            scan.stopped = f"at byte {at}: {err}"
            return
        if op == OP_CHUNK:
            try:
                compression = fields.get("compression", b"none").decode("ascii")
                records = decompress(compression, data, field_u32(fields, "size"))
                messages = chunk_messages(records, scan)
            except (RecordError, UnicodeDecodeError, OSError, ValueError, EOFError) as err:
                scan.skipped.append(f"chunk at byte {at} ({err})")
                continue
            messages.sort(key=lambda m: m[1])  # (stable: the record order within a time)
            yield from messages
        elif op in (OP_CONNECTION, OP_CHUNK_INFO):
            return  # the index: every chunk is behind us
