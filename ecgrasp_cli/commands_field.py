"""``ecgrasp field OBJECTS --target T -o FIELD``: the elliptical-cone fields of every plan stage."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ecgrasp_cli.commands_place import (
    EXIT_NOT_PLANNED,
    DtOpt,
    FrameOpt,
    Interference,
    InterferenceOpt,
    MuOpt,
    ResolutionOpt,
    TargetOpt,
    params_from_options,
)
from ecgrasp_cli.output import JsonOpt, OverwriteOpt, emit_json, say
from ecgrasp_cli.rerun_options import (
    RerunFlag,
    RerunUrlOption,
    RrdOption,
    check_rerun_options,
    emit_to_rerun,
)
from ecgrasp_cli.workspace_option import WorkspaceOpt, parse_workspace


def field(
    objects: Annotated[Path, typer.Argument(help="Objects artifact from 'ecgrasp fit-ellipses'.")],
    target: TargetOpt,
    output: Annotated[
        Path, typer.Option("-o", "--output", help="Field artifact to write (.mcap or .npz).")
    ],
    interference: InterferenceOpt = Interference.gripper,
    dt: DtOpt = 0.15,
    mu: MuOpt = 1.0,
    clearance: Annotated[
        float,
        typer.Option("--clearance", min=0.0, help="Gap kept to every other footprint (m)."),
    ] = 0.01,
    resolution: ResolutionOpt = 0.005,
    gripper_max_width: Annotated[
        float,
        typer.Option("--gripper-max-width", min=1e-6, help="The gripper's maximum opening (m)."),
    ] = 0.085,
    workspace: WorkspaceOpt = None,
    frame: FrameOpt = None,
    overwrite: OverwriteOpt = False,
    json_out: JsonOpt = False,
    rerun: RerunFlag = False,
    rrd: RrdOption = None,
    rerun_url: RerunUrlOption = None,
) -> None:
    """Compute every object's field and the resultant, stage by stage, on the workspace grid.

    One record per plan stage (the current grasped object attracts, every other object repels);
    exit code 3 when the plan is infeasible or the target is not found (the artifact is still
    written).

    Example: ecgrasp field objects.mcap --target apple -o field.mcap --resolution 0.005
    """
    from ecgrasp.stages.field import run_field

    check_rerun_options(rrd=rrd, rerun_url=rerun_url, overwrite=overwrite, spawn=rerun)
    ws = parse_workspace(workspace)
    params = params_from_options(
        method="ellipse",
        interference=interference.value,
        dt_m=dt,
        mu=mu,
        clearance_m=clearance,
        resolution_m=resolution,
        gripper_max_width_m=gripper_max_width,
    )
    summary = run_field(
        objects,
        output,
        target=target,
        params=params,
        frame_index=frame,
        workspace_table_m=ws,
        overwrite=overwrite,
    )
    if json_out:
        emit_json(summary)
    else:
        say(
            f"status: {summary['status']}"
            + (f" ({summary['reason']})" if summary["reason"] else "")
        )
        g = summary["grid"]
        for s in summary["stages"]:
            m = s["minimum"]
            where = (
                f"minimum {m['value']:.4f} at ({m['center_table_m'][0]:+.3f}, "
                f"{m['center_table_m'][1]:+.3f}) m"
                if m
                else "no valid placement"
            )
            say(f"stage {s['plan_stage']}: object {s['grasped_id']} attracts; {where}")
        say(f"wrote {summary['output']} ({g['nx']}x{g['ny']} cells of {g['resolution_m']} m)")
    emit_to_rerun(
        rerun=rerun, rrd=rrd, rerun_url=rerun_url, overwrite=overwrite, artifacts=[objects, output]
    )
    if summary["status"] in ("infeasible", "target_not_found"):
        raise typer.Exit(EXIT_NOT_PLANNED)


def register(app: typer.Typer) -> None:
    app.command("field")(field)
