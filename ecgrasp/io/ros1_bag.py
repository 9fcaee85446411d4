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
        self._reader = Reader(self.path)
        try:
            self._reader.open()
        except Exception as err:  # rosbags raises ReaderError, and asserts on some damage
            msg = _first_line(err)
            if "not indexed" in msg or "index" in msg.lower():
                raise LogReadError(
                    f"{self.path} has no readable index ({msg}); the recording was probably cut "
                    f"off: run 'rosbag reindex {self.path}' and retry"
                ) from err
            raise LogReadError(f"{self.path} is not a readable ROS 1 bag: {msg}") from err
        self._typestore = get_typestore(Stores.ROS1_NOETIC)
        for conn in self._reader.connections:
            if conn.msgtype in self._typestore.fielddefs:
                continue
            # An unusable definition only matters if that topic is decoded (and then says so).
            with contextlib.suppress(Exception):
                self._typestore.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))

    def close(self) -> None:
        self._reader.close()

    @property
    def connections(self) -> list[Any]:
        return list(self._reader.connections)

    def messages(
        self, topics: Collection[str] | None = None, *, check_crcs: bool = True
    ) -> Iterator[RawMessage]:
        """Stream messages in time order; stops at a damaged chunk, setting :attr:`damage`.

        ROS 1 bags carry no checksums; ``check_crcs`` exists for the common interface.
        """
        self.damage = None
        conns = [c for c in self._reader.connections if topics is None or c.topic in topics]
        if not conns:
            return
        try:
            for conn, t_ns, raw in self._reader.messages(connections=conns):
                yield RawMessage(conn.topic, conn.msgtype, int(t_ns), raw, conn)
        except Exception as err:
            self.damage = _first_line(err)

    def decode(self, message: RawMessage) -> Any:
        try:
            return self._typestore.deserialize_ros1(message.data, message.msgtype)
        except Exception as err:
            raise LogReadError(
                f"message on {message.topic} at {message.log_time_ns} ns cannot be decoded as "
                f"{message.msgtype} ({_first_line(err)}); the bag is corrupt"
            ) from err
