"""How commands talk to the user: JSON on stdout, human lines and progress on stderr."""

from __future__ import annotations

import json
import sys
from collections.abc import Iterable, Iterator
from typing import Annotated, Any, TypeVar

import typer

T = TypeVar("T")

#: ``--overwrite`` and ``--json``, the same on every command that writes or prints a result.
OverwriteOpt = Annotated[bool, typer.Option("--overwrite", help="Replace the output.")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print only JSON on stdout.")]


def _default(o: Any) -> Any:
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def emit_json(obj: Any) -> None:
    """Print ``obj`` as one JSON document on stdout (the only thing ``--json`` prints there)."""
    sys.stdout.write(json.dumps(obj, default=_default, indent=2) + "\n")
    sys.stdout.flush()


def say(line: str) -> None:
    """A human-readable result line on stdout (suppressed by the caller under ``--json``)."""
    sys.stdout.write(line + "\n")


def warn(line: str) -> None:
    """A warning on stderr."""
    sys.stderr.write(f"warning: {line}\n")


def progress(items: Iterable[T], *, label: str, total: int | None = None) -> Iterator[T]:
    """Yield ``items``, drawing a one-line counter on stderr only when stderr is a terminal."""
    tty = sys.stderr.isatty()
    n = 0
    for item in items:
        yield item
        n += 1
        if tty:
            of = f"/{total}" if total else ""
            sys.stderr.write(f"\r{label}: {n}{of}")
            sys.stderr.flush()
    if tty and n:
        sys.stderr.write("\n")
