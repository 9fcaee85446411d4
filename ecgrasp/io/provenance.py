"""What every artifact records about where it came from: tool version and input file."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any


def tool_version() -> str:
    """The ecgrasp version string (imported lazily: ``ecgrasp`` imports nothing heavy)."""
    from ecgrasp import __version__

    return __version__


def input_size_bytes(path: str | os.PathLike) -> int:
    """Size of a log file, or the summed size of a rosbag2 directory's files; 0 if absent."""
    p = Path(path)
    if p.is_dir():
        return sum(f.stat().st_size for f in p.rglob("*") if f.is_file())
    return p.stat().st_size if p.exists() else 0


def input_record(path: str | os.PathLike) -> dict[str, Any]:
    """``{"path": str, "size_bytes": int}`` of an input, as artifacts and plans record it."""
    return {"path": str(path), "size_bytes": input_size_bytes(path)}
