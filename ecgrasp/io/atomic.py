"""Atomic output files: write to a temporary sibling, then rename over the target."""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path

from ecgrasp.errors import ArtifactError


def check_output_path(path: str | os.PathLike, *, overwrite: bool) -> Path:
    """Validate an output path before any work is done.

    Raises :class:`ArtifactError` when the file exists and ``overwrite`` is false, or when its
    directory does not exist.
    """
    p = Path(path)
    if p.exists() and not overwrite:
        raise ArtifactError(f"output {p} already exists; pass --overwrite to replace it")
    if p.exists() and p.is_dir():
        raise ArtifactError(f"output {p} is a directory; give a file name")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise ArtifactError(f"output directory {parent} does not exist; create it first")
    return p


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


#: The faults of the machine, not of ecgrasp: a write that meets one of these is one line
#: naming the path (exit 1), not an "unexpected" error asking for a report
MACHINE_FAULTS = frozenset(
    {
        errno.ENOSPC,
        errno.EDQUOT,
        errno.EROFS,
        errno.EACCES,
        errno.EPERM,
        errno.EIO,
        errno.EFBIG,
        errno.ENAMETOOLONG,
        errno.EMFILE,
        errno.ENFILE,
    }
)


def fault_line(err: OSError, path: Path) -> str:
    """``cannot write PATH: No space left on device (ENOSPC)``."""
    code = errno.errorcode.get(err.errno or 0, "")
    why = err.strerror or str(err)
    return f"cannot write {path}: {why}{f' ({code})' if code else ''}"


@contextlib.contextmanager
def atomic_outputs(
    paths: Sequence[str | os.PathLike], *, overwrite: bool = False
) -> Iterator[list[Path]]:
    """Yield one temporary path next to each of ``paths``; when the block succeeds, rename
    each over its target. All or nothing: every file is written in full before the first
    rename, and on any exception (a full disk, SIGTERM, Ctrl-C) every temporary file is
    removed and no target is touched.

    Raises :class:`ArtifactError` for an existing target without ``overwrite``, a missing
    directory, or a machine fault (:data:`MACHINE_FAULTS`: full, read-only, not permitted...)
    while creating, writing or renaming, naming the path.
    """
    targets = [check_output_path(p, overwrite=overwrite) for p in paths]
    temps: list[Path] = []
    current = targets[0] if targets else Path(".")
    try:
        for target in targets:
            current = target
            fd, tmp_name = tempfile.mkstemp(
                prefix=f".{target.name}.",
                suffix=".part",
                dir=target.parent if str(target.parent) else ".",
            )
            os.close(fd)
            temps.append(Path(tmp_name))
        yield temps
        mode = 0o666 & ~_umask()
        for tmp, target in zip(temps, targets, strict=True):
            current = target
            # mkstemp creates the file 0600; give the output the usual permissions
            os.chmod(tmp, mode)
            os.replace(tmp, target)
    except BaseException as err:
        for tmp in temps:
            with contextlib.suppress(OSError):
                tmp.unlink()
        if isinstance(err, OSError) and err.errno in MACHINE_FAULTS:
            raise ArtifactError(fault_line(err, _named(err, temps, targets, current))) from None
        raise


def _named(err: OSError, temps: list[Path], targets: list[Path], current: Path) -> Path:
    """The target an OSError is about (its temporary file names it, else the current one)."""
    if err.filename is not None:
        for tmp, target in zip(temps, targets, strict=False):
            if str(tmp) == str(err.filename):
                return target
    return current


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike, *, overwrite: bool = False) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success rename it to ``path``
    (:func:`atomic_outputs` of one path: a failed run leaves no half-written output)."""
    with atomic_outputs([path], overwrite=overwrite) as (tmp,):
        yield tmp
