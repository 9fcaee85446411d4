"""The whole pipeline in one process: log → detect → segment → fit-ellipses → place → plan.

``ecgrasp place LOG`` calls :func:`run_pipeline`. Every stage builds the same records as its
own command (``detect_frame``, ``segment_log_frame``, ``fit_frame``, ``plan_record``), so the
plan is identical whether the stages run here in one go or one at a time from artifacts
(``--save-stages DIR`` writes them; ``ecgrasp place DIR/objects.mcap`` starts from there).

Frames: a log of a static scene has many noisy frames. ``frame`` picks one; otherwise the first
``fuse`` frames with valid depth are fused (per-pixel median, :mod:`ecgrasp.fusion`) before
segmentation; detection runs on the colour image of the first of them. Only frames of the first
one's scene are fused (:func:`ecgrasp.fusion.same_scene`): at the first valid frame that shows
another scene the fusion stops and ``pipeline.warnings`` says so (:func:`scene_warning`). A log
with fewer valid frames fuses those it has; when the number was asked for (``--fuse K``, a
configuration file), the plan's ``pipeline.warnings`` says so (:func:`fuse_warning`).

Target: the ``target`` argument (command line), else the configuration's ``pipeline.target``,
else the log's own metadata (record ``ecgrasp.scene``: ``target`` label and, optionally,
``target_center_base_m``, which the simulator writes); else :class:`TargetMissingError` listing the
objects found.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ecgrasp.camera import RGBDFrame
from ecgrasp.config import Config, build_records
from ecgrasp.detect.labels import label_key, same_label
from ecgrasp.errors import ConfigError, EcgraspError, LogReadError
from ecgrasp.fusion import (
    MIN_VALID_DEPTH_SHARE,
    SCENE_CHANGE_SHARE,
    SCENE_TOLERANCE_M,
    fuse_depth,
    scene_change_share,
    valid_fraction,
)
from ecgrasp.io.artifact import (
    Artifact,
    ArtifactFrame,
    DisplayMessage,
    write_artifacts,
)
from ecgrasp.io.atomic import check_output_path
from ecgrasp.io.provenance import input_record, tool_version
from ecgrasp.io.topics import SCENE_METADATA
from ecgrasp.provenance_digest import MADE_FROM_KEY, made_from

#: A metadata target position picks the object whose centre is within this distance of it.
TARGET_POSITION_TOLERANCE_M = 0.05
#: Artifact file names under ``--save-stages DIR``.
STAGE_FILES = {
    "detect": "detections.mcap",
    "segment": "segment.mcap",
    "fit-ellipses": "objects.mcap",
    "field": "field.mcap",
}


class TargetMissingError(EcgraspError):
    """No target was given anywhere (command line, configuration, log metadata)."""


class TargetPixelError(EcgraspError):
    """A ``pixel:U,V`` target outside the log's images (a usage error: the CLI exits 2)."""


def _check_target_pixel(spec: str | None, info: Any) -> None:
    """Raise :class:`TargetPixelError` when ``spec`` is a ``pixel:U,V`` outside the log's
    ``info.width`` x ``info.height`` images (the depth image, which the label image matches)."""
    from ecgrasp.place.planner import PixelOutsideImageError, check_pixel_target

    if not spec:
        return
    try:
        check_pixel_target(spec, int(info.width), int(info.height))
    except PixelOutsideImageError as err:
        raise TargetPixelError(str(err)) from err
    except ValueError as err:  # malformed: the CLI's option check says so first
        raise ConfigError(str(err)) from err


@dataclass
class PipelineResult:
    """What :func:`run_pipeline` produced: the plan and, in memory, every stage's artifact."""

    plan: dict[str, Any]
    artifacts: dict[str, Artifact]
    display: list[DisplayMessage]
    target_source: str


def select_frames(
    log: Any, *, frame: int | None, fuse: int
) -> tuple[RGBDFrame, list[int], str | None]:
    """The frame to plan on: frame ``frame``, or the fusion of the first ``fuse`` valid ones.

    Fusion takes the first valid frame (the reference) and the valid frames after it up to the
    first one of another scene (:func:`ecgrasp.fusion.scene_change_share` above
    :data:`~ecgrasp.fusion.SCENE_CHANGE_SHARE`). ``frame`` plans on that frame alone.

    Returns
    -------
    (RGBDFrame, list of int, str or None)
        The (possibly fused) frame, with the index and timestamp of its first source frame;
        the indices of the frames it was made from; the warning when the scene changed before
        ``fuse`` frames were taken (:func:`scene_warning`), else None.
    """
    if frame is not None:
        for fr in log.frames(indices=[frame]):
            return fr, [fr.index], None
        n = log.describe().frame_count
        raise ConfigError(f"--frame {frame}: the log has {n} frames (0-{max(n - 1, 0)})")
    picked: list[RGBDFrame] = []
    change = None
    for fr in log.frames():
        if valid_fraction(fr.depth_m) < MIN_VALID_DEPTH_SHARE:
            continue
        if picked:
            share = scene_change_share(picked[0].depth_m, fr.depth_m)
            if share > SCENE_CHANGE_SHARE:
                change = scene_warning([f.index for f in picked], fr.index, share)
                break
        picked.append(fr)
        if len(picked) >= fuse:
            break
    if not picked:
        raise LogReadError(
            f"no frame of {log.path} has depth readings on {MIN_VALID_DEPTH_SHARE:.0%} of its "
            "pixels; check the depth topic (--depth-topic) or pick a frame with --frame"
        )
    first = picked[0]
    if len(picked) == 1:
        return first, [first.index], change
    fused = fuse_depth([f.depth_m for f in picked])
    extras = {**first.extras, "fused_frames": [f.index for f in picked]}
    return replace(first, depth_m=fused, extras=extras), [f.index for f in picked], change


def scene_warning(used: list[int], changed_at: int, share: float) -> str:
    """The warning when the scene changes at frame ``changed_at`` after the frames ``used``."""
    if len(used) == 1:
        took = f"planned on frame {used[0]} alone"
    else:
        took = f"fused frames {', '.join(str(k) for k in used)} only"
    return (
        f"the scene changes at frame {changed_at}: {share:.0%} of the depth readings it shares "
        f"with frame {used[0]} differ by more than {SCENE_TOLERANCE_M * 100:g} cm "
        f"(one scene: at most {SCENE_CHANGE_SHARE:.0%}); {took}; `ecgrasp info LOG` lists "
        "the log's scenes and --frame N plans on frame N"
    )


def fuse_warning(requested: int, used: int, *, source: str) -> str | None:
    """The warning when fewer than the ``requested`` frames could be fused, else None.

    Only for a number the user asked for (``source`` ``"command line"`` or a configuration
    file's): the built-in default (:class:`~ecgrasp.config.PipelineParams`) is an upper bound,
    and a shorter log quietly fuses the valid frames it has (the plan's ``pipeline.frames``
    lists them).
    """
    if used >= requested or source == "default":
        return None
    if source == "command line":
        asked = f"--fuse {requested}"
    else:
        asked = f"pipeline.fuse = {requested} ({source})"
    share = f"depth on {MIN_VALID_DEPTH_SHARE:.0%} of the pixels or more"
    if used == 1:
        return f"{asked}: the log has only 1 valid frame ({share}); planned on it alone"
    return f"{asked}: the log has only {used} valid frames ({share}); fused {used}"


def _metadata_target(metadata: dict[str, dict[str, str]]) -> tuple[str | None, list | None]:
    rec = metadata.get(SCENE_METADATA, {})
    label = rec.get("target") or None
    pos = None
    if rec.get("target_center_base_m"):
        try:
            v = json.loads(rec["target_center_base_m"])
            if isinstance(v, list) and len(v) == 3 and all(isinstance(x, int | float) for x in v):
                pos = [float(x) for x in v]
        except (ValueError, TypeError, RecursionError):  # malformed or nested beyond reading
            pos = None
    return label, pos


def resolve_target(
    objects_record: ArtifactFrame,
    *,
    cli_target: str | None,
    config_target: str | None,
    metadata: dict[str, dict[str, str]],
) -> tuple[str, str]:
    """The target specification to plan with, and where it came from.

    Labels are compared case-insensitively (``Cup`` is the ``cup``). A metadata target whose
    label no object carries (the detector did not recognise the object) is found by its
    recorded position instead: the object whose centre is nearest ``target_center_base_m``
    within :data:`TARGET_POSITION_TOLERANCE_M`, as ``id:N``. The same holds when the label given
    on the command line or in the configuration is the log's own target label.
    """
    objects = objects_record.tables.get("objects", {})
    labels = [str(x) for x in objects.get("label", [])]
    ids = [int(x) for x in objects.get("id", [])]
    label, pos = _metadata_target(metadata)
    given = [(cli_target, "command line"), (config_target, "configuration")]
    # labels match case-insensitively (--target Cup is the "cup"), as in the planner
    known = {label_key(x) for x in labels}
    for spec, source in given:
        if not spec:
            continue
        if label_key(spec) in known or not same_label(spec, label) or pos is None or ":" in spec:
            return spec, source
        # the label the user asked for is the log's own target, which no detection carries:
        # fall through to its recorded position
        break
    if label and label_key(label) in known:
        return label, f"log metadata ({SCENE_METADATA}.target)"
    T_bt = objects_record.meta.get("T_base_from_table")
    if pos is not None and T_bt is not None and ids:
        T = np.asarray(T_bt, dtype=np.float64)
        p_table = np.linalg.solve(T, np.array([*pos, 1.0]))[:3]
        centers = np.asarray(objects["center_table_m"], dtype=np.float64)
        d = np.linalg.norm(centers[:, :2] - p_table[:2], axis=1)
        k = int(np.argmin(d))
        if d[k] <= TARGET_POSITION_TOLERANCE_M:
            return f"id:{ids[k]}", (
                f"log metadata ({SCENE_METADATA}.target_center_base_m, the {label or 'target'} "
                f"at {d[k] * 1000:.0f} mm)"
            )
    found = ", ".join(f"id:{i} {lab}" for i, lab in zip(ids, labels, strict=True)) or "none"
    why = f"the log names '{label}' but no object matches it; " if label else ""
    raise TargetMissingError(
        f"no target given: {why}pass --target LABEL, id:N or pixel:U,V (objects found: {found})"
    )


def _detect_scene(
    detector: Any, fr: RGBDFrame, det_p: Any, *, seed: int, plane_camera: np.ndarray | None
) -> tuple[Any, ArtifactFrame, DisplayMessage, float]:
    """The detector's record of the scene's frame ``fr`` (``det_p``: the ``[detect]``
    settings; ``plane_camera``: the table plane for the crop): (the detector, the record, its
    display message, and its time, ms: the forward pass and its crop)."""
    from ecgrasp.stages.detect import detect_frame, parse_classes, resolve_class_ids

    t0 = time.perf_counter()
    class_ids = resolve_class_ids(
        detector,
        classes=parse_classes(det_p.classes),
        exclude=tuple(parse_classes(det_p.exclude) or ()),
    )
    record, message, _ = detect_frame(
        detector,
        fr,
        roi=det_p.roi,
        score_threshold=det_p.score,
        class_ids=class_ids,
        seed=seed,
        plane_camera=plane_camera,
    )
    return detector, record, message, (time.perf_counter() - t0) * 1000


def run_pipeline(
    log_path: str | os.PathLike,
    *,
    config: Config,
    target: str | None = None,
    frame: int | None = None,
    detect: bool = True,
    save_stages: str | os.PathLike | None = None,
    overwrite: bool = False,
    field_artifact: bool = False,
    plan_output: str | os.PathLike | None = None,
) -> PipelineResult:
    """Plan from a recorded log in one process.

    Parameters
    ----------
    log_path : path-like
        A log :func:`ecgrasp.io.log_reader.open_log` reads.
    config : Config
        The effective configuration (:func:`ecgrasp.config.load_config` + overrides).
    target : str, optional
        Target specification from the command line (label, ``id:N``, ``pixel:U,V``).
    frame : int, optional
        Plan on this frame alone; default: fuse the first ``pipeline.fuse`` valid frames.
    detect : bool
        Run the SSD detector (needed for labelled targets); without it every object is a
        clustered ``unknown``.
    save_stages : path-like, optional
        Directory to write every stage's artifact to (:data:`STAGE_FILES`).
    field_artifact : bool
        Also build the ``field`` artifact in memory (every object's field on the grid at
        every plan stage, for Rerun); always built with ``save_stages``. Off by default: with
        many objects it costs far more time and memory than the plan (200 objects: minutes).
    plan_output : path-like, optional
        Write the plan JSON here. With ``save_stages``, the stage files and the plan are written
        together, all or nothing (a full disk leaves none of them); when the run stops before a
        plan (perception failed, no such target), the stage files alone, to look at.

    Returns
    -------
    PipelineResult
        The plan (``ecgrasp.plan/1`` plus ``pipeline``, ``input`` and ``made_from`` keys,
        :func:`ecgrasp.provenance_digest.made_from`) and the artifacts.
    """
    from ecgrasp.io.log_reader import open_log
    from ecgrasp.stages.fit import fit_frame
    from ecgrasp.stages.hidden_target import hidden_target
    from ecgrasp.stages.segment import clipped_warning, name_log_frame, segment_log_geometry
    from ecgrasp.stages.table_plane import frame_plane

    recs = build_records(config)
    reader, det_p, seg_p, fit_p, planner, pipe = (
        recs["reader"],
        recs["detect"],
        recs["segment"],
        recs["fit"],
        recs["place"],
        recs["pipeline"],
    )
    if pipe.fuse < 1:
        raise ConfigError(f"pipeline.fuse must be >= 1, got {pipe.fuse}")
    stage_dir = None
    if save_stages is not None:
        stage_dir = Path(save_stages)
        if stage_dir.exists() and not stage_dir.is_dir():
            raise ConfigError(f"--save-stages {stage_dir} is a file; give a directory")
        stage_dir.mkdir(parents=True, exist_ok=True)
        for name in STAGE_FILES.values():
            check_output_path(stage_dir / name, overwrite=overwrite)
    if plan_output is not None:
        check_output_path(plan_output, overwrite=overwrite)

    log_p = Path(log_path)
    # taken before reading: a log rewritten while it is planned is planned again next time
    made = made_from(log_p, config=config, target=target, frame=frame, detect=detect)
    timings: dict[str, float] = {}
    loading = None
    if detect:
        from ecgrasp.stages.detector_loading import DetectorLoading

        # loaded on a second thread while the log is read and the plane fitted (the ONNX
        # backends; a detector that needs torch loads when asked for: detector_loading.py)
        loading = DetectorLoading(det_p.weights, backend=det_p.backend)
    t0 = time.perf_counter()
    with open_log(
        log_p,
        color_topic=reader.color_topic,
        depth_topic=reader.depth_topic,
        info_topic=reader.info_topic,
        extrinsics_path=reader.extrinsics,
        max_image_pixels=reader.max_image_pixels,
    ) as log:
        # a pixel target outside the image is a usage error, known before any frame is read
        _check_target_pixel(target or pipe.target, log.describe())
        fr, used, scene_change = select_frames(log, frame=frame, fuse=pipe.fuse)
        metadata = dict(log.metadata)
        warnings = list(log.warnings)
    if scene_change is not None:
        warnings.append(scene_change)
    elif frame is None and (
        w := fuse_warning(pipe.fuse, len(used), source=config.source("pipeline", "fuse"))
    ):
        warnings.append(w)
    timings["read"] = (time.perf_counter() - t0) * 1000

    provenance_base = {
        "tool": "ecgrasp",
        "version": tool_version(),
        "input": input_record(log_p),
        "source_frames": [fr.log_time_ns],
        "pipeline": {"frames": used, "fused": len(used) > 1},
        # the log's scene record (e.g. the simulator's target), so that planning again from a
        # saved stage finds the same target without --target
        "log_metadata": {SCENE_METADATA: metadata[SCENE_METADATA]}
        if SCENE_METADATA in metadata
        else {},
    }
    artifacts: dict[str, Artifact] = {}
    display: list[DisplayMessage] = []

    det_record = None
    # the table plane, fitted once: the detector's table ROI and the segmentation read it
    t0 = time.perf_counter()
    plane_fit = frame_plane(fr, params=seg_p, seed=pipe.seed)
    timings["plane"] = (time.perf_counter() - t0) * 1000
    detecting = None
    if loading is not None:
        # the detections are found on the loading thread while the geometry runs here
        plane = plane_fit.plane if plane_fit.status == "ok" else None
        detecting = loading.then(_detect_scene, fr, det_p, seed=pipe.seed, plane_camera=plane)

    t0 = time.perf_counter()
    geometry = segment_log_geometry(fr, params=seg_p, seed=pipe.seed, plane_fit=plane_fit)
    timings["segment"] = (time.perf_counter() - t0) * 1000
    if detecting is not None:
        t0 = time.perf_counter()
        detector, det_record, message, timings["detect"] = detecting.result()
        timings["detect_wait"] = (time.perf_counter() - t0) * 1000
        timings["detect_load"] = float(loading.load_ms or 0.0)
        display.append(message)
        artifacts["detect"] = Artifact(
            stage="detect",
            provenance={
                **provenance_base,
                "stage": "detect",
                "parameters": {
                    **asdict(det_p),
                    "weights": str(detector.weights_path),
                    "weights_sha256": detector.weights_sha256,
                    "seed": pipe.seed,
                },
            },
            frames=[det_record],
        )

    t0 = time.perf_counter()
    seg_record, seg_summary = name_log_frame(geometry, fr, det_record, source_log=str(log_p))
    if (w := clipped_warning(seg_summary, seg_p.height_max_m)) is not None:
        warnings.append(w)
    artifacts["segment"] = Artifact(
        stage="segment",
        provenance={
            **provenance_base,
            "stage": "segment",
            "parameters": {
                **{k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(seg_p).items()},
                "seed": pipe.seed,
                "detections": "in-process" if detect else None,
            },
        },
        frames=[seg_record],
    )
    timings["segment"] += (time.perf_counter() - t0) * 1000

    t0 = time.perf_counter()
    obj_record = fit_frame(seg_record, rect=fit_p.rect)
    artifacts["fit-ellipses"] = Artifact(
        stage="fit-ellipses",
        provenance={**provenance_base, "stage": "fit-ellipses", "parameters": {"rect": fit_p.rect}},
        frames=[obj_record],
    )
    timings["fit"] = (time.perf_counter() - t0) * 1000

    stage_items: list[tuple[Path, Artifact, Any]] = []
    if stage_dir is not None:
        stage_items = [
            (stage_dir / name, artifacts[stage], display if stage == "detect" else ())
            for stage, name in STAGE_FILES.items()
            if stage in artifacts and stage != "field"
        ]
    try:
        plan = _plan_from(
            obj_record,
            fr_index=fr.index,
            log_p=log_p,
            target=target,
            pipe=pipe,
            planner=planner,
            metadata=metadata,
            field=field_artifact or stage_dir is not None,
            objects_path=stage_dir / STAGE_FILES["fit-ellipses"] if stage_dir else log_p,
            artifacts=artifacts,
            provenance_base=provenance_base,
            warnings=warnings,
            timings=timings,
            pipeline={"frames": used, "fused": len(used) > 1, "detector": detect},
            configuration=config.to_dict(),
        )
    except EcgraspError:
        # no plan: the stages made so far are written (all or nothing) to look at
        if stage_items:
            write_artifacts(stage_items, overwrite=overwrite)
        raise
    target_source = plan["pipeline"]["target_source"]
    fitted = obj_record.tables["objects"]
    round_ids = {int(k) for k, r in zip(fitted["id"], fitted["round"], strict=True) if r}
    share, hidden = hidden_target(
        plan, seg_record.arrays["labels"], fr.depth_m, round_ids=round_ids
    )
    plan["pipeline"]["target_hidden_outline_share"] = None if share is None else round(share, 3)
    if hidden is not None:
        plan["pipeline"]["warnings"].append(hidden)
    plan["input"] = input_record(log_p)
    plan[MADE_FROM_KEY] = made
    if stage_items or plan_output is not None:
        from ecgrasp.stages.place import plan_text

        if "field" in artifacts and stage_dir is not None:
            stage_items.append((stage_dir / STAGE_FILES["field"], artifacts["field"], ()))
        # one log's outputs land together: the stage files and the plan, or none of them
        write_artifacts(
            stage_items,
            overwrite=overwrite,
            texts=[(Path(plan_output), plan_text(plan))] if plan_output is not None else (),
        )
    return PipelineResult(
        plan=plan, artifacts=artifacts, display=display, target_source=target_source
    )


def _plan_from(
    obj_record: ArtifactFrame,
    *,
    fr_index: int,
    log_p: Path,
    target: str | None,
    pipe: Any,
    planner: Any,
    metadata: dict[str, Any],
    field: bool,
    objects_path: Path,
    artifacts: dict[str, Artifact],
    provenance_base: dict[str, Any],
    warnings: list[str],
    timings: dict[str, float],
    pipeline: dict[str, Any],
    configuration: dict[str, Any],
) -> dict[str, Any]:
    """The plan of the fitted objects (and, with ``field``, ``artifacts["field"]``); raises an
    EcgraspError when there is none to make (perception failed, no such target)."""
    from ecgrasp.stages.place import plan_record

    if obj_record.meta.get("status") != "ok":
        raise EcgraspError(
            f"perception failed on frame {fr_index} of {log_p}: {obj_record.meta.get('reason')}"
            "; try another frame with --frame or check the depth stream"
        )
    spec, target_source = resolve_target(
        obj_record,
        cli_target=target,
        config_target=pipe.target,
        metadata=metadata,
    )
    t0 = time.perf_counter()
    result = plan_record(
        obj_record,
        path=objects_path,
        default_log=str(log_p),
        target=spec,
        params=planner,
        rng=pipe.seed,
    )
    timings["place"] = (time.perf_counter() - t0) * 1000
    plan = result.plan
    if plan.get("target_snap"):  # a pixel target beside an object: said on stderr too
        warnings.append(plan["target_snap"]["warning"])
    if result.stages and field:
        artifacts["field"] = _field_artifact(result, obj_record, plan, planner, provenance_base)
    plan["timings_ms"] = {
        **plan.get("timings_ms", {}),
        **{f"pipeline_{k}": round(v, 3) for k, v in timings.items()},
    }
    plan["pipeline"] = {
        **pipeline,
        "target": spec,
        "target_source": target_source,
        "warnings": warnings,
        "configuration": configuration,
    }
    return plan


def _field_artifact(
    result: Any,
    obj_record: ArtifactFrame,
    plan: dict[str, Any],
    planner: Any,
    provenance_base: dict[str, Any],
) -> Artifact:
    """The ``field`` artifact of a plan: every stage's fields on the workspace grid."""
    from ecgrasp.field.potential import Grid
    from ecgrasp.stages.field import stage_frame

    grid = Grid.over(plan["parameters"]["workspace_table_m"], planner.resolution_m)
    frames = [
        stage_frame(
            rec,
            grid,
            index=obj_record.index,
            log_time_ns=obj_record.log_time_ns,
            target_id=int(plan["target_id"]),
        )
        for rec in result.stages
    ]
    return Artifact(
        stage="field",
        provenance={
            **provenance_base,
            "stage": "field",
            "parameters": plan["parameters"],
        },
        frames=frames,
    )
