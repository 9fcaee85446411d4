"""Reusable Rerun options for every stage command, and the one call that sends a result there.

A stage command adds the options to its signature::

    def detect(..., rerun: RerunFlag = False, rrd: RrdOption = None,
               rerun_url: RerunUrlOption = None) -> None:
        check_rerun_options(rrd=rrd, rerun_url=rerun_url, overwrite=overwrite, spawn=rerun)
        summary = run_detect(...)                                                # the work
        emit_to_rerun(rerun=rerun, rrd=rrd, rerun_url=rerun_url, overwrite=overwrite,
                      artifacts=[output_path], log=log_path)

``emit_to_rerun`` does nothing when none of the options is set, and imports rerun only when one
is, so the command's start-up stays fast.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Annotated, Any

import typer

from ecgrasp_cli.output import warn

RerunFlag = Annotated[
    bool,
    typer.Option(
        "--rerun",
        help="Show the result in a Rerun viewer: spawn one, or stream to --rerun-url.",
    ),
]
RrdOption = Annotated[
    Path | None,
    typer.Option(
        "--rrd",
        metavar="PATH",
        dir_okay=False,
        help="Save a Rerun recording of the result to PATH (.rrd; open it with `rerun PATH`).",
    ),
]
RerunUrlOption = Annotated[
    str | None,
    typer.Option(
        "--rerun-url",
        metavar="URL",
        help="Stream to a running Rerun viewer at URL, e.g. rerun+http://127.0.0.1:9876/relay "
        "(implies --rerun, spawns nothing).",
    ),
]


def check_rerun_options(
    *,
    rrd: Path | None = None,
    rerun_url: str | None = None,
    overwrite: bool = False,
    spawn: bool = False,
) -> None:
    """Validate ``--rrd`` / ``--rerun-url`` before a command does its work (raises EcgraspError).

    ``spawn``: a viewer window will be opened (``--rerun`` without ``--rerun-url``), which needs
    a display: refused here, before the work, on a machine without one.
    """
    from ecgrasp.viz.recording import check_display, check_rrd_path, check_viewer_url

    if rrd is not None:
        check_rrd_path(rrd, overwrite=overwrite)
    if rerun_url is not None:
        check_viewer_url(rerun_url)
    if spawn and rerun_url is None:
        check_display()


def emit_to_rerun(
    *,
    rerun: bool = False,
    rrd: Path | None = None,
    rerun_url: str | None = None,
    overwrite: bool = False,
    artifacts: Sequence[Any] = (),
    log: str | os.PathLike | None = None,
    plan: Mapping[str, Any] | str | os.PathLike | None = None,
    log_options: Any | None = None,
) -> dict[str, Any] | None:
    """Send a stage's result (and its inputs) to Rerun, if the user asked for it.

    Parameters
    ----------
    rerun, rrd, rerun_url, overwrite
        The command's option values.
    artifacts : sequence of Artifact or path-like
        Stage artifacts, in memory or as files (e.g. the output just written and its inputs).
    log : path-like, optional
        The source log, for the camera images; default the log the artifacts name.
    plan : mapping or path-like, optional
        An ``ecgrasp.plan/1`` dict or JSON file.
    log_options : ecgrasp.viz.view.LogOptions, optional
        The reader options the command used (topics, extrinsics, intrinsics).

    Returns
    -------
    dict or None
        What was logged (see :func:`ecgrasp.viz.view.record`), ``None`` when nothing was asked.
        Warnings go to stderr; nothing is printed on stdout.
    """
    if not rerun and rrd is None and rerun_url is None:
        return None
    from ecgrasp.viz.view import view_data

    summary = view_data(
        artifacts=artifacts,
        plan=plan,
        log_path=log,
        rrd_path=rrd,
        spawn=rerun and rerun_url is None,
        url=rerun_url,
        overwrite=overwrite,
        log_options=log_options,
    )
    for w in summary.get("warnings", []):
        warn(f"rerun: {w}")
    return summary
