"""``ecgrasp simulate``: write a simulated Kinect v2 recording of a cluttered table."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from ecgrasp_cli.output import JsonOpt, OverwriteOpt, emit_json, progress, say


class Resolution(StrEnum):
    sd = "sd"
    qhd = "qhd"


_LAYOUTS = (
    "experiment1",
    "experiment2",
    "experiment3",
    "ring",
    "touching",
    "tall-flat",
    "image-border",
)


def simulate(
    output: Annotated[
        Path | None,
        typer.Option("-o", "--output", help="Output ROS 2 .mcap file.", dir_okay=False),
    ] = None,
    layout: Annotated[
        str | None,
        typer.Option(
            "--layout",
            help=f"Named scene: {', '.join(_LAYOUTS)}.",
            show_default=False,
        ),
    ] = None,
    random_n: Annotated[
        int | None,
        typer.Option(
            "--random", min=1, max=40, help="Random cluttered scene of N objects (target included)."
        ),
    ] = None,
    seed: Annotated[
        int, typer.Option("--seed", min=0, help="Seed of the random layout and of the noise.")
    ] = 0,
    frames: Annotated[
        int, typer.Option("--frames", min=1, max=1000, help="Frames (fresh noise each, 30 Hz).")
    ] = 1,
    resolution: Annotated[
        Resolution,
        typer.Option("--resolution", help="sd: 512x424 depth grid; qhd: 960x540 colour grid."),
    ] = Resolution.sd,
    coco_dataset: Annotated[
        Path | None,
        typer.Option(
            "--coco-dataset",
            help="Instead of a log, write DIR/images/*.png + DIR/annotations.json (COCO) of "
            "--scenes random scenes (needs --random).",
            file_okay=False,
        ),
    ] = None,
    scenes: Annotated[
        int, typer.Option("--scenes", min=1, max=100000, help="Scenes of --coco-dataset.")
    ] = 1,
    overwrite: OverwriteOpt = False,
    json_out: JsonOpt = False,
) -> None:
    """Simulate a Kinect v2 recording (iai_kinect2 topics) of objects on a table, with truth.

    Writes colour (bgr8), depth (16UC1 mm, time-of-flight noise), camera_info and /tf_static
    like a real recording, plus the ground truth on /ecgrasp/ground_truth and per-frame
    instance masks. The same arguments give a byte-identical file.

    Example: ecgrasp simulate --layout experiment3 --frames 3 -o scene.mcap

    Example: ecgrasp simulate --coco-dataset synth/ --random 8 --scenes 500 --seed 1
    """
    if (output is None) == (coco_dataset is None):
        raise typer.BadParameter(
            "give exactly one of -o FILE.mcap or --coco-dataset DIR", param_hint="-o/--coco-dataset"
        )
    if coco_dataset is not None:
        if random_n is None or layout is not None:
            raise typer.BadParameter(
                "--coco-dataset needs --random N (and no --layout)", param_hint="--coco-dataset"
            )
        _coco(coco_dataset, random_n, scenes, seed, resolution.value, overwrite, json_out)
        return
    if (layout is None) == (random_n is None):
        raise typer.BadParameter(
            "give exactly one of --layout NAME or --random N", param_hint="--layout/--random"
        )
    if layout is not None and layout not in _LAYOUTS:
        raise typer.BadParameter(
            f"unknown layout {layout!r}; choose one of {', '.join(_LAYOUTS)}",
            param_hint="--layout",
        )
    from ecgrasp.io.atomic import check_output_path
    from ecgrasp.simulate import named_layout, random_layout
    from ecgrasp.simulate.recorder import record_scene

    check_output_path(output, overwrite=overwrite)  # fail before any rendering
    scene = named_layout(layout) if layout is not None else random_layout(random_n, rng=seed)
    ticks = iter(progress(range(frames), label="frames", total=frames))
    summary = record_scene(
        scene,
        output,
        frames=frames,
        resolution=resolution.value,
        seed=seed,
        overwrite=overwrite,
        on_frame=lambda _k: next(ticks, None),
    )
    if json_out:
        emit_json(summary)
        return
    t = summary["timings_ms"]
    per_frame = t["total"] / frames
    say(
        f"wrote {summary['path']}: {summary['layout']} (seed {summary['seed']}), "
        f"{summary['n_objects']} objects, target {summary['target']} (id {summary['target_id']}), "
        f"{frames} frame(s) {summary['width']}x{summary['height']}, "
        f"{summary['size_bytes'] / 1e6:.2f} MB, {per_frame / 1000:.2f} s/frame"
    )


def _coco(
    out: Path, n: int, scenes: int, seed: int, resolution: str, overwrite: bool, json_out: bool
) -> None:
    from ecgrasp.simulate.coco import export_coco

    ticks = iter(progress(range(scenes), label="scenes", total=scenes))
    summary = export_coco(
        out,
        n_objects=n,
        scenes=scenes,
        seed=seed,
        resolution=resolution,
        overwrite=overwrite,
        on_scene=lambda _k: next(ticks, None),
    )
    if json_out:
        emit_json(summary)
        return
    say(
        f"wrote {summary['path']}: {summary['images']} images, {summary['annotations']} "
        f"annotations, {summary['timings_ms']['total'] / 1000 / scenes:.2f} s/scene"
    )


def register(app: typer.Typer) -> None:
    app.command("simulate")(simulate)
