"""ROS 2 MCAP logs (a bare ``.mcap`` file or a rosbag2 directory) as a message stream.

An indexed file is read with mcap's seeking reader (chunk by chunk, in log-time order, never
the whole file at once). A file whose footer or summary is missing or unreadable — a recording
that was cut off — is read with the streaming record reader from the start, in file order,
until the first damaged record; :attr:`McapSource.damage` then says where and why reading
stopped, and the caller reports it as a warning. CDR payloads are decoded with
``mcap_ros2.decoder.DecoderFactory``, one factory per file (schema ids restart in every file).
"""

from __future__ import annotations

import io
import os
import sys
from collections.abc import Collection, Iterator
from pathlib import Path
from typing import IO, Any

from ecgrasp.errors import LogReadError
from ecgrasp.io.message_source import RawMessage, normalise_msgtype

MCAP_MAGIC = b"\x89MCAP0\r\n"
#: Largest uncompressed chunk read, bytes: decompression allocates the size a chunk claims, so
#: a damaged size must not claim gigabytes. Writers cut chunks at 1-8 MiB (a single image of
#: the per-image budget, 13.5 Mpx at 4 bytes a pixel, is 54 MB).
MAX_CHUNK_BYTES = 256 * 2**20


def rosbag2_files(directory: Path) -> list[Path]:
    """The MCAP files of a rosbag2 directory, from its ``metadata.yaml``."""
    meta_path = directory / "metadata.yaml"
    if not meta_path.is_file():
        raise LogReadError(
            f"{directory} is a directory without metadata.yaml, so it is not a rosbag2 "
            "recording; pass the .mcap file itself or the bag directory"
        )
    from ecgrasp.io.input_path import check_input_path
    from ecgrasp.io.structured_text import load_yaml, read_text_bounded

    check_input_path(meta_path, what="rosbag2 metadata", accepts="a YAML file", directory=False)
    text = read_text_bounded(meta_path, error=LogReadError, what="rosbag2 metadata")
    meta = load_yaml(text, error=LogReadError, what=str(meta_path))
    info = meta.get("rosbag2_bagfile_information") if isinstance(meta, dict) else None
    if not isinstance(info, dict):
        raise LogReadError(
            f"{meta_path} is not a rosbag2 metadata file (no rosbag2_bagfile_information)"
        )
    storage = str(info.get("storage_identifier", ""))
    if storage != "mcap":
        raise LogReadError(
            f"{directory} uses rosbag2 storage {storage!r}; ecgrasp reads MCAP storage "
            f"(convert it with: ros2 bag convert -i {directory} -o out.yaml, storage_id: mcap)"
        )
    if str(info.get("compression_mode", "") or "").upper() not in ("", "NONE"):
        raise LogReadError(
            f"{directory} is compressed by rosbag2 ({info.get('compression_mode')}/"
            f"{info.get('compression_format')}); decompress it first "
            "(ros2 bag decompress), MCAP chunk compression is read directly"
        )
    rel = info.get("relative_file_paths") or [
        f["path"] for f in (info.get("files") or []) if isinstance(f, dict) and "path" in f
    ]
    if not isinstance(rel, list):
        raise LogReadError(f"{meta_path}: relative_file_paths is not a list")
    files = [_bag_file(directory, str(r), meta_path) for r in rel]
    if not files:
        raise LogReadError(f"{meta_path} lists no data files")
    missing = [str(f) for f in files if not f.is_file()]
    if missing:
        raise LogReadError(f"{directory}: metadata.yaml lists missing files: {', '.join(missing)}")
    for f in files:
        check_input_path(f, what="rosbag2 data file", accepts="an .mcap file", directory=False)
    return files


def _bag_file(directory: Path, rel: str, meta_path: Path) -> Path:
    """The data file ``rel`` of a rosbag2 directory, which must lie inside it: a path that is
    absolute or climbs out (``..``, or a link that leads out) is refused, as input must not
    make us read files it does not hold. Old rosbag2 releases wrote paths that start with the
    bag directory's own name: ``bag/x.mcap`` is looked up as ``x.mcap`` when that is absent."""
    r = Path(rel)
    if r.is_absolute() or ".." in r.parts or not rel.strip():
        raise LogReadError(
            f"{meta_path} lists the data file {rel!r}, which is not inside the bag directory; "
            "refused (the paths must be relative, without ..)"
        )
    f = directory / r
    if not f.is_file() and (directory / r.name).is_file():
        f = directory / r.name
    inside = directory.resolve()
    if f.exists() and inside not in f.resolve().parents:
        raise LogReadError(
            f"{meta_path} lists the data file {rel!r}, which leads out of the bag directory "
            "(a symbolic link); refused"
        )
    return f


class _File:
    """One open MCAP file: its reader mode, decoder factory, and decoders by schema id."""

    def __init__(self, path: Path) -> None:
        from mcap.reader import SeekingReader
        from mcap_ros2.decoder import DecoderFactory

        self.path = path
        self.size = path.stat().st_size
        if self.size == 0:
            raise LogReadError(f"{path} is empty (0 bytes)")
        self.stream: IO[bytes] = path.open("rb")
        head = self.stream.read(len(MCAP_MAGIC))
        if head != MCAP_MAGIC:
            self.stream.close()
            raise LogReadError(
                f"{path} is not an MCAP file (it does not start with the MCAP magic bytes); "
                "is it corrupt, or a different format?"
            )
        self.stream.seek(0)
        self.factory = DecoderFactory()
        self.decoders: dict[int, Any] = {}
        self.summary = None
        self.footer_problem: str | None = None
        self.bad_chunks: set[int] = set()  # chunk offsets found damaged
        # A damaged record claiming gigabytes must not make the reader allocate them.
        self.record_limit = self.size + 1024
        try:
            self.reader = SeekingReader(
                self.stream, validate_crcs=True, record_size_limit=self.record_limit
            )
            self.summary = self.reader.get_summary()
            # Same file, no CRC checks: for passes after one that checked them.
            self.fast_reader = SeekingReader(
                self.stream, validate_crcs=False, record_size_limit=self.record_limit
            )
            self.fast_reader._summary = self.summary  # reuse the parsed summary
            if self.summary is not None and not self.summary.chunk_indexes:
                self.summary = None  # unchunked or unindexed: stream it
        except Exception as err:  # McapError, OSError (file shorter than a footer), ...
            self.footer_problem = _describe(err)
            self.summary = None

    def close(self) -> None:
        self.stream.close()


def _describe(err: BaseException) -> str:
    text = str(err).splitlines()[0] if str(err) else ""
    return f"{type(err).__name__}: {text}" if text else type(err).__name__


class McapSource:
    """Message stream of one ``.mcap`` file or of the files of a rosbag2 directory."""

    def __init__(self, path: str | Path) -> None:
        p = Path(path)
        if p.is_dir():
            self.kind = "rosbag2"
            paths = rosbag2_files(p)
        else:
            self.kind = "mcap"
            paths = [p]
        self.path = p
        self._files: list[_File] = []
        try:
            for f in paths:
                self._files.append(_File(f))
        except BaseException:
            self.close()
            raise
        self.damage: str | None = None
        self.lost: list[str] = []  # damaged parts skipped by the last iteration, read on past
        self.metadata: dict[str, dict[str, str]] = {}
        self._stream_metadata: dict[str, dict[str, str]] = {}
        for f in self._files:
            if f.summary is not None:
                try:
                    for m in f.reader.iter_metadata():
                        self.metadata[m.name] = dict(m.metadata)
                except Exception as err:  # damaged metadata index: not fatal
                    self.damage = f"metadata unreadable ({_describe(err)})"

    @property
    def indexed(self) -> bool:
        """True when every file has an intact summary (seeking reader)."""
        return all(f.summary is not None for f in self._files)

    @property
    def footer_problems(self) -> list[str]:
        return [f"{f.path.name}: {f.footer_problem}" for f in self._files if f.footer_problem]

    def close(self) -> None:
        for f in self._files:
            f.close()

    def messages(
        self, topics: Collection[str] | None = None, *, check_crcs: bool = True
    ) -> Iterator[RawMessage]:
        """Stream messages in log-time order (file order for unindexed files).

        Stops at the first damaged record, setting :attr:`damage`; metadata records met while
        streaming an unindexed file are added to :attr:`metadata`. ``check_crcs=False`` skips
        the chunk CRCs (a quarter of the read time) for a pass after one that checked them.
        """
        self.damage = None
        self.lost = []
        wanted = set(topics) if topics is not None else None
        for k, f in enumerate(self._files):
            if f.summary is not None:
                it = self._seeking(f, k, wanted, check_crcs)
            else:
                it = self._streaming(f, k, check_crcs)
            try:
                for msg in it:
                    if wanted is None or msg.topic in wanted:
                        yield msg
            except Exception as err:
                self.damage = f"{f.path.name}: {_describe(err)}"
                return
            if f.summary is None and f.footer_problem and self.damage is None:
                self.damage = f"{f.path.name}: no intact footer/summary ({f.footer_problem})"

    def _seeking(
        self, f: _File, k: int, wanted: set[str] | None, check_crcs: bool
    ) -> Iterator[RawMessage]:
        """The messages of an indexed file in log-time order, chunk by chunk from its chunk
        index, as the mcap library's ``iter_messages(log_time_order=True)`` yields them (ties:
        chunk offset, then position in the chunk) — except that a damaged chunk (CRC
        mismatch, bad compression, a record that does not parse) is skipped and remembered in
        :attr:`lost`, and the other chunks are read on: one flipped bit loses one chunk."""
        import heapq

        from mcap.records import Message

        channels = f.summary.channels
        schemas = f.summary.schemas
        names = {
            cid: _type_name(schemas.get(ch.schema_id), ch.message_encoding)
            for cid, ch in channels.items()
        }
        ids = (
            None if wanted is None else {cid for cid, ch in channels.items() if ch.topic in wanted}
        )
        # (time, chunk offset, position, item): a chunk enters at its first message's time
        # with position -1 and is opened when it comes up; its messages then queue
        queue: list[tuple[int, int, int, Any]] = [
            (int(ci.message_start_time), int(ci.chunk_start_offset), -1, ci)
            for ci in f.summary.chunk_indexes
            if ids is None
            or not ci.message_index_offsets  # no per-channel index: open it to see
            or not ids.isdisjoint(ci.message_index_offsets)
        ]
        heapq.heapify(queue)
        while queue:
            _, offset, pos, item = heapq.heappop(queue)
            if pos >= 0:
                yield item
                continue
            if offset in f.bad_chunks and not check_crcs:
                continue  # found damaged by the checked pass: skipped the same way again
            try:
                records = _chunk_records(f, item, check_crcs=check_crcs)
            except Exception as err:
                f.bad_chunks.add(offset)
                self.lost.append(f"{f.path.name}: chunk at byte {offset} ({_describe(err)})")
                continue
            for i, rec in enumerate(records):
                if not isinstance(rec, Message) or (ids is not None and rec.channel_id not in ids):
                    continue
                channel = channels.get(rec.channel_id)
                if channel is None:
                    f.bad_chunks.add(offset)
                    self.lost.append(
                        f"{f.path.name}: chunk at byte {offset} (a message on the unknown "
                        f"channel {rec.channel_id})"
                    )
                    break
                schema = schemas.get(channel.schema_id) if channel.schema_id else None
                msg = RawMessage(
                    channel.topic,
                    names[channel.id],
                    int(rec.log_time),
                    rec.data,
                    (k, schema, channel),
                )
                heapq.heappush(queue, (int(rec.log_time), offset, i, msg))

    def _streaming(self, f: _File, k: int, check_crcs: bool) -> Iterator[RawMessage]:
        from mcap.records import Channel, DataEnd, Footer, Message, Metadata, Schema
        from mcap.stream_reader import StreamReader

        f.stream.seek(0)
        schemas: dict[int, Any] = {}
        channels: dict[int, Any] = {}
        reader = StreamReader(f.stream, validate_crcs=check_crcs, record_size_limit=f.record_limit)
        for record in reader.records:
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                channel = channels.get(record.channel_id)
                if channel is None:
                    raise LogReadError(f"message on unknown channel {record.channel_id}")
                schema = schemas.get(channel.schema_id)
                yield RawMessage(
                    channel.topic,
                    _type_name(schema, channel.message_encoding),
                    int(record.log_time),
                    record.data,
                    (k, schema, channel),
                )
            elif isinstance(record, Metadata):
                self.metadata[record.name] = dict(record.metadata)
            elif isinstance(record, (DataEnd, Footer)):
                return

    def decode(self, message: RawMessage) -> Any:
        k, schema, channel = message.handle
        f = self._files[k]
        if schema is None or channel.message_encoding != "cdr":
            raise LogReadError(
                f"{message.topic} is not CDR-encoded ROS 2 data ({channel.message_encoding})"
            )
        dec = f.decoders.get(schema.id)
        if dec is None:
            try:
                dec = _silently(f.factory.decoder_for, channel.message_encoding, schema)
            except Exception as err:
                raise LogReadError(
                    f"the schema of {schema.name!r} on {message.topic} is unreadable "
                    f"({_describe(err)}); the log is corrupt"
                ) from err
            if dec is None:
                raise LogReadError(f"no decoder for {schema.name} on {message.topic}")
            f.decoders[schema.id] = dec
        try:
            return dec(message.data)
        except Exception as err:
            raise LogReadError(
                f"message on {message.topic} at {message.log_time_ns} ns cannot be decoded as "
                f"{schema.name} ({_describe(err)}); the log is corrupt"
            ) from err


def _type_name(schema: Any, message_encoding: str) -> str:
    if schema is None:
        return ""
    if message_encoding != "cdr":
        return f"{schema.name} ({message_encoding})"
    return normalise_msgtype(schema.name)


def _chunk_records(f: _File, ci: Any, *, check_crcs: bool) -> list[Any]:
    """The records of the chunk a chunk index points to. Every length in the chunk's header is
    checked against the index and the file before its data is read (a damaged length makes
    nothing allocate), and the data is read from the file once."""
    import struct

    from mcap.opcode import Opcode
    from mcap.records import Chunk
    from mcap.stream_reader import breakup_chunk

    start, length = int(ci.chunk_start_offset), int(ci.chunk_length)
    if start < 0 or length < 9 + 40 or start + length > f.size:
        raise LogReadError(f"its index points outside the file ({start}+{length} bytes)")
    f.stream.seek(start)
    head = f.stream.read(9 + 32)
    if len(head) < 41 or head[0] != Opcode.CHUNK:
        raise LogReadError("no chunk record where its index points")
    body, t0, t1, size, crc, n_comp = struct.unpack_from("<QQQQII", head, 1)
    if body != length - 9 or n_comp > 64:
        raise LogReadError(f"its lengths disagree with its index ({body} vs {length - 9} bytes)")
    comp = f.stream.read(n_comp + 8)
    n_data = int.from_bytes(comp[n_comp:], "little") if len(comp) == n_comp + 8 else -1
    if n_data != body - 32 - n_comp - 8:
        raise LogReadError(f"its data length {n_data} disagrees with its record ({body} bytes)")
    if size > MAX_CHUNK_BYTES:
        raise LogReadError(
            f"it claims {size} bytes uncompressed, over the {MAX_CHUNK_BYTES >> 20} MiB a chunk "
            "is read to"
        )
    data = f.stream.read(n_data)
    if len(data) != n_data:
        raise LogReadError("it is cut short")
    try:
        compression = comp[:n_comp].decode("utf-8")
    except UnicodeDecodeError:
        raise LogReadError("its compression name is not text") from None
    chunk = Chunk(
        compression=compression,
        data=data,
        message_end_time=t1,
        message_start_time=t0,
        uncompressed_crc=crc,
        uncompressed_size=size,
    )
    return breakup_chunk(chunk, validate_crc=check_crcs)


def is_mcap_file(path: Path) -> bool:
    """True when the file starts with the MCAP magic bytes."""
    try:
        with path.open("rb") as fh:
            return fh.read(len(MCAP_MAGIC)) == MCAP_MAGIC
    except OSError:
        return False


def file_size(path: Path) -> int:
    """Size in bytes of a file, or of all files under a directory."""
    if path.is_dir():
        return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())
    return os.path.getsize(path)


def _silently(fn: Any, *args: Any) -> Any:
    """``fn(*args)`` with Python's stdout and stderr sent nowhere (rosidl's parser prints its
    complaints; library code stays silent).

    Not ``contextlib.redirect_stderr``: an asynchronous exception (SIGTERM turned into
    KeyboardInterrupt by a batch, Ctrl-C) raised inside its ``__enter__``, after the swap,
    leaves ``sys.stderr`` swapped for good, and the interrupted command's last line unseen.
    Here the swap happens inside the ``try`` whose ``finally`` restores it.
    """
    out, err = sys.stdout, sys.stderr
    try:
        sys.stdout = sys.stderr = io.StringIO()
        return fn(*args)
    finally:
        sys.stdout, sys.stderr = out, err
