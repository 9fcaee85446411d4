"""``ecgrasp place OBJECTS --target T``: where to put each interference object, then the grasp.

Exit code 0 for ok / no_interference, 3 for infeasible / target_not_found (the plan is still
written and printed).
"""

from __future__ import annotations

import sys
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from ecgrasp_cli.config_option import ConfigOpt, read_config_option
from ecgrasp_cli.output import OverwriteOpt, emit_json, one_line, say, warn
from ecgrasp_cli.reader_options import ColorTopicOpt, DepthTopicOpt, ExtrinsicsOpt, InfoTopicOpt
from ecgrasp_cli.rerun_options import (
    RerunFlag,
    RerunUrlOption,
    RrdOption,
    check_rerun_options,
    emit_to_rerun,
)
from ecgrasp_cli.workspace_option import WorkspaceOpt, parse_workspace

EXIT_NOT_PLANNED = 3


class Method(StrEnum):
    ellipse = "ellipse"
    rect_apf = "rect-apf"
    rsc = "rsc"
    circle = "circle"


class PlaceYaw(StrEnum):
    keep = "keep"
    free = "free"


class Interference(StrEnum):
    gripper = "gripper"
    dt = "dt"


INTERFERENCE_HELP = (
    "gripper (default): move only the objects in the way of the gripper's fingers on their way "
    "down to a grasp, in the shortest order of clear picks; dt: the paper's rule, every object "
    "whose centre is within --dt of the target's."
)


class Executor(StrEnum):
    process = "process"
    ray = "ray"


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
        help="The object to grasp: a class label, any case (the highest-scoring object with it), "
        "id:N, or pixel:U,V (the object under that colour-image pixel).",
    ),
]
DtOpt = Annotated[
    float,
    typer.Option(
        "--dt",
        min=1e-6,
        help="Dt (m), with --interference dt: objects whose centre is nearer the target are moved.",
    ),
]
InterferenceOpt = Annotated[Interference, typer.Option("--interference", help=INTERFERENCE_HELP)]
MuOpt = Annotated[float, typer.Option("--mu", min=1e-9, help="μ, weight of the attractive field.")]
ResolutionOpt = Annotated[
    float, typer.Option("--resolution", min=1e-4, help="Grid step of the field/search (m).")
]
FrameOpt = Annotated[
    int | None,
    typer.Option("--frame", min=0, help="Log frame index to plan; default: first ok frame."),
]


def params_from_options(**kw) -> object:
    from ecgrasp.field.potential import FieldParams
    from ecgrasp.place.gripper import GripperParams
    from ecgrasp.place.planner import PlannerParams

    mu = kw.pop("mu")
    opening = kw.pop("gripper_max_width_m")
    return PlannerParams(
        field=FieldParams(mu=mu), gripper=GripperParams(max_opening_m=opening), **kw
    )


InputsArg = Annotated[
    list[Path],
    typer.Argument(
        help="Recorded logs (.mcap, rosbag2 directory, .bag), directories of logs, or an objects "
        "artifact from 'ecgrasp fit-ellipses' (or a segment artifact).",
        show_default=False,
        metavar="INPUT",
    ),
]


def place(
    inputs: InputsArg,
    target: Annotated[
        str | None,
        typer.Option(
            "--target",
            "-t",
            callback=lambda v: None if v is None else check_target(v),
            help="The object to grasp: a class label, any case (the highest-scoring object with "
            "it), id:N, or pixel:U,V. Default: the configuration's pipeline.target, else the "
            "log's metadata.",
        ),
    ] = None,
    output: Annotated[
        Path | None,
        typer.Option(
            "-o",
            "--output",
            help="Plan JSON to write (default: <log>.plan.json next to the log); a directory "
            "when several logs are given.",
        ),
    ] = None,
    config: ConfigOpt = None,
    method: Annotated[
        Method | None,
        typer.Option(
            "--method",
            help="ellipse (ours, default), rect-apf (Zhao et al.), rsc (Stilman et al.), circle.",
        ),
    ] = None,
    interference: Annotated[
        Interference | None, typer.Option("--interference", help=INTERFERENCE_HELP)
    ] = None,
    dt: Annotated[
        float | None,
        typer.Option(
            "--dt",
            min=1e-6,
            help="Dt (m), with --interference dt: objects nearer the target are moved [0.15].",
        ),
    ] = None,
    mu: Annotated[
        float | None, typer.Option("--mu", min=1e-9, help="μ, weight of the attractive field [1].")
    ] = None,
    clearance: Annotated[
        float | None,
        typer.Option("--clearance", min=0.0, help="Gap kept to every other footprint (m) [0.01]."),
    ] = None,
    resolution: Annotated[
        float | None,
        typer.Option("--resolution", min=1e-4, help="Grid step of the search (m) [0.005]."),
    ] = None,
    place_yaw: Annotated[
        PlaceYaw | None,
        typer.Option(
            "--place-yaw", help="keep the object's yaw (default), or let the planner pick it."
        ),
    ] = None,
    gripper_max_width: Annotated[
        float | None,
        typer.Option(
            "--gripper-max-width",
            min=1e-6,
            help="The gripper's maximum opening (m), gripper.max_opening_m [0.085].",
        ),
    ] = None,
    workspace: WorkspaceOpt = None,
    frame: Annotated[
        int | None,
        typer.Option(
            "--frame", min=0, help="Plan on this frame alone (default: fuse the first --fuse)."
        ),
    ] = None,
    fuse: Annotated[
        int | None,
        typer.Option(
            "--fuse",
            min=1,
            help="Fuse the first K valid frames of the first frame's scene (median depth) [5]. "
            "A log with fewer fuses those it has, with a warning when K was asked for (not for "
            "the default); a scene change stops the fusion, with a warning.",
        ),
    ] = None,
    no_detect: Annotated[
        bool,
        typer.Option(
            "--no-detect", help="Skip the SSD detector: every object is a clustered 'unknown'."
        ),
    ] = False,
    save_stages: Annotated[
        Path | None,
        typer.Option(
            "--save-stages",
            file_okay=False,
            help="Also write every stage's artifact (detections, segment, objects, field) here, "
            "with the plan, all or nothing; the stages alone when no plan can be made.",
        ),
    ] = None,
    jobs: Annotated[int, typer.Option("--jobs", "-j", min=1, help="Worker processes (batch).")] = 1,
    executor: Annotated[
        Executor, typer.Option("--executor", help="process (default) or ray (batch).")
    ] = Executor.process,
    address: Annotated[
        str | None,
        typer.Option("--address", help="Ray cluster to join (--executor ray); default local."),
    ] = None,
    seed: Annotated[
        int | None, typer.Option("--seed", help="Seed of RANSAC and the rsc sampling [0].")
    ] = None,
    overwrite: OverwriteOpt = False,
    json_out: Annotated[
        bool,
        typer.Option("--json", help="Print only the plan JSON (a batch: one JSON line per log)."),
    ] = False,
    rerun: RerunFlag = False,
    rrd: RrdOption = None,
    rerun_url: RerunUrlOption = None,
    color_topic: ColorTopicOpt = None,
    depth_topic: DepthTopicOpt = None,
    info_topic: InfoTopicOpt = None,
    extrinsics: ExtrinsicsOpt = None,
) -> None:
    """Plan where to put each interference object, in order, then the grasp of the target.

    From a recorded log it runs detect → segment → fit-ellipses → field → place in one
    process; from an objects artifact it plans directly. Several logs (or a directory of
    logs) make a batch: one plan per log, a bad log is reported and skipped.

    Exit code 0 when the plan is ok or nothing is in the way, 3 when it is infeasible or the
    target is not found (the plan is still written and printed), 1 for bad input (in a batch:
    when any log failed).

    Example: ecgrasp place sample_data/experiment3.mcap --target apple

    Example: ecgrasp place logs/ -o plans/ --target apple --jobs 2 --json
    """
    from ecgrasp.batch import scan_inputs

    check_rerun_options(rrd=rrd, rerun_url=rerun_url, overwrite=overwrite, spawn=rerun)
    ws = parse_workspace(workspace)
    overrides = {
        "place": {
            "method": None if method is None else method.value,
            "interference": None if interference is None else interference.value,
            "dt_m": dt,
            "clearance_m": clearance,
            "resolution_m": resolution,
            "place_yaw": None if place_yaw is None else place_yaw.value,
        },
        "gripper": {"max_opening_m": gripper_max_width},
        "field": {"mu": mu},
        "pipeline": {"fuse": fuse, "seed": seed},
        "segment": {"workspace_m": ws},
        "reader": {
            "color_topic": color_topic,
            "depth_topic": depth_topic,
            "info_topic": info_topic,
            "extrinsics": None if extrinsics is None else str(extrinsics),
        },
    }
    found = scan_inputs(inputs)
    logs = found.logs
    for path, why in found.skipped:
        warn(f"skipped {path}: {why}, not a log ecgrasp can read")
    if len(logs) > 1 or (len(inputs) == 1 and _is_log_directory(inputs[0])):
        _batch(
            logs,
            skipped=len(found.skipped),
            output=output,
            config=config,
            overrides=overrides,
            target=target,
            frame=frame,
            detect=not no_detect,
            overwrite=overwrite,
            jobs=jobs,
            executor=executor.value,
            address=address,
            json_out=json_out,
        )
        return
    from ecgrasp.stages.pipeline import TargetMissingError, TargetPixelError

    try:
        plan, artifacts, written = _place_one(
            logs[0],
            output=output,
            config=config,
            overrides=overrides,
            target=target,
            frame=frame,
            detect=not no_detect,
            save_stages=save_stages,
            workspace_table_m=ws,
            overwrite=overwrite,
            field_artifact=bool(rerun or rrd or rerun_url),
        )
    except (TargetMissingError, TargetPixelError) as err:
        raise typer.BadParameter(one_line(str(err)), param_hint="'--target'") from None
    warnings = plan.get("pipeline", {}).get("warnings", [])
    snap = plan.get("target_snap")
    if snap and snap.get("warning") not in warnings:  # planned from an artifact
        warnings = [*warnings, snap["warning"]]
    for w in warnings:
        warn(w)
    if json_out:
        emit_json(plan)
    else:
        _say_plan(plan, written)
    emit_to_rerun(
        rerun=rerun,
        rrd=rrd,
        rerun_url=rerun_url,
        overwrite=overwrite,
        artifacts=artifacts,
        plan=plan,
        log=None if _artifact_stage(logs[0]) else logs[0],
    )
    if plan["status"] in ("infeasible", "target_not_found"):
        raise typer.Exit(EXIT_NOT_PLANNED)


def _artifact_stage(path: Path) -> str | None:
    from ecgrasp.io.artifact import artifact_stage

    return artifact_stage(path)


def _is_log_directory(p: Path) -> bool:
    return p.is_dir() and not (p / "metadata.yaml").is_file()


def _default_plan_path(log: Path) -> Path:
    from ecgrasp.batch import PLAN_SUFFIX

    stem = log.name if log.is_dir() else log.stem
    return log.parent / f"{stem}{PLAN_SUFFIX}"


def _config(config: Path | None, overrides: dict) -> object:
    return _config_from(read_config_option(config), overrides)


def _config_from(source: tuple[bytes, str] | None, overrides: dict) -> object:
    from ecgrasp.config import load_config

    cfg = load_config() if source is None else load_config(text=source[0], name=source[1])
    for section, values in overrides.items():
        cfg = cfg.with_overrides(section, **values)
    return cfg


def _place_one(
    path: Path,
    *,
    output: Path | None,
    config: Path | None,
    overrides: dict,
    target: str | None,
    frame: int | None,
    detect: bool,
    save_stages: Path | None,
    workspace_table_m,
    overwrite: bool,
    field_artifact: bool = False,
) -> tuple[dict, list, Path | None]:
    """Plan one input (log or artifact): the plan, the artifacts made on the way, the file."""
    from ecgrasp.config import build_records
    from ecgrasp.io.atomic import check_output_path
    from ecgrasp.place.plan import validate_plan
    from ecgrasp.stages.place import write_plan

    cfg = _config(config, overrides)
    stage = _artifact_stage(path)
    # a log's plan goes next to the log by default; an artifact's only where -o says
    out = output if output is not None or stage is not None else _default_plan_path(path)
    if out is not None:
        check_output_path(out, overwrite=overwrite)
    if stage is None:
        from ecgrasp.stages.pipeline import run_pipeline

        result = run_pipeline(
            path,
            config=cfg,
            target=target,
            frame=frame,
            detect=detect,
            save_stages=save_stages,
            overwrite=overwrite,
            field_artifact=field_artifact,
            plan_output=out,  # with the stage files, all or nothing
        )
        plan, artifacts = result.plan, list(result.artifacts.values())
    else:
        if save_stages is not None:
            raise typer.BadParameter(
                "--save-stages works when planning from a log, not from an artifact"
            )
        plan, artifacts = _place_from_artifact(
            path,
            stage,
            cfg=build_records(cfg),
            target=target or cfg.get("pipeline", "target"),
            frame=frame,
            workspace_table_m=workspace_table_m,
        )
        from ecgrasp.provenance_digest import MADE_FROM_KEY, made_from

        plan[MADE_FROM_KEY] = made_from(path, config=cfg, target=target, frame=frame, detect=None)
    # (a log's plan run_pipeline wrote, with its stage files)
    if stage is not None and out is not None:
        write_plan(out, plan, overwrite=overwrite)
    elif stage is not None:
        validate_plan(plan)
    return plan, artifacts, out


def _place_from_artifact(
    path: Path, stage: str, *, cfg: dict, target: str | None, frame: int | None, workspace_table_m
) -> tuple[dict, list]:
    from ecgrasp.errors import ArtifactError
    from ecgrasp.io.artifact import Artifact, read_artifact
    from ecgrasp.stages.fit import fit_frame
    from ecgrasp.stages.place import plan_record, select_frame

    if stage not in ("fit-ellipses", "segment"):
        raise ArtifactError(
            f"{path} is a '{stage}' artifact; place takes a log, an objects artifact "
            "(fit-ellipses) or a segment artifact"
        )
    art = read_artifact(path, expect_stage=stage)
    fr = select_frame(art, path, frame)
    _check_target_pixel(target, fr.arrays.get("labels"))
    artifacts = [art]
    if stage == "segment":
        fr = fit_frame(fr, rect=cfg["fit"].rect)
        artifacts.append(Artifact(stage="fit-ellipses", provenance=art.provenance, frames=[fr]))
    if not target:
        from ecgrasp.stages.pipeline import resolve_target

        # an artifact saved by `place LOG --save-stages` keeps the log's scene record
        target, _ = resolve_target(
            fr,
            cli_target=None,
            config_target=None,
            metadata=art.provenance.get("log_metadata") or {},
        )
    result = plan_record(
        fr,
        path=path,
        default_log=str(art.provenance.get("input", {}).get("path", path)),
        target=target,
        params=cfg["place"],
        workspace_table_m=workspace_table_m,
        rng=cfg["pipeline"].seed,
    )
    plan = result.plan
    plan["input"] = {"path": str(path), "size_bytes": path.stat().st_size}
    return plan, artifacts


def _check_target_pixel(target: str | None, labels) -> None:
    """A ``pixel:U,V`` outside the artifact's label image: TargetPixelError (a usage error),
    before any planning."""
    from ecgrasp.place.planner import PixelOutsideImageError, check_pixel_target
    from ecgrasp.stages.pipeline import TargetPixelError

    if not target or labels is None:
        return
    h, w = labels.shape[:2]
    try:
        check_pixel_target(target, w, h)
    except PixelOutsideImageError as err:
        raise TargetPixelError(str(err)) from None


def _batch(
    logs: list[Path],
    *,
    output: Path | None,
    config: Path | None,
    overrides: dict,
    target: str | None,
    frame: int | None,
    detect: bool,
    overwrite: bool,
    jobs: int,
    executor: str,
    address: str | None,
    json_out: bool,
    skipped: int = 0,
) -> None:
    import json

    from ecgrasp.batch import BatchJob, JobSettings, make_jobs, run_batch, workers_within_budget
    from ecgrasp.errors import ConfigError

    # read once here (stdin and pipes cannot be read again), carried to every worker as text
    source = read_config_option(config)
    cfg = _config_from(source, overrides)  # a bad configuration fails once, before any job
    if executor != "ray":  # (a cluster's nodes keep their own books)
        jobs, fewer = workers_within_budget(
            min(jobs, len(logs)),
            max_image_pixels=cfg.get("reader", "max_image_pixels"),
            budget_gb=cfg.get("pipeline", "memory_budget_gb"),
        )
        if fewer:
            warn(fewer)
    if output is not None:
        if output.exists() and not output.is_dir():
            raise ConfigError(f"-o {output}: with several logs, -o must be a directory")
        output.mkdir(parents=True, exist_ok=True)
        batch_jobs = make_jobs(logs, output)
    else:
        batch_jobs = [BatchJob(str(p), str(_default_plan_path(p))) for p in logs]
    settings = JobSettings(
        config_path=None if source is None else source[1],
        config_text=None if source is None else source[0].decode("utf-8"),
        overrides={s: {k: v for k, v in d.items() if v is not None} for s, d in overrides.items()},
        target=target,
        frame=frame,
        detect=detect,
        overwrite=overwrite,
    )
    bar = ProgressBar(len(batch_jobs))

    def on_result(rec: dict) -> None:
        bar.update(rec)
        if json_out:
            sys.stdout.write(json.dumps(rec) + "\n")
            sys.stdout.flush()
        elif rec["status"] == "error":
            sys.stderr.write(f"error: {rec['input']}: {rec['reason']}\n")

    try:
        records = run_batch(
            batch_jobs,
            settings,
            workers=jobs,
            executor=executor,
            address=address,
            on_result=on_result,
        )
    except KeyboardInterrupt:
        bar.close()
        sys.stderr.write("interrupted: the plans written so far are complete; re-run to finish\n")
        raise typer.Exit(130) from None
    bar.close()
    counts: dict[str, int] = {}
    for r in records:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    summary = ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))
    also = f" ({skipped} entries skipped, listed above)" if skipped else ""
    sys.stderr.write(f"{len(records)} logs: {summary}{also}\n")
    if counts.get("error"):
        raise typer.Exit(1)
    if counts.get("infeasible") or counts.get("target_not_found"):
        raise typer.Exit(EXIT_NOT_PLANNED)


class ProgressBar:
    """``[#####.....] 5/10 ok 4 error 1 ETA 12 s`` on stderr, only when stderr is a terminal."""

    def __init__(self, total: int) -> None:
        import sys
        import time

        self.total = total
        self.done = 0
        self.failed = 0
        self.t0 = time.monotonic()
        self.tty = sys.stderr.isatty()

    def update(self, rec: dict) -> None:
        import sys
        import time

        self.done += 1
        self.failed += rec["status"] == "error"
        if not self.tty:
            return
        elapsed = time.monotonic() - self.t0
        eta = elapsed / self.done * (self.total - self.done)
        width = 24
        fill = int(width * self.done / max(self.total, 1))
        sys.stderr.write(
            f"\r[{'#' * fill}{'.' * (width - fill)}] {self.done}/{self.total} "
            f"failed {self.failed} ETA {eta:4.0f} s"
        )
        sys.stderr.flush()

    def close(self) -> None:
        import sys

        if self.tty and self.done:
            sys.stderr.write("\n")


def _fmt(v: list[float] | None) -> str:
    return "(" + ", ".join(f"{x:+.3f}" for x in v) + ")" if v else "-"


def _in_the_way_heading(plan: dict) -> str:
    """'in the way: ' with the interference mode's meaning of it."""
    rec = plan.get("interference", {})
    if rec.get("mode") == "gripper":
        return "in the way (of the gripper's fingers): "
    if rec.get("mode") == "dt":
        return f"in the way (within Dt = {rec['dt_m']:.3f} m): "
    return "in the way: "


def _say_plan(plan: dict, output: Path | None) -> None:
    say(f"status: {plan['status']}" + (f" ({plan['reason']})" if plan["reason"] else ""))
    labels = {o["id"]: o["label"] for o in plan["objects"]}
    tid = plan.get("target_id")
    if tid is not None:
        src = plan.get("pipeline", {}).get("target_source")
        say(f"target: object {tid} ({labels.get(tid, '?')})" + (f", from {src}" if src else ""))
        in_way = sorted(
            (o for o in plan["objects"] if o["interference"]),
            key=lambda o: o["distance_to_target_m"],
        )
        say(
            _in_the_way_heading(plan)
            + (
                ", ".join(
                    f"object {o['id']} ({o['label']}) at {o['distance_to_target_m']:.3f} m"
                    for o in in_way
                )
                or "nothing"
            )
        )
        left = plan.get("interference", {}).get("left_within_dt") or []
        if left:
            say(
                "left within Dt: "
                + "; ".join(
                    f"object {e['object_id']} ({labels.get(e['object_id'], '?')}), {e['why']}"
                    for e in left
                )
            )
    for m in plan["moves"]:
        grasp = m["pick"].get("grasp")
        width = grasp["width_m"] if grasp else m["pick"]["grasp_width_m"]
        say(
            f"move {m['step']}: object {m['object_id']} ({labels[m['object_id']]}) "
            f"{_fmt(m['pick']['center_table_m'][:2])} -> {_fmt(m['place']['center_table_m'][:2])} "
            f"m (table), yaw {m['place']['yaw_rad']:+.3f} rad, "
            f"width {width:.3f} m, clearance {m['clearance_m']:.3f} m"
            + (f": {m['in_the_way']['reason']}" if m.get("in_the_way") else "")
        )
    g = plan["grasp"]
    if g is not None and plan["status"] in ("ok", "no_interference"):
        jaws = g.get("gripper")
        say(
            f"grasp: object {g['object_id']} ({labels[g['object_id']]}) at "
            f"{_fmt(g['center_table_m'][:2])} m (table), "
            + (
                f"jaws at yaw {jaws['yaw_rad']:+.3f} rad, width {jaws['width_m']:.3f} m, "
                f"open {jaws['opening_m']:.3f} m"
                if jaws
                else f"width {g['grasp_width_m']:.3f} m"
            )
        )
    if output is not None:
        say(f"wrote {output}")


def register(app: typer.Typer) -> None:
    app.command("place")(place)
