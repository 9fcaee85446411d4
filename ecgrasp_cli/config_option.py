"""The ``--config FILE`` option of ``place`` and ``config``: a TOML file, a pipe, or ``-`` (stdin).

The configuration is read exactly once, here: standard input and a process substitution
``<(...)`` (``/dev/fd/63``, a pipe) cannot be read a second time.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any

import typer

ConfigOpt = Annotated[
    Path | None,
    typer.Option(
        "--config",
        metavar="FILE",
        help="TOML configuration: [section] key = value lines ('ecgrasp config' lists them). "
        "'-' reads it from stdin; a process substitution <(...) works too.",
    ),
]


def is_stdin(path: Path | None) -> bool:
    """Whether ``--config`` names standard input (``-``)."""
    from ecgrasp.config import STDIN

    return path is not None and str(path) == STDIN


def read_config_option(path: Path | None) -> tuple[bytes, str] | None:
    """The ``--config`` content, read once, and its name (``-`` for stdin); None without one."""
    from ecgrasp.config import MAX_CONFIG_BYTES, STDIN, read_config_bytes
    from ecgrasp.errors import ConfigError

    if path is None:
        return None
    if not is_stdin(path):
        return read_config_bytes(path), str(path)
    if sys.stdin is None:
        raise ConfigError("--config -: there is no standard input to read the configuration from")
    if sys.stdin.isatty():
        sys.stderr.write("reading the configuration from stdin (end it with Ctrl-D)\n")
    data = sys.stdin.buffer.read(MAX_CONFIG_BYTES + 1)
    if len(data) > MAX_CONFIG_BYTES:
        raise ConfigError(
            f"--config -: over {MAX_CONFIG_BYTES >> 20} MiB on stdin; that is no configuration"
        )
    return data, STDIN


def load_config_option(path: Path | None) -> Any:
    """The :class:`~ecgrasp.config.Config` of ``--config`` (defaults without one)."""
    from ecgrasp.config import load_config

    src = read_config_option(path)
    if src is None:
        return load_config()
    return load_config(text=src[0], name=src[1])
