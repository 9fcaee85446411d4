"""``ecgrasp view ARTIFACT...``: load stage artifacts, a plan and their log into one recording."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from cli.output import JsonOpt, emit_json, say, warn
from cli.reader_options import ColorTopicOpt, DepthTopicOpt, ExtrinsicsOpt, InfoTopicOpt
from cli.rerun_options import RerunFlag, RerunUrlOption, RrdOption, check_rerun_options


def view(
    inputs: Annotated[
        list[Path] | None,
        typer.Argument(
            metavar="ARTIFACT",
            help="Stage artifacts (.mcap/.npz from detect, segment, fit-ellipses, field) and at "
            "most one plan (.json from place), in any order.",
            show_default=False,
        ),
    ] = None,
    log: Annotated[
        Path | None,
        typer.Option(
            "--log",
            help="The source log, for the camera images and depth (default: the log the "
            "artifacts were made from, if it is still there).",
        ),
    ] = None,
    rrd: RrdOption = None,
    rerun: RerunFlag = False,
    rerun_url: RerunUrlOption = None,
    no_log: Annotated[
        bool, typer.Option("--no-log", help="Do not look for the source log.")
    ] = False,
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="Replace an existing --rrd file.")
    ] = False,
    json_out: JsonOpt = False,
    color_topic: ColorTopicOpt = None,
    depth_topic: DepthTopicOpt = None,
    info_topic: InfoTopicOpt = None,
    extrinsics: ExtrinsicsOpt = None,
) -> None:
    """Show artifacts, a plan and their log in Rerun, or save them as one .rrd recording.

    Without --rrd, a viewer is spawned (as with --rerun). Frames of all inputs are matched by
    frame index; the 3-D view is the table frame when a stage found the table.

    Example: ecgrasp view det.mcap objects.mcap plan.json --log scene.mcap --rrd scene.rrd
    """
    from ecgrasp.viz.view import LogOptions, view_files

    paths = list(inputs or [])
    if not paths and log is None:
        raise typer.BadParameter(
            "give at least one artifact or plan, or --log LOG", param_hint="ARTIFACT..."
        )
    check_rerun_options(rrd=rrd, rerun_url=rerun_url, overwrite=overwrite)
    spawn = (rerun or rrd is None) and rerun_url is None
    summary = view_files(
        paths,
        log_path=log,
        rrd_path=rrd,
        spawn=spawn,
        url=rerun_url,
        overwrite=overwrite,
        find_log=not no_log,
        log_options=LogOptions(
            color_topic=color_topic,
            depth_topic=depth_topic,
            info_topic=info_topic,
            extrinsics_path=None if extrinsics is None else str(extrinsics),
        ),
    )
    if json_out:
        emit_json(summary)
    else:
        where = [summary["rrd"]] if summary["rrd"] else []
        if spawn:
            where.append("the spawned viewer")
        if rerun_url:
            where.append(rerun_url)
        say(
            f"{' and '.join(where)}: {summary['frames']} frame(s), world = {summary['world_frame']}"
            f" frame; {summary['images']} image(s), {summary['detections']} detection(s), "
            f"{summary['objects']} object(s), {summary['fields']} field(s), "
            f"{summary['moves']} move(s)" + (f"; log {summary['log']}" if summary["log"] else "")
        )
    for w in summary["warnings"]:
        warn(w)


def register(app: typer.Typer) -> None:
    app.command("view")(view)
