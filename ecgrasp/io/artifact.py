"""Stage artifacts: the files each pipeline stage reads and writes (MCAP or NPZ, same content).

An artifact is a sequence of per-frame records. Each record carries the source frame's index and
timestamp, a JSON ``meta`` dict, named *tables* (columns of equal length, one row per object) and
named *arrays* (images, point clouds). The whole artifact carries its ``stage`` name and a
``provenance`` dict (tool version, stage, parameters, input file name and size, ...).

MCAP layout (JSON message encoding, JSON schemas, so any MCAP tool can open it):

- metadata record ``ecgrasp`` with keys ``stage``, ``format`` and ``provenance`` (JSON);
- channel ``/ecgrasp/<stage>`` (schema ``ecgrasp.<stage>.frame``), one message per frame, log time
  = the source frame's timestamp; arrays travel base64-encoded with dtype and shape;
- optional display channels (Foxglove well-known schemas such as ``foxglove.ImageAnnotations``)
  that other viewers show and that :func:`read_artifact` ignores.

NPZ layout (``numpy.load(..., allow_pickle=False)`` reads it):

- ``__ecgrasp__``: a 0-d string array holding the JSON header (stage, format, provenance, and per
  frame its index, timestamp and meta);
- ``<table>/<column>``: the column concatenated over frames, plus ``<table>/frame_row`` telling
  which frame (position in the header's frame list) each row belongs to;
- ``frames/<k>/<array>``: array ``<array>`` of the k-th frame.
"""

from __future__ import annotations

import base64
import json
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ecgrasp.errors import ArtifactError
from ecgrasp.io.atomic import atomic_outputs
from ecgrasp.io.input_path import check_input_path

FORMAT = "ecgrasp.artifact/1"


@dataclass
class ArtifactFrame:
    """One frame's worth of a stage's output.

    Attributes
    ----------
    index : int
        Frame index in the source log.
    log_time_ns : int
        The source frame's timestamp, integer nanoseconds.
    meta : dict
        JSON-serialisable per-frame values (status, plane, timings, ...).
    tables : dict of str to dict of str to ndarray
        Named tables; each is a dict of 1-D (or (N, k)) columns sharing their first dimension.
    arrays : dict of str to ndarray
        Named arrays of any shape (label images, point clouds, field grids).
    """

    index: int
    log_time_ns: int
    meta: dict[str, Any] = field(default_factory=dict)
    tables: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    arrays: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass
class Artifact:
    """A stage's output: its name, its provenance and its frames."""

    stage: str
    provenance: dict[str, Any]
    frames: list[ArtifactFrame]


@dataclass(frozen=True)
class DisplayMessage:
    """A message for other viewers only (e.g. ``foxglove.ImageAnnotations``); not read back."""

    topic: str
    schema_name: str
    schema: dict[str, Any]
    log_time_ns: int
    payload: dict[str, Any]


# ---------------------------------------------------------------------------------------------
# array <-> JSON


def _encode_array(a: np.ndarray) -> dict[str, Any]:
    a = np.asarray(a)
    if a.dtype.kind in "US":
        return {"dtype": "str", "shape": list(a.shape), "values": a.astype(str).ravel().tolist()}
    if a.dtype.kind == "O":
        raise ArtifactError("object arrays cannot be stored in an artifact")
    a = np.ascontiguousarray(a)
    le = a.dtype.newbyteorder("<") if a.dtype.byteorder == ">" else a.dtype
    return {
        "dtype": np.dtype(le).str,
        "shape": list(a.shape),
        "data_b64": base64.b64encode(a.astype(le, copy=False).tobytes()).decode("ascii"),
    }


def _decode_array(d: dict[str, Any]) -> np.ndarray:
    try:
        shape = tuple(int(s) for s in d["shape"])
        if d["dtype"] == "str":
            return np.array(d["values"], dtype=str).reshape(shape)
        dtype = np.dtype(d["dtype"])
        if dtype.kind == "O":
            raise ValueError("object dtype")
        raw = base64.b64decode(d["data_b64"], validate=True)
        return np.frombuffer(raw, dtype=dtype).reshape(shape).copy()
    except (KeyError, TypeError, ValueError) as err:
        raise ArtifactError(f"artifact holds a malformed array ({err})") from err


def _frame_to_json(fr: ArtifactFrame) -> dict[str, Any]:
    return {
        "index": int(fr.index),
        "log_time_ns": int(fr.log_time_ns),
        "meta": fr.meta,
        "tables": {
            name: {col: _encode_array(v) for col, v in cols.items()}
            for name, cols in fr.tables.items()
        },
        "arrays": {name: _encode_array(v) for name, v in fr.arrays.items()},
    }


def _frame_from_json(d: dict[str, Any]) -> ArtifactFrame:
    try:
        return ArtifactFrame(
            index=int(d["index"]),
            log_time_ns=int(d["log_time_ns"]),
            meta=dict(d.get("meta", {})),
            tables={
                name: {col: _decode_array(v) for col, v in cols.items()}
                for name, cols in d.get("tables", {}).items()
            },
            arrays={name: _decode_array(v) for name, v in d.get("arrays", {}).items()},
        )
    except (KeyError, TypeError, ValueError, AttributeError) as err:
        raise ArtifactError(f"artifact holds a malformed frame record ({err})") from err


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"{type(o).__name__} is not JSON serialisable")


def dumps(obj: Any) -> str:
    """JSON text of ``obj``; numpy scalars and arrays become plain numbers and lists."""
    return json.dumps(obj, default=_json_default, allow_nan=True)


FRAME_SCHEMA = {
    "type": "object",
    "title": "ecgrasp stage frame record",
    "properties": {
        "index": {"type": "integer", "description": "frame index in the source log"},
        "log_time_ns": {"type": "integer", "description": "source frame timestamp (ns)"},
        "meta": {"type": "object"},
        "tables": {
            "type": "object",
            "description": "named tables, each a dict of columns {dtype, shape, data_b64|values}",
        },
        "arrays": {"type": "object", "description": "named arrays {dtype, shape, data_b64|values}"},
    },
    "required": ["index", "log_time_ns"],
}


# ---------------------------------------------------------------------------------------------
# writing


def write_artifact(
    path: str | os.PathLike,
    artifact: Artifact,
    *,
    overwrite: bool = False,
    display: Iterable[DisplayMessage] = (),
) -> Path:
    """Write ``artifact`` atomically to ``path`` (``.npz`` → NPZ, anything else → MCAP).

    Raises :class:`ArtifactError` if the output exists (without ``overwrite``) or cannot be
    written.
    """
    return write_artifacts([(path, artifact, display)], overwrite=overwrite)[0]


def write_artifacts(
    items: Sequence[tuple[str | os.PathLike, Artifact, Iterable[DisplayMessage]]],
    *,
    overwrite: bool = False,
    texts: Sequence[tuple[str | os.PathLike, str]] = (),
) -> list[Path]:
    """Write several artifacts, and ``texts`` (``(path, UTF-8 text)``, e.g. the plan JSON),
    all or nothing (:func:`ecgrasp.io.atomic.atomic_outputs`): ``(path, artifact, display
    messages)`` each; a failure leaves none of them written. Returns every path written."""
    paths = [Path(p) for p, _, _ in items] + [Path(p) for p, _ in texts]
    with atomic_outputs(paths, overwrite=overwrite) as temps:
        for tmp, p, (_, artifact, display) in zip(temps, paths, items, strict=False):
            try:
                if p.suffix.lower() == ".npz":
                    _write_npz(tmp, artifact)
                else:
                    _write_mcap(tmp, artifact, display)
            except OSError as err:  # a write() names no file: say which one met the fault
                if err.filename is None:
                    err.filename = str(tmp)
                raise
        for tmp, (_, text) in zip(temps[len(items) :], texts, strict=True):
            try:
                tmp.write_text(text, encoding="utf-8")
            except OSError as err:
                if err.filename is None:
                    err.filename = str(tmp)
                raise
    return paths


def _write_mcap(tmp: Path, artifact: Artifact, display: Iterable[DisplayMessage]) -> None:
    from mcap.writer import CompressionType, Writer

    with open(tmp, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile="", library=f"ecgrasp {_version()}")
        w.add_metadata(
            "ecgrasp",
            {"stage": artifact.stage, "format": FORMAT, "provenance": dumps(artifact.provenance)},
        )
        schema_id = w.register_schema(
            name=f"ecgrasp.{artifact.stage}.frame",
            encoding="jsonschema",
            data=json.dumps(FRAME_SCHEMA).encode(),
        )
        channel_id = w.register_channel(
            topic=f"/ecgrasp/{artifact.stage}", message_encoding="json", schema_id=schema_id
        )
        # Display messages are grouped by topic; each topic gets its schema once.
        display_channels: dict[str, int] = {}
        pending = sorted(display, key=lambda m: m.log_time_ns)
        for seq, fr in enumerate(artifact.frames):
            data = dumps(_frame_to_json(fr)).encode()
            t = int(fr.log_time_ns)
            w.add_message(channel_id, log_time=t, publish_time=t, data=data, sequence=seq)
        for seq, m in enumerate(pending):
            if m.topic not in display_channels:
                sid = w.register_schema(
                    name=m.schema_name, encoding="jsonschema", data=json.dumps(m.schema).encode()
                )
                display_channels[m.topic] = w.register_channel(
                    topic=m.topic, message_encoding="json", schema_id=sid
                )
            t = int(m.log_time_ns)
            w.add_message(
                display_channels[m.topic],
                log_time=t,
                publish_time=t,
                data=dumps(m.payload).encode(),
                sequence=seq,
            )
        w.finish()


def _write_npz(tmp: Path, artifact: Artifact) -> None:
    header = {
        "stage": artifact.stage,
        "format": FORMAT,
        "provenance": artifact.provenance,
        "frames": [
            {"index": fr.index, "log_time_ns": fr.log_time_ns, "meta": fr.meta}
            for fr in artifact.frames
        ],
    }
    out: dict[str, np.ndarray] = {"__ecgrasp__": np.array(dumps(header))}
    table_names = sorted({t for fr in artifact.frames for t in fr.tables})
    for tname in table_names:
        cols = sorted({c for fr in artifact.frames for c in fr.tables.get(tname, {})})
        rows = []
        for k, fr in enumerate(artifact.frames):
            tab = fr.tables.get(tname, {})
            n = len(next(iter(tab.values()))) if tab else 0
            rows.append(np.full(n, k, dtype=np.int32))
        out[f"{tname}/frame_row"] = np.concatenate(rows) if rows else np.zeros(0, np.int32)
        for c in cols:
            parts = [
                np.asarray(fr.tables[tname][c])
                for fr in artifact.frames
                if tname in fr.tables and c in fr.tables[tname]
            ]
            out[f"{tname}/{c}"] = np.concatenate(parts) if parts else np.zeros(0)
    for k, fr in enumerate(artifact.frames):
        for name, arr in fr.arrays.items():
            out[f"frames/{k}/{name}"] = np.asarray(arr)
    with open(tmp, "wb") as f:
        np.savez_compressed(f, **out)


# ---------------------------------------------------------------------------------------------
# reading


def read_artifact(path: str | os.PathLike, *, expect_stage: str | None = None) -> Artifact:
    """Read an artifact written by :func:`write_artifact`.

    Parameters
    ----------
    path : path-like
        ``.npz`` or MCAP file.
    expect_stage : str, optional
        If given, the artifact must come from that stage, else :class:`ArtifactError` says which
        stage it does come from.
    """
    p = check_input_path(
        path,
        what="artifact",
        accepts="a stage artifact (.mcap or .npz) written by ecgrasp",
        error=ArtifactError,
        directory=False,
    )
    art = _read_npz(p) if p.suffix.lower() == ".npz" else _read_mcap(p)
    if expect_stage is not None and art.stage != expect_stage:
        raise ArtifactError(
            f"{p} is a '{art.stage}' artifact but a '{expect_stage}' artifact is needed here"
        )
    return art


def artifact_stage(path: str | os.PathLike) -> str | None:
    """The stage name of an ecgrasp artifact, or ``None`` if ``path`` is not one (e.g. a log)."""
    p = Path(path)
    if not p.is_file():
        return None
    try:
        if p.suffix.lower() == ".npz":
            with np.load(p, allow_pickle=False) as z:
                if "__ecgrasp__" not in z.files:
                    return None
                return str(json.loads(str(z["__ecgrasp__"]))["stage"])
        from mcap.reader import make_reader

        with open(p, "rb") as f:
            for rec in make_reader(f).iter_metadata():
                if rec.name == "ecgrasp":
                    return rec.metadata.get("stage")
    except Exception:
        return None
    return None


def _read_npz(p: Path) -> Artifact:
    try:
        with np.load(p, allow_pickle=False) as z:
            if "__ecgrasp__" not in z.files:
                raise ArtifactError(f"{p} is an NPZ file but not an ecgrasp artifact")
            header = json.loads(str(z["__ecgrasp__"]))
            frames = [
                ArtifactFrame(
                    index=int(h["index"]), log_time_ns=int(h["log_time_ns"]), meta=h["meta"]
                )
                for h in header["frames"]
            ]
            for key in z.files:
                if key == "__ecgrasp__":
                    continue
                parts = key.split("/")
                if parts[0] == "frames" and len(parts) == 3:
                    frames[int(parts[1])].arrays[parts[2]] = z[key]
            table_names = {k.split("/")[0] for k in z.files if k.endswith("/frame_row")}
            for tname in table_names:
                frame_row = z[f"{tname}/frame_row"]
                cols = [k for k in z.files if k.startswith(f"{tname}/") and k.count("/") == 1]
                for k, fr in enumerate(frames):
                    sel = frame_row == k
                    fr.tables[tname] = {
                        c.split("/", 1)[1]: z[c][sel] for c in cols if not c.endswith("/frame_row")
                    }
            return Artifact(stage=header["stage"], provenance=header["provenance"], frames=frames)
    except ArtifactError:
        raise
    except Exception as err:
        raise ArtifactError(f"cannot read NPZ artifact {p}: {err}") from err


def _read_mcap(p: Path) -> Artifact:
    from mcap.reader import make_reader

    try:
        with open(p, "rb") as f:
            reader = make_reader(f)
            meta = None
            for rec in reader.iter_metadata():
                if rec.name == "ecgrasp":
                    meta = rec.metadata
            if meta is None:
                raise ArtifactError(
                    f"{p} is not an ecgrasp artifact (no 'ecgrasp' metadata); "
                    "if it is a recorded log, pass it to a stage that reads logs"
                )
            stage = meta["stage"]
            frames = [
                _frame_from_json(json.loads(msg.data))
                for _, _, msg in reader.iter_messages(topics=[f"/ecgrasp/{stage}"])
            ]
            frames.sort(key=lambda fr: (fr.index, fr.log_time_ns))
            return Artifact(stage=stage, provenance=json.loads(meta["provenance"]), frames=frames)
    except ArtifactError:
        raise
    except Exception as err:
        raise ArtifactError(f"cannot read MCAP artifact {p}: {err}") from err


def _version() -> str:
    from ecgrasp import __version__

    return __version__
