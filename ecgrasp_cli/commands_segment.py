"""``ecgrasp segment LOG``: table plane, table frame and one point cloud per object."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ecgrasp_cli.output import JsonOpt, OverwriteOpt, emit_json, say, warn
from ecgrasp_cli.reader_options import ColorTopicOpt, DepthTopicOpt, ExtrinsicsOpt, InfoTopicOpt
from ecgrasp_cli.rerun_options import (
    RerunFlag,
    RerunUrlOption,
    RrdOption,
    check_rerun_options,
    emit_to_rerun,
)
from ecgrasp_cli.workspace_option import parse_workspace


def segment(
    log: Annotated[
        Path,
        typer.Argument(help="ROS 2 .mcap file, rosbag2 directory or ROS 1 .bag."),
    ],
    output: Annotated[
        Path, typer.Option("-o", "--output", help="Segment artifact to write (.mcap or .npz).")
    ],
    detections: Annotated[
        Path | None,
        typer.Option("--detections", help="Detections artifact from 'ecgrasp detect'."),
    ] = None,
    frames: Annotated[
        str | None, typer.Option("--frames", help="0-based frames, e.g. 0,2,5-7 (default all).")
    ] = None,
    seed: Annotated[int, typer.Option("--seed", help="RANSAC seed.")] = 0,
    height_min: Annotated[
        float, typer.Option("--height-min", min=0.0, help="Lowest point kept above the table, m.")
    ] = 0.005,
    height_max: Annotated[
        float, typer.Option("--height-max", min=0.0, help="Highest point kept above the table, m.")
    ] = 0.40,
    workspace: Annotated[
        str | None,
        typer.Option(
            "--workspace",
            help="XMIN,YMIN,XMAX,YMAX in metres: base frame with extrinsics, else table "
            "frame (default: the board, the table the objects stand on, less 1 cm: a polygon).",
        ),
    ] = None,
    cluster_tolerance: Annotated[
        float,
        typer.Option(
            "--cluster-tolerance", min=0.0005, help="Largest 3-D gap inside one object, m."
        ),
    ] = 0.008,
    min_cluster_points: Annotated[
        int, typer.Option("--min-cluster-points", min=1, help="Smallest object, in points.")
    ] = 40,
    max_cluster_points: Annotated[
        int | None,
        typer.Option("--max-cluster-points", min=1, help="Largest object, in points."),
    ] = None,
    overwrite: OverwriteOpt = False,
    json_out: JsonOpt = False,
    rerun: RerunFlag = False,
    rrd: RrdOption = None,
    rerun_url: RerunUrlOption = None,
    color_topic: ColorTopicOpt = None,
    depth_topic: DepthTopicOpt = None,
    info_topic: InfoTopicOpt = None,
    extrinsics: ExtrinsicsOpt = None,
) -> None:
    """Find the table and every object standing on it, frame by frame.

    RANSAC table plane, pass-through filter, detected objects from their boxes, untrained
    objects by Euclidean clustering. With the log's colour image it also splits touching and
    stacked objects, finds markers lying flat, black objects and small objects seen past a
    nearer one, and drops smears of mixed pixels (docs/perception.md). A frame without a
    table is recorded as failed.

    Example: ecgrasp segment scene.mcap --detections det.mcap -o seg.mcap --frames 0-2
    """
    from ecgrasp.segment.params import SegmentParams
    from ecgrasp.stages.segment import parse_frame_spec, run_segment

    if height_max <= height_min:
        raise typer.BadParameter(
            f"must be above --height-min ({height_min}), got {height_max}",
            param_hint="--height-max",
        )
    if max_cluster_points is not None and max_cluster_points < min_cluster_points:
        raise typer.BadParameter(
            f"must be at least --min-cluster-points ({min_cluster_points})",
            param_hint="--max-cluster-points",
        )
    check_rerun_options(rrd=rrd, rerun_url=rerun_url, overwrite=overwrite, spawn=rerun)
    params = SegmentParams(
        height_min_m=height_min,
        height_max_m=height_max,
        workspace_m=parse_workspace(workspace),
        cluster_tolerance_m=cluster_tolerance,
        min_cluster_points=min_cluster_points,
        max_cluster_points=max_cluster_points,
    )
    summary = run_segment(
        log,
        output,
        detections_path=detections,
        frames=parse_frame_spec(frames),
        params=params,
        seed=seed,
        overwrite=overwrite,
        color_topic=color_topic,
        depth_topic=depth_topic,
        info_topic=info_topic,
        extrinsics_path=extrinsics,
    )
    if json_out:
        emit_json(summary)
    else:
        for f in summary["per_frame"]:
            if f["status"] == "ok":
                dropped = f.get("detections_dropped")
                also = "" if not dropped else f", {dropped} detection(s) dropped"
                say(
                    f"frame {f['index']}: {f['objects']} objects ({f['detected']} named by "
                    f"detections, {f['clustered']} clustered{also})  "
                    f"{f['timings_ms']['total']:.1f} ms"
                )
            else:
                say(f"frame {f['index']}: failed: {f['reason']}")
        say(f"wrote {summary['output']} ({summary['frames']} frames, {summary['failed']} failed)")
        for w in summary["warnings"]:
            warn(w)
    artifacts = [output] if detections is None else [detections, output]
    emit_to_rerun(
        rerun=rerun, rrd=rrd, rerun_url=rerun_url, overwrite=overwrite, artifacts=artifacts, log=log
    )


def register(app: typer.Typer) -> None:
    app.command("segment")(segment)
