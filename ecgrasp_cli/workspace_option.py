"""The ``--workspace XMIN,YMIN,XMAX,YMAX`` option shared by segment, field and place."""

from __future__ import annotations

from typing import Annotated

import typer

WorkspaceOpt = Annotated[
    str | None,
    typer.Option(
        "--workspace",
        metavar="XMIN,YMIN,XMAX,YMAX",
        help="Workspace rectangle (m): for a log, in the base frame when it has extrinsics, else "
        "in the table frame; for an objects artifact, in its table frame. Default: the board "
        "(the part of the table the objects stand on) shrunk by 1 cm, a polygon.",
    ),
]


def parse_workspace(value: str | None) -> tuple[float, float, float, float] | None:
    """``XMIN,YMIN,XMAX,YMAX`` (metres, table frame) → a 4-tuple; BadParameter otherwise."""
    if value is None:
        return None
    try:
        parts = tuple(float(v) for v in value.split(","))
    except ValueError:
        raise typer.BadParameter(
            f"expected XMIN,YMIN,XMAX,YMAX in metres, got {value!r}", param_hint="'--workspace'"
        ) from None
    if len(parts) != 4 or not (parts[2] > parts[0] and parts[3] > parts[1]):
        raise typer.BadParameter(
            f"expected XMIN,YMIN,XMAX,YMAX in metres with XMAX > XMIN and YMAX > YMIN, "
            f"got {value!r}",
            param_hint="'--workspace'",
        )
    return parts  # type: ignore[return-value]
