"""``ecgrasp view ARTIFACT...``: load stage artifacts, a plan and their log into one recording."""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Annotated, Any

import typer

from ecgrasp.viz.ports import DEFAULT_VIEWER_PORT, DEFAULT_WEB_PORT
from ecgrasp_cli.output import JsonOpt, emit_json, say, warn
from ecgrasp_cli.reader_options import ColorTopicOpt, DepthTopicOpt, ExtrinsicsOpt, InfoTopicOpt
from ecgrasp_cli.rerun_options import RerunFlag, RerunUrlOption, RrdOption, check_rerun_options


def view(
    inputs: Annotated[
        list[Path] | None,
        typer.Argument(
            metavar="ARTIFACT",
            help="Stage artifacts (.mcap/.npz from detect, segment, fit-ellipses, field) and at "
            "most one plan (.json from place), in any order; or one Rerun recording (.rrd) to "
            "open as it is.",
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
    serve_web: Annotated[
        bool,
        typer.Option(
            "--serve-web",
            help="Serve a web viewer over HTTP instead of opening a window (no display "
            "needed): prints the address to open in a browser, runs until Ctrl-C.",
        ),
    ] = False,
    web_port: Annotated[
        int,
        typer.Option("--web-port", min=1, max=65535, help="HTTP port of --serve-web."),
    ] = DEFAULT_WEB_PORT,
    grpc_port: Annotated[
        int,
        typer.Option("--grpc-port", min=1, max=65535, help="Port of --serve-web's gRPC relay."),
    ] = DEFAULT_VIEWER_PORT,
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

    Without --rrd, a viewer window is spawned (as with --rerun); it needs a display: on a
    machine without one, save with --rrd, stream with --rerun-url, or use --serve-web. Frames of
    all inputs are matched by frame index; the 3-D view is the table frame when a stage found the
    table. A .rrd given alone is opened as it is, after checking that the installed rerun can
    read it.

    Example: ecgrasp view det.mcap objects.mcap plan.json --log scene.mcap --rrd scene.rrd
    """
    from ecgrasp.viz.view import LogOptions, view_files

    paths = list(inputs or [])
    if not paths and log is None:
        raise typer.BadParameter(
            "give at least one artifact or plan, or --log LOG", param_hint="ARTIFACT..."
        )
    recordings = [p for p in paths if p.suffix.lower() == ".rrd"]
    if recordings:
        _open_recording_file(
            paths,
            log=log,
            rrd=rrd,
            rerun_url=rerun_url,
            serve_web=serve_web,
            web_port=web_port,
            grpc_port=grpc_port,
        )
        return
    if serve_web and (rerun or rerun_url):
        raise typer.BadParameter(
            "--serve-web is a viewer of its own: leave out --rerun / --rerun-url",
            param_hint="--serve-web",
        )
    spawn = (rerun or rrd is None) and rerun_url is None and not serve_web
    check_rerun_options(rrd=rrd, rerun_url=rerun_url, overwrite=overwrite, spawn=spawn)
    with contextlib.ExitStack() as stack:
        url = rerun_url
        web = None
        if serve_web:
            from ecgrasp.viz.web_viewer import WebViewer

            web = stack.enter_context(WebViewer(web_port=web_port, grpc_port=grpc_port))
            url = web.grpc_url
        summary = view_files(
            paths,
            log_path=log,
            rrd_path=rrd,
            spawn=spawn,
            url=url,
            overwrite=overwrite,
            find_log=not no_log,
            log_options=LogOptions(
                color_topic=color_topic,
                depth_topic=depth_topic,
                info_topic=info_topic,
                extrinsics_path=None if extrinsics is None else str(extrinsics),
            ),
        )
        _report(summary, json_out=json_out, spawn=spawn, rerun_url=rerun_url, web=web)
        if web is not None:
            _serve_until_stopped(web)


def _report(
    summary: dict[str, Any], *, json_out: bool, spawn: bool, rerun_url: str | None, web: Any
) -> None:
    if json_out:
        emit_json(summary)
    else:
        where = [summary["rrd"]] if summary["rrd"] else []
        if spawn:
            where.append("the spawned viewer")
        if rerun_url:
            where.append(rerun_url)
        if web is not None:
            where.append("the web viewer")
        say(
            f"{' and '.join(where)}: {summary['frames']} frame(s), world = {summary['world_frame']}"
            f" frame; {summary['images']} image(s), {summary['detections']} detection(s), "
            f"{summary['objects']} object(s), {summary['fields']} field(s), "
            f"{summary['moves']} move(s)" + (f"; log {summary['log']}" if summary["log"] else "")
        )
    for w in summary["warnings"]:
        warn(w)


def _serve_until_stopped(web: Any) -> None:
    """Print the web viewer's address (stderr) and block until Ctrl-C or SIGTERM."""
    import signal
    import sys

    sys.stderr.write(f"web viewer: open {web.url} in a browser; Ctrl-C stops it\n")
    sys.stderr.flush()
    previous = signal.signal(signal.SIGTERM, signal.default_int_handler)
    try:
        web.wait()
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, previous)


def _open_recording_file(
    paths: list[Path],
    *,
    log: Path | None,
    rrd: Path | None,
    rerun_url: str | None,
    serve_web: bool,
    web_port: int,
    grpc_port: int,
) -> None:
    """``ecgrasp view scene.rrd``: open one recording as it is, if our rerun can read it."""
    import subprocess

    from ecgrasp.viz.recording import check_display, viewer_executable
    from ecgrasp.viz.rrd_file import check_rrd_version

    if len(paths) != 1 or log is not None or rrd is not None or rerun_url is not None:
        raise typer.BadParameter(
            "a .rrd recording is opened alone: give no other input, --log, --rrd or --rerun-url",
            param_hint="ARTIFACT...",
        )
    path = paths[0]
    if not path.is_file():
        raise typer.BadParameter(f"{path} does not exist", param_hint="ARTIFACT...")
    check_rrd_version(path)
    if serve_web:
        from ecgrasp.viz.web_viewer import WebViewer

        with WebViewer(web_port=web_port, grpc_port=grpc_port, rrd_path=path) as web:
            _serve_until_stopped(web)
        return
    check_display()
    exe = viewer_executable()
    if exe is None:
        from ecgrasp.viz.recording import ViewerError

        raise ViewerError("the `rerun` executable of rerun-sdk is missing; run `make setup`")
    # The viewer runs on its own (as `rerun PATH` would); this command returns at once.
    subprocess.Popen(
        [exe, str(path)],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    say(f"{path}: opened in the Rerun viewer")


def register(app: typer.Typer) -> None:
    app.command("view")(view)
