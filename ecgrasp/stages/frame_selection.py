"""Which frames of a log a stage processes (``--frames``)."""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from typing import Any

from ecgrasp.errors import ConfigError


def wanted_frames(
    frames: Sequence[int] | None, frame_count: int, *, log_path: str | os.PathLike
) -> set[int] | None:
    """The 0-based frame indices to process (None: all of them).

    Raises
    ------
    ConfigError
        A requested index is beyond the log's ``frame_count`` frames.
    """
    if frames is None:
        return None
    wanted = set(frames)
    beyond = sorted(k for k in wanted if k >= frame_count)
    if beyond:
        raise ConfigError(
            f"--frames asks for frame {beyond[0]} but {log_path} has {frame_count} "
            f"frames (0-{frame_count - 1})"
        )
    return wanted


def frames_in(log: Any, wanted: set[int] | None) -> Iterator[Any]:
    """The log's frames (``log.frames()``) whose index is in ``wanted`` (all when None)."""
    for fr in log.frames():
        if wanted is None or fr.index in wanted:
            yield fr
