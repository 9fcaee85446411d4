"""What a plan was made from, and its digest: the record a batch compares to reuse a plan.

A plan ``ecgrasp place LOG`` writes carries ``made_from`` (docs/artifacts.md):

- ``input``: the identity of the log, as the file system sees it: its resolved path and, for
  every file of it (one for an ``.mcap``/``.bag``, each file of a rosbag2 directory, sorted by
  relative path), its size and modification time in integer nanoseconds. The content is not
  hashed: reading a multi-gigabyte log only to decide to skip it would cost as much as planning;
  rewriting a log changes its mtime.
- ``parameters``: everything else that changes the plan: every effective configuration value
  (file + command-line overrides + defaults; not where a value came from), the command-line
  target, whether the detector ran, the ``--frame`` pick, and the identity of the files the
  configuration names (``reader.extrinsics``, ``detect.weights``).
- ``ecgrasp_version``.
- ``digest``: ``"sha256:<hex>"`` of the canonical JSON of the three above (:func:`digest_of`).

:func:`made_from` is the one function that builds it, for the plan (``run_pipeline``) and for a
batch deciding whether an existing plan is still the one it would make
(:func:`ecgrasp.batch.plan_reuse`); :func:`what_changed` says in words why two records differ.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ecgrasp.config import Config
from ecgrasp.io.provenance import tool_version

#: Key of the record in the plan JSON.
MADE_FROM_KEY = "made_from"
#: Prefix of the digest string (the hash algorithm).
DIGEST_PREFIX = "sha256:"
#: Settings whose value names a file that the pipeline reads: their identity is recorded too.
FILE_SETTINGS = (("reader", "extrinsics"), ("detect", "weights"))
#: Integral floats below this magnitude are hashed as integers (exactly representable).
_EXACT_INT_LIMIT = 2.0**53


def file_identity(path: str | os.PathLike) -> dict[str, Any] | None:
    """``{"path": resolved str, "size_bytes": int, "mtime_ns": int}`` of a file; None if absent.

    Parameters
    ----------
    path : path-like
        A file (a symbolic link is followed: the target's size and mtime count).
    """
    p = Path(path)
    try:
        st = p.stat()
    except OSError:
        return None
    return {
        "path": str(p.resolve()),
        "size_bytes": int(st.st_size),
        "mtime_ns": int(st.st_mtime_ns),
    }


def input_identity(path: str | os.PathLike) -> dict[str, Any]:
    """The identity of a log: its resolved path, its kind and its files' sizes and mtimes.

    Parameters
    ----------
    path : path-like
        A log file, or a rosbag2 directory.

    Returns
    -------
    dict
        ``{"path": str, "kind": "file"|"directory"|"missing", "files": [{"path": str,
        "size_bytes": int, "mtime_ns": int}, ...]}``; ``files[*].path`` is relative to the
        directory (the file's own name for a file), sorted; ``mtime_ns`` in nanoseconds since
        the epoch. A missing input is a value (``kind`` ``"missing"``, no files), not an error:
        the job that reads it reports it.
    """
    p = Path(path)
    resolved = str(p.resolve())
    if p.is_dir():
        files = []
        for f in sorted(p.rglob("*"), key=lambda q: q.relative_to(p).as_posix()):
            try:
                if not f.is_file():
                    continue
                st = f.stat()
            except OSError:  # removed while listing: the identity differs either way
                continue
            files.append(
                {
                    "path": f.relative_to(p).as_posix(),
                    "size_bytes": int(st.st_size),
                    "mtime_ns": int(st.st_mtime_ns),
                }
            )
        return {"path": resolved, "kind": "directory", "files": files}
    try:
        st = p.stat()
    except OSError:
        return {"path": resolved, "kind": "missing", "files": []}
    return {
        "path": resolved,
        "kind": "file",
        "files": [{"path": p.name, "size_bytes": int(st.st_size), "mtime_ns": int(st.st_mtime_ns)}],
    }


def _jsonable(value: Any) -> Any:
    """Tuples as lists, non-finite floats as strings (the plan is written without NaN/inf)."""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, tuple | list):
        return [_jsonable(v) for v in value]
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    return value


def effective_parameters(
    config: Config, *, target: str | None, frame: int | None, detect: bool | None
) -> dict[str, Any]:
    """The parameters of one planning run, as :func:`made_from` records them.

    Parameters
    ----------
    config : Config
        The effective configuration (:func:`ecgrasp.config.load_config` + overrides). Only the
        values count, not their sources: the same value from a file or the command line makes
        the same plan.
    target : str, optional
        The ``--target`` text (the configuration's ``pipeline.target`` is among its values). A
        class label is recorded in the form labels are compared in (``Cup`` = ``cup``), as
        both pick the same object; ``id:N`` and ``pixel:U,V`` as given.
    frame : int, optional
        The ``--frame`` index; None = fuse the first ``pipeline.fuse`` valid frames.
    detect : bool or None
        Whether the detector runs; None where it does not apply (planning from an artifact).

    Returns
    -------
    dict
        ``{"configuration": {section: {key: value}}, "target", "detect", "frame",
        "files": {"section.key": file identity or None}}`` (``files`` only for the
        :data:`FILE_SETTINGS` that are set).
    """
    configuration: dict[str, dict[str, Any]] = {}
    for (section, key), (value, _source) in config.values.items():
        configuration.setdefault(section, {})[key] = _jsonable(value)
    files = {}
    for section, key in FILE_SETTINGS:
        named = config.values.get((section, key), (None, ""))[0]
        if named is not None:
            files[f"{section}.{key}"] = file_identity(named)
    return {
        "configuration": configuration,
        "target": _target_key(target),
        "detect": detect,
        "frame": frame,
        "files": files,
    }


def _target_key(target: str | None) -> str | None:
    from ecgrasp.detect.labels import label_key

    if target is None:
        return None
    text = target.strip()
    if text.startswith(("id:", "pixel:")):
        return text
    return label_key(text)


def _canonical(value: Any) -> Any:
    """The hashed form: integral floats as ints (``1`` and ``1.0`` plan alike), keys sorted."""
    if isinstance(value, float) and value.is_integer() and abs(value) < _EXACT_INT_LIMIT:
        return int(value)
    if isinstance(value, list | tuple):
        return [_canonical(v) for v in value]
    if isinstance(value, Mapping):
        return {str(k): _canonical(v) for k, v in value.items()}
    return value


def digest_of(record: Mapping[str, Any]) -> str:
    """``"sha256:<64 hex>"`` over the canonical JSON of ``record`` without its ``digest`` key.

    Canonical JSON: keys sorted, no whitespace, UTF-8, integral floats as integers. The digest of
    a record read back from a plan file equals the one computed before writing it.
    """
    body = _canonical({k: v for k, v in record.items() if k != "digest"})
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return DIGEST_PREFIX + hashlib.sha256(text.encode("utf-8")).hexdigest()


def made_from(
    input_path: str | os.PathLike,
    *,
    config: Config,
    target: str | None,
    frame: int | None,
    detect: bool | None,
    version: str | None = None,
) -> dict[str, Any]:
    """What a plan of ``input_path`` with these options is made from, with its digest.

    Parameters
    ----------
    input_path : path-like
        The log (file or rosbag2 directory) or the artifact planned from.
    config, target, frame, detect
        As :func:`effective_parameters`.
    version : str, optional
        The ecgrasp version; default: this one (:func:`ecgrasp.io.provenance.tool_version`).

    Returns
    -------
    dict
        ``{"digest": "sha256:...", "ecgrasp_version": str, "input": {...}, "parameters": {...}}``
        (see :func:`input_identity`, :func:`effective_parameters`).
    """
    record: dict[str, Any] = {
        "ecgrasp_version": tool_version() if version is None else version,
        "input": input_identity(input_path),
        "parameters": effective_parameters(config, target=target, frame=frame, detect=detect),
    }
    return {"digest": digest_of(record), **record}


def _changed_keys(old: Any, new: Any, prefix: str = "") -> list[str]:
    """Dotted names of the leaves that differ between two nested dicts (canonical values)."""
    if isinstance(old, Mapping) and isinstance(new, Mapping):
        out = []
        for k in sorted(set(old) | set(new), key=str):
            name = f"{prefix}.{k}" if prefix else str(k)
            if k not in old or k not in new:
                out.append(name)
            else:
                out.extend(_changed_keys(old[k], new[k], name))
        return out
    return [] if _canonical(old) == _canonical(new) else [prefix or "value"]


def what_changed(old: Mapping[str, Any], new: Mapping[str, Any]) -> str:
    """Why the record ``old`` (read from a plan) differs from ``new``, in one line.

    Returns
    -------
    str
        E.g. ``"input changed"``, ``"parameters changed (configuration.place.dt_m, target)"``,
        ``"ecgrasp version changed (0.0.9 -> 0.1.0)"``, joined by ``"; "``; or
        ``"digest differs"`` when no recorded part explains the difference.
    """
    why = []
    if _canonical(old.get("input")) != _canonical(new.get("input")):
        why.append("input changed")
    keys = _changed_keys(old.get("parameters", {}), new.get("parameters", {}))
    if keys:
        shown = ", ".join(keys[:5]) + (f", +{len(keys) - 5} more" if len(keys) > 5 else "")
        why.append(f"parameters changed ({shown})")
    if old.get("ecgrasp_version") != new.get("ecgrasp_version"):
        why.append(
            f"ecgrasp version changed ({old.get('ecgrasp_version')} -> "
            f"{new.get('ecgrasp_version')})"
        )
    return "; ".join(why) or "digest differs"
