"""``ecgrasp fit-ellipses SEG``: footprint rectangle, ellipse and height of every object."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from ecgrasp_cli.output import JsonOpt, OverwriteOpt, emit_json, say
from ecgrasp_cli.rerun_options import (
    RerunFlag,
    RerunUrlOption,
    RrdOption,
    check_rerun_options,
    emit_to_rerun,
)


class Rect(StrEnum):
    pca = "pca"
    min_area = "min-area"


def fit_ellipses(
    segment: Annotated[Path, typer.Argument(help="Segment artifact from 'ecgrasp segment'.")],
    output: Annotated[
        Path, typer.Option("-o", "--output", help="Objects artifact to write (.mcap or .npz).")
    ],
    rect: Annotated[
        Rect,
        typer.Option(
            "--rect",
            help="Footprint rectangle: along the PCA major axis (the paper's) or the "
            "minimum-area rectangle of the projected hull.",
        ),
    ] = Rect.pca,
    overwrite: OverwriteOpt = False,
    json_out: JsonOpt = False,
    rerun: RerunFlag = False,
    rrd: RrdOption = None,
    rerun_url: RerunUrlOption = None,
) -> None:
    """Fit each object's envelope rectangle Rs, circumscribed ellipse El and height.

    Example: ecgrasp fit-ellipses seg.mcap -o objects.mcap --rect min-area
    """
    from ecgrasp.stages.fit import run_fit

    check_rerun_options(rrd=rrd, rerun_url=rerun_url, overwrite=overwrite, spawn=rerun)
    summary = run_fit(segment, output, rect=rect.value, overwrite=overwrite)
    if json_out:
        emit_json(summary)
    else:
        for f in summary["per_frame"]:
            if f["status"] == "ok":
                say(f"frame {f['index']}: {f['objects']} objects  {f['timings_ms']['fit']:.1f} ms")
            else:
                say(f"frame {f['index']}: failed: {f['reason']}")
        say(f"wrote {summary['output']} ({summary['frames']} frames, {summary['failed']} failed)")
    emit_to_rerun(
        rerun=rerun, rrd=rrd, rerun_url=rerun_url, overwrite=overwrite, artifacts=[segment, output]
    )


def register(app: typer.Typer) -> None:
    app.command("fit-ellipses")(fit_ellipses)
