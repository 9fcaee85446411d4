"""A ``.rrd`` recording on disk: which rerun version wrote it, and whether ours can show it.

Rerun's file format is tied to the SDK that wrote it: a viewer shows files from its own release,
and a file from another release may load partly, or not at all, without a clear word. So
``ecgrasp view scene.rrd`` reads the version from the file's header before it opens a viewer.

The header (rerun's ``re_log_encoding``) is 12 bytes: a 4-byte magic (``RRF0``, ``RRF1`` or
``RRF2``), the writer's version as 4 bytes (major, minor, patch, pre-release flag), then 4 bytes
of encoding options.
"""

from __future__ import annotations

import os
from pathlib import Path

from ecgrasp.errors import ArtifactError

#: Magic bytes of rerun's .rrd streams, oldest first.
RRD_MAGICS = (b"RRF0", b"RRF1", b"RRF2")
HEADER_BYTES = 12


def rrd_writer_version(path: str | os.PathLike) -> tuple[int, int, int]:
    """The rerun version (major, minor, patch) that wrote the ``.rrd`` at ``path``.

    Raises
    ------
    ArtifactError
        The file cannot be read or does not start with a rerun header.
    """
    p = Path(path)
    try:
        with p.open("rb") as fh:
            head = fh.read(HEADER_BYTES)
    except OSError as err:
        raise ArtifactError(f"cannot read recording {p}: {err.strerror or err}") from err
    if len(head) < HEADER_BYTES or head[:4] not in RRD_MAGICS:
        raise ArtifactError(f"{p} is not a Rerun recording (no .rrd header)")
    major, minor, patch = head[4], head[5], head[6]
    return int(major), int(minor), int(patch)


def installed_rerun_version() -> tuple[int, int, int] | None:
    """The installed rerun-sdk's version (major, minor, patch), ``None`` when it is missing."""
    import re
    from importlib import metadata

    try:
        text = metadata.version("rerun-sdk")
    except metadata.PackageNotFoundError:
        return None
    m = re.match(r"(\d+)\.(\d+)\.(\d+)", text)
    return None if m is None else (int(m[1]), int(m[2]), int(m[3]))


def version_text(version: tuple[int, int, int]) -> str:
    """``(0, 47, 0)`` → ``"0.47.0"``."""
    return ".".join(str(v) for v in version)


def check_rrd_version(path: str | os.PathLike) -> tuple[int, int, int]:
    """The writer's version of ``path`` when the installed rerun-sdk can show it; else raises.

    Rerun keeps its format within a release line (same major and minor); a file of another
    line is refused with the two versions and what to do.

    Raises
    ------
    ArtifactError
        Not a recording, or written by another rerun release than the installed one.
    """
    written = rrd_writer_version(path)
    ours = installed_rerun_version()
    if ours is None:
        raise ArtifactError("rerun-sdk is not installed: it comes with ecgrasp; run `make setup`")
    if written[:2] != ours[:2]:
        w, o = version_text(written), version_text(ours)
        raise ArtifactError(
            f"{path} was written by rerun {w}, but this ecgrasp has rerun-sdk {o}: open it with "
            f"that release's viewer (pip install rerun-sdk=={w}; rerun {path}) or remake it "
            "with `ecgrasp view ARTIFACT... --rrd PATH`"
        )
    return written
