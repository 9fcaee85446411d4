"""The record every log container yields: one raw (still serialised) message.

:mod:`ecgrasp.io.mcap_source` (ROS 2 MCAP, rosbag2 directories) and :mod:`ecgrasp.io.ros1_bag`
(ROS 1 bags) both implement :class:`MessageSource`; :mod:`ecgrasp.io.log_reader` builds RGB-D
frames on top of either without knowing which.
"""

from __future__ import annotations

from collections.abc import Collection, Iterator
from typing import Any, NamedTuple, Protocol


class RawMessage(NamedTuple):
    """One message as stored: topic, ROS 2 style type name, log time, serialised bytes."""

    topic: str
    msgtype: str  # "pkg/msg/Type" (ROS 1 names are normalised to this form)
    log_time_ns: int
    data: bytes | memoryview
    handle: Any  # what the source needs to decode it (schema / connection)


class MessageSource(Protocol):
    """A log container streaming :class:`RawMessage` records in (log) time order."""

    kind: str  # "mcap", "rosbag2" or "ros1"
    metadata: dict[str, dict[str, str]]
    damage: str | None  # why the last iteration stopped early, None when it reached the end
    lost: list[str]  # damaged parts the last iteration skipped and read on past

    def messages(
        self, topics: Collection[str] | None = None, *, check_crcs: bool = True
    ) -> Iterator[RawMessage]:
        """Stream messages (only of ``topics`` when given); stops early at damage."""
        ...

    def decode(self, message: RawMessage) -> Any:
        """Deserialise a message into an object with the ROS fields as attributes."""
        ...

    def close(self) -> None: ...


def normalise_msgtype(name: str) -> str:
    """``sensor_msgs/Image`` → ``sensor_msgs/msg/Image``; ROS 2 names are unchanged."""
    parts = name.split("/")
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    return name
