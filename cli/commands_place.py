"""``ecgrasp place OBJECTS --target T``: where to put each interference object, then the grasp.

Exit code 0 for ok / no_interference, 3 for infeasible / target_not_found (the plan is still
written and printed).
"""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from cli.output import emit_json, say

EXIT_NOT_PLANNED = 3


class Method(StrEnum):
    ellipse = "ellipse"
    rect_apf = "rect-apf"
    rsc = "rsc"
    circle = "circle"


class PlaceYaw(StrEnum):
    keep = "keep"
    free = "free"


def parse_workspace(value: str | None) -> tuple[float, float, float, float] | None:
    """``XMIN,YMIN,XMAX,YMAX`` (metres, table frame) → a 4-tuple; BadParameter otherwise."""
    if value is None:
        return None
    try:
        parts = tuple(float(v) for v in value.split(","))
    except ValueError:
        raise typer.BadParameter(f"expected XMIN,YMIN,XMAX,YMAX in metres, got {value!r}") from None
    if len(parts) != 4 or not (parts[2] > parts[0] and parts[3] > parts[1]):
        raise typer.BadParameter(
            f"expected XMIN,YMIN,XMAX,YMAX with XMAX > XMIN and YMAX > YMIN, got {value!r}"
        )
    return parts  # type: ignore[return-value]


def check_target(value: str) -> str:
    """A class label, ``id:N`` or ``pixel:U,V``; BadParameter for a malformed id/pixel."""
    v = value.strip()
    if not v:
        raise typer.BadParameter("give a class label (apple), id:N or pixel:U,V")
    if v.startswith("id:"):
        try:
            int(v[3:])
        except ValueError:
            raise typer.BadParameter(f"expected id:N with an integer N, got {value!r}") from None
    if v.startswith("pixel:"):
        parts = v[6:].split(",")
        try:
            if len(parts) != 2:
                raise ValueError
            [float(p) for p in parts]
        except ValueError:
            raise typer.BadParameter(
                f"expected pixel:U,V with two numbers, got {value!r}"
            ) from None
    return v


TargetOpt = Annotated[
    str,
    typer.Option(
        "--target",
        "-t",
        callback=check_target,
        help="The object to grasp: a class label (the highest-scoring one), id:N, or pixel:U,V "
        "(the object under that colour-image pixel).",
    ),
]
DtOpt = Annotated[
    float,
    typer.Option(
        "--dt", min=1e-6, help="Dt (m): objects whose centre is nearer the target are moved."
    ),
]
MuOpt = Annotated[float, typer.Option("--mu", min=1e-9, help="μ, weight of the attractive field.")]
WorkspaceOpt = Annotated[
    str | None,
    typer.Option(
        "--workspace",
        metavar="XMIN,YMIN,XMAX,YMAX",
        help="Workspace in the table frame (m); default: the objects artifact's.",
    ),
]
ResolutionOpt = Annotated[
    float, typer.Option("--resolution", min=1e-4, help="Grid step of the field/search (m).")
]
FrameOpt = Annotated[
    int | None,
    typer.Option("--frame", min=0, help="Log frame index to plan; default: first ok frame."),
]


def params_from_options(**kw) -> object:
    from ecgrasp.field.potential import FieldParams
    from ecgrasp.place.planner import PlannerParams

    mu = kw.pop("mu")
    return PlannerParams(field=FieldParams(mu=mu), **kw)


def place(
    objects: Annotated[Path, typer.Argument(help="Objects artifact from 'ecgrasp fit-ellipses'.")],
    target: TargetOpt,
    output: Annotated[
        Path | None, typer.Option("-o", "--output", help="Plan JSON to write.")
    ] = None,
    method: Annotated[
        Method,
        typer.Option(
            "--method",
            help="ellipse (ours), rect-apf (Zhao et al.), rsc (Stilman et al.), circle.",
        ),
    ] = Method.ellipse,
    dt: DtOpt = 0.15,
    mu: MuOpt = 1.0,
    clearance: Annotated[
        float,
        typer.Option("--clearance", min=0.0, help="Gap kept to every other footprint (m)."),
    ] = 0.01,
    resolution: ResolutionOpt = 0.005,
    place_yaw: Annotated[
        PlaceYaw,
        typer.Option("--place-yaw", help="keep the object's yaw, or let the planner pick it."),
    ] = PlaceYaw.keep,
    gripper_max_width: Annotated[
        float,
        typer.Option("--gripper-max-width", min=1e-6, help="Widest graspable width (m)."),
    ] = 0.085,
    workspace: WorkspaceOpt = None,
    frame: FrameOpt = None,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the rsc sampling.")] = 0,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="Replace the output.")] = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print only the plan JSON.")] = False,
) -> None:
    """Plan where to put each interference object, in order, then the grasp of the target.

    Exit code 0 when the plan is ok or nothing is in the way, 3 when it is infeasible or the
    target is not found (the plan is still written and printed).

    Example: ecgrasp place objects.mcap --target apple -o plan.json --place-yaw free
    """
    from ecgrasp.stages.place import run_place

    ws = parse_workspace(workspace)
    params = params_from_options(
        method=method.value,
        dt_m=dt,
        mu=mu,
        clearance_m=clearance,
        resolution_m=resolution,
        place_yaw=place_yaw.value,
        gripper_max_width_m=gripper_max_width,
    )
    plan = run_place(
        objects,
        output,
        target=target,
        params=params,
        frame_index=frame,
        workspace_table_m=ws,
        overwrite=overwrite,
        rng=seed,
    )
    if json_out:
        emit_json(plan)
    else:
        _say_plan(plan, output)
    if plan["status"] in ("infeasible", "target_not_found"):
        raise typer.Exit(EXIT_NOT_PLANNED)


def _fmt(v: list[float] | None) -> str:
    return "(" + ", ".join(f"{x:+.3f}" for x in v) + ")" if v else "-"


def _say_plan(plan: dict, output: Path | None) -> None:
    say(f"status: {plan['status']}" + (f" ({plan['reason']})" if plan["reason"] else ""))
    labels = {o["id"]: o["label"] for o in plan["objects"]}
    for m in plan["moves"]:
        say(
            f"move {m['step']}: object {m['object_id']} ({labels[m['object_id']]}) "
            f"{_fmt(m['pick']['center_table_m'][:2])} -> {_fmt(m['place']['center_table_m'][:2])} "
            f"m (table), yaw {m['place']['yaw_rad']:+.3f} rad, "
            f"width {m['pick']['grasp_width_m']:.3f} m, clearance {m['clearance_m']:.3f} m"
        )
    g = plan["grasp"]
    if g is not None and plan["status"] in ("ok", "no_interference"):
        say(
            f"grasp: object {g['object_id']} ({labels[g['object_id']]}) at "
            f"{_fmt(g['center_table_m'][:2])} m (table), width {g['grasp_width_m']:.3f} m"
        )
    if output is not None:
        say(f"wrote {output}")


def register(app: typer.Typer) -> None:
    app.command("place")(place)
