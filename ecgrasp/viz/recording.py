"""Open a Rerun recording that goes to a viewer, to a ``.rrd`` file, or both.

A viewer is either spawned (``spawn=True``, the ``rerun`` executable that ships with rerun-sdk;
it needs a display) or reached at a gRPC url (``rerun+http://HOST:PORT/relay``; rerun before 0.47
said ``/proxy``, which 0.47 still accepts): a running viewer, or the headless web viewer of
:mod:`ecgrasp.viz.web_viewer`. Written for rerun-sdk 0.47 (``pyproject.toml`` bounds it to that
release line). A ``.rrd`` file is written atomically: to a temporary sibling while logging,
renamed over the target when the recording is closed without error, so a failed run leaves no
half-written recording.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ecgrasp.errors import ConfigError, EcgraspError
from ecgrasp.io.atomic import atomic_output, check_output_path
from ecgrasp.viz import entities as ent
from ecgrasp.viz.ports import DEFAULT_VIEWER_PORT, VIEWER_URL_PATHS

if TYPE_CHECKING:
    import rerun as rr

APPLICATION_ID = "ecgrasp"


class ViewerError(EcgraspError):
    """The Rerun viewer cannot be started or reached."""


def viewer_executable() -> str | None:
    """The ``rerun`` viewer that ships with rerun-sdk: on PATH, else beside this Python.

    ``.venv/bin/ecgrasp`` runs without an activated virtualenv, so PATH alone may miss it.
    """
    import shutil
    import sys

    found = shutil.which("rerun")
    if found:
        return found
    beside = Path(sys.executable).parent / "rerun"
    return str(beside) if beside.exists() else None


def check_rrd_path(path: str | os.PathLike, *, overwrite: bool) -> Path:
    """Validate a ``--rrd`` output before any work is done.

    Raises :class:`ConfigError` when the name does not end in ``.rrd`` and
    :class:`~ecgrasp.errors.ArtifactError` when it exists (without ``overwrite``) or its folder
    does not exist.
    """
    p = Path(path)
    if p.suffix.lower() != ".rrd":
        raise ConfigError(f"--rrd {p}: a Rerun recording file name must end in .rrd")
    return check_output_path(p, overwrite=overwrite)


def check_viewer_url(url: str) -> str:
    """Validate a viewer gRPC url (``rerun+http://HOST:PORT/relay``); returns it unchanged."""
    ok_scheme = url.startswith(("rerun://", "rerun+http://", "rerun+https://"))
    if not ok_scheme or not url.rstrip("/").endswith(VIEWER_URL_PATHS):
        raise ConfigError(
            f"--rerun-url {url!r} is not a Rerun viewer url; expected e.g. "
            "rerun+http://127.0.0.1:9876/relay"
        )
    return url


def viewer_url(port: int, *, host: str = "127.0.0.1") -> str:
    """The gRPC url of a viewer or relay listening on ``host:port``."""
    return f"rerun+http://{host}:{int(port)}{VIEWER_URL_PATHS[0]}"


def display_missing(environ: Mapping[str, str] | None = None) -> str | None:
    """Why a native viewer cannot open a window here, or ``None`` when it can.

    On Linux a window needs an X11 (``DISPLAY``) or Wayland (``WAYLAND_DISPLAY`` /
    ``WAYLAND_SOCKET``) session; macOS and Windows always have one.
    """
    import sys

    env = os.environ if environ is None else environ
    if not sys.platform.startswith("linux"):
        return None
    if any(env.get(k) for k in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET")):
        return None
    return "no display (neither DISPLAY nor WAYLAND_DISPLAY is set)"


def check_display(environ: Mapping[str, str] | None = None) -> None:
    """Raise :class:`ViewerError` before any work when a viewer window cannot be opened."""
    why = display_missing(environ)
    if why is not None:
        raise ViewerError(
            f"cannot open a Rerun viewer: {why}; save a recording with --rrd PATH, stream to a "
            "viewer elsewhere with --rerun-url URL, or serve a web viewer with --serve-web"
        )


def set_frame_time(rec: rr.RecordingStream, *, index: int, log_time_ns: int) -> None:
    """Put the following log calls at source frame ``index`` / timestamp ``log_time_ns``.

    Sets the two timelines of every ecgrasp recording: ``frame`` (sequence, the frame index in
    the source log) and ``capture_time`` (timestamp, the log's own clock, integer nanoseconds).
    """
    rec.set_time(ent.FRAME_TIMELINE, sequence=int(index))
    rec.set_time(ent.CAPTURE_TIMELINE, timestamp=np.datetime64(int(log_time_ns), "ns"))


@contextlib.contextmanager
def open_recording(
    *,
    rrd_path: str | os.PathLike | None = None,
    spawn: bool = False,
    url: str | None = None,
    overwrite: bool = False,
    recording_name: str | None = None,
    blueprint: Any | None = None,
    recording_id: str | None = None,
    port: int = DEFAULT_VIEWER_PORT,
) -> Iterator[rr.RecordingStream]:
    """A recording stream sending to the requested sinks; closed (and the file renamed) on exit.

    Parameters
    ----------
    rrd_path : path-like, optional
        Save the recording there (``.rrd``), atomically.
    spawn : bool
        Spawn a Rerun viewer (listening on ``port``) and stream to it.
    url : str, optional
        Stream to a running viewer at this gRPC url instead of spawning one.
    overwrite : bool
        Replace an existing ``rrd_path``.
    recording_name : str, optional
        Shown in the viewer's recording list.
    blueprint : rerun.blueprint.Blueprint, optional
        Sent as the active and default blueprint (default: :func:`default_blueprint`).
    recording_id : str, optional
        Fixed recording id (tests); default a fresh random one.
    port : int
        Port of a spawned viewer.

    Raises
    ------
    ConfigError
        No sink requested, or a malformed url / file name.
    ViewerError
        The viewer cannot be spawned (no display, or the executable fails).
    """
    if rrd_path is None and not spawn and url is None:
        raise ConfigError("nothing to send the recording to: give --rrd PATH, --rerun or a url")
    if url is not None:
        check_viewer_url(url)
    if rrd_path is not None:
        check_rrd_path(rrd_path, overwrite=overwrite)
    if spawn:
        check_display()

    import rerun as rr

    from ecgrasp.viz.blueprint import default_blueprint

    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
    # Only our own timelines (frame, capture_time): the wall-clock log_time of the logging
    # process says nothing about the scene and would make recordings differ run to run.
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    bp = default_blueprint() if blueprint is None else blueprint

    def _grpc_sinks() -> list[Any]:
        sinks = []
        if spawn:
            try:
                rr.spawn(
                    port=port, connect=False, executable_path=viewer_executable(), recording=rec
                )
            except Exception as err:
                raise ViewerError(
                    f"cannot start the Rerun viewer ({err}); save a recording with --rrd PATH "
                    "and open it with `rerun PATH` instead"
                ) from err
            sinks.append(rr.GrpcSink(viewer_url(port)))
        if url is not None:
            sinks.append(rr.GrpcSink(url))
        return sinks

    if rrd_path is None:
        rec.set_sinks(*_grpc_sinks())
        try:
            _start(rec, bp, recording_name)
            yield rec
        finally:
            _close(rec)
        return

    with atomic_output(rrd_path, overwrite=overwrite) as tmp:
        rec.set_sinks(rr.FileSink(str(tmp)), *_grpc_sinks())
        try:
            _start(rec, bp, recording_name)
            yield rec
        finally:
            _close(rec)


def _start(rec: rr.RecordingStream, blueprint: Any, recording_name: str | None) -> None:
    rec.send_blueprint(blueprint, make_active=True, make_default=True)
    if recording_name:
        rec.send_recording_name(recording_name)


def _close(rec: rr.RecordingStream) -> None:
    rec.flush()
    # Dropping the sinks finishes the file (footer) and closes the gRPC connections.
    rec.disconnect()
