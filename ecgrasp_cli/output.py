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


def one_line(text: str) -> str:
    """``text`` safe to print as one terminal line: every control or format character (newline,
    carriage return, escape, bidirectional overrides, line separators) written as its Python
    escape, so that a string from a log (a target name, a topic) cannot start a line of its
    own, forge an ``error:`` line, move the cursor or reorder what the user reads."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def say(line: str) -> None:
    """A human-readable result line on stdout (suppressed by the caller under ``--json``)."""
    sys.stdout.write(one_line(line) + "\n")


def warn(line: str) -> None:
    """A warning on stderr."""
    sys.stderr.write(f"warning: {one_line(line)}\n")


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
