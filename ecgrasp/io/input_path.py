"""What an input path may be: a regular file or a directory, never a stream that can block.

A named pipe (FIFO) with no writer blocks its reader forever; a character device such as
``/dev/zero`` or ``/dev/urandom`` never ends; a socket cannot be opened as a file. Logs, plans
and stage artifacts are therefore checked with :func:`check_input_path` before they are opened
(the path's target, after symbolic links: a link to a log is a log, a link loop is refused).
The configuration file is the one exception: ``--config <(...)`` reads a stream on purpose
(``ecgrasp.config.read_config_bytes``).
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

from ecgrasp.errors import EcgraspError, LogReadError

_KINDS = (
    (stat.S_ISFIFO, "a named pipe (FIFO)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def special_kind(mode: int) -> str | None:
    """``"a named pipe (FIFO)"``, ``"a character device"``, ... for an ``st_mode`` that is
    neither a regular file nor a directory; None for those two."""
    if stat.S_ISREG(mode) or stat.S_ISDIR(mode):
        return None
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def check_input_path(
    path: str | os.PathLike,
    *,
    what: str = "log",
    accepts: str = "a .mcap file, a rosbag2 directory or a ROS 1 .bag file",
    error: type[EcgraspError] = LogReadError,
    directory: bool = True,
) -> Path:
    """``path`` as a Path when it names a regular file (or, with ``directory``, a directory).

    Raises ``error`` with one line naming the path, what it is instead and what is expected:
    missing, a link loop, unreadable metadata, a FIFO, a device, a socket (or a directory when
    ``directory`` is False). Nothing is opened, so nothing blocks.
    """
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise error(f"{what} {p} does not exist; pass {accepts}") from None
    except OSError as err:
        if err.errno == errno.ELOOP:
            raise error(f"{what} {p} is a loop of symbolic links; pass {accepts}") from None
        raise error(f"cannot open {what} {p}: {err.strerror or err}") from None
    kind = special_kind(st.st_mode)
    if kind is None and stat.S_ISDIR(st.st_mode) and not directory:
        kind = "a directory"
    if kind is not None:
        raise error(f"{what} {p} is {kind}, not a file ecgrasp can read; pass {accepts}")
    return p
