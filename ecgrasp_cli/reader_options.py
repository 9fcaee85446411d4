"""The log-reader options every command that opens a log shares (topics, extrinsics, ...)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

ColorTopicOpt = Annotated[
    str | None, typer.Option("--color-topic", help="Colour image topic (default: auto-detect).")
]
DepthTopicOpt = Annotated[
    str | None,
    typer.Option("--depth-topic", help="Registered depth image topic (default: auto-detect)."),
]
InfoTopicOpt = Annotated[
    str | None, typer.Option("--info-topic", help="CameraInfo topic of the depth.")
]
ExtrinsicsOpt = Annotated[
    Path | None,
    typer.Option("--extrinsics", help="YAML/JSON file with a 4x4 T_base_from_camera (metres)."),
]
