"""Put a log's frames, any stage artifacts and a plan into one recording.

:func:`record` takes the library's data (``RGBDFrame`` records, :class:`Artifact` objects, a plan
dict) and logs everything frame by frame; :func:`view_files` reads them from files first (the
``ecgrasp view`` command and the stage commands' ``--rerun``/``--rrd`` call it).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ecgrasp.camera import CameraIntrinsics, RGBDFrame
from ecgrasp.errors import ArtifactError
from ecgrasp.io.artifact import Artifact, ArtifactFrame
from ecgrasp.transforms import invert_transform
from ecgrasp.viz import entities as ent
from ecgrasp.viz.log_frame import WORLD_BASE, WORLD_CAMERA, WORLD_TABLE

if TYPE_CHECKING:
    import rerun as rr

PLAN_SCHEMA_PREFIX = "ecgrasp.plan/"


@dataclass
class RecordSummary:
    """What :func:`record` logged (counts summed over frames)."""

    world_frame: str = WORLD_CAMERA
    frames: int = 0
    images: int = 0
    detections: int = 0
    objects: int = 0
    object_points: int = 0
    fields: int = 0
    moves: int = 0
    stages: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "world_frame": self.world_frame,
            "frames": self.frames,
            "images": self.images,
            "detections": self.detections,
            "objects": self.objects,
            "object_points": self.object_points,
            "fields": self.fields,
            "moves": self.moves,
            "stages": list(self.stages),
            "warnings": list(self.warnings),
        }


def _matrix(x: Any) -> np.ndarray | None:
    if x is None:
        return None
    try:
        T = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        return None
    return T if T.shape == (4, 4) and np.isfinite(T).all() else None


def _intrinsics(meta: Mapping[str, Any]) -> CameraIntrinsics | None:
    d = meta.get("intrinsics")
    if not isinstance(d, Mapping):
        return None
    try:
        return CameraIntrinsics.from_dict(d)
    except (KeyError, TypeError, ValueError):
        return None


class _Frames:
    """The artifact frames of one source frame index, by stage (the field stage has one record
    per plan stage, so a stage may hold several)."""

    def __init__(self) -> None:
        self.by_stage: dict[str, list[ArtifactFrame]] = {}

    def all(self) -> Iterator[ArtifactFrame]:
        for frs in self.by_stage.values():
            yield from frs

    def meta_value(self, key: str) -> Any:
        for fr in self.all():
            if key in fr.meta and fr.meta[key] is not None:
                return fr.meta[key]
        return None

    @property
    def log_time_ns(self) -> int | None:
        for fr in self.all():
            return int(fr.log_time_ns)
        return None


def record(
    rec: rr.RecordingStream,
    *,
    artifacts: Sequence[Artifact] = (),
    frames: Iterable[RGBDFrame] = (),
    plan: Mapping[str, Any] | None = None,
    only_artifact_frames: bool = True,
) -> RecordSummary:
    """Log log frames, stage artifacts and a plan into ``rec``, frame by frame.

    Parameters
    ----------
    rec : rerun.RecordingStream
    artifacts : sequence of Artifact
        Any stage artifacts (detect, segment, fit-ellipses, field, ...); frames are matched to
        the log's by frame index. Unknown stages are summarised but not drawn.
    frames : iterable of RGBDFrame
        The source log's frames (streamed; consumed once).
    plan : mapping, optional
        An ``ecgrasp.plan/1`` dict, drawn at its source frame.
    only_artifact_frames : bool
        When artifacts are given, log only the log frames they refer to.

    Returns
    -------
    RecordSummary
    """
    from ecgrasp.viz.log_frame import log_world

    summary = RecordSummary()
    by_index: dict[int, _Frames] = {}
    for art in artifacts:
        summary.stages.append(art.stage)
        for fr in art.frames:
            by_index.setdefault(int(fr.index), _Frames()).by_stage.setdefault(art.stage, []).append(
                fr
            )

    # The world: the table frame if any stage found it, else the base (extrinsics), else camera.
    T_base_from_table = None
    has_table = False
    for fs in by_index.values():
        if _matrix(fs.meta_value("T_table_from_camera")) is not None:
            has_table = True
        if T_base_from_table is None:
            T_base_from_table = _matrix(fs.meta_value("T_base_from_table"))
    it: Iterator[RGBDFrame] = iter(frames)
    first = next(it, None)
    if has_table:
        world = WORLD_TABLE
    elif first is not None and _matrix(first.T_base_from_camera) is not None:
        world = WORLD_BASE
    else:
        world = WORLD_CAMERA
    summary.world_frame = world
    T_world_from_base = None
    if world == WORLD_TABLE and T_base_from_table is not None:
        T_world_from_base = invert_transform(T_base_from_table)
    elif world == WORLD_BASE:
        T_world_from_base = np.eye(4)
    log_world(rec, world_frame=world, T_world_from_base=T_world_from_base)
    _log_artifact_summaries(rec, artifacts)
    _log_detection_classes(rec, artifacts)

    done: set[int] = set()
    pending = [] if first is None else [first]
    log_frames = _chain(pending, it)
    for rgbd in log_frames:
        idx = int(rgbd.index)
        fs = by_index.get(idx)
        if fs is None and by_index and only_artifact_frames:
            continue
        if fs is not None and fs.log_time_ns is not None and fs.log_time_ns != rgbd.log_time_ns:
            summary.warnings.append(
                f"frame {idx}: the artifacts' timestamp {fs.log_time_ns} differs from the log's "
                f"{rgbd.log_time_ns}; are they from this log?"
            )
        _log_one(rec, idx, fs or _Frames(), rgbd, world, T_base_from_table, summary)
        done.add(idx)
    for idx in sorted(set(by_index) - done):
        _log_one(rec, idx, by_index[idx], None, world, T_base_from_table, summary)

    if plan is not None:
        from ecgrasp.viz.log_plan import log_plan
        from ecgrasp.viz.recording import set_frame_time

        src = plan.get("source") or {}
        idx = int(src.get("frame_index") or 0)
        t = src.get("log_time_ns")
        if t is None:
            t = by_index[idx].log_time_ns if idx in by_index else 0
        set_frame_time(rec, index=idx, log_time_ns=int(t or 0))
        counts = log_plan(rec, plan)
        summary.moves += counts["moves"]
        if world != WORLD_TABLE:
            summary.warnings.append(
                "the plan is in the table frame but no stage artifact gave the table frame; "
                "its arrows are drawn in the " + world + " frame"
            )
    return summary


def _chain(first: list[RGBDFrame], rest: Iterator[RGBDFrame]) -> Iterator[RGBDFrame]:
    yield from first
    yield from rest


def _log_one(
    rec: rr.RecordingStream,
    idx: int,
    fs: _Frames,
    rgbd: RGBDFrame | None,
    world: str,
    T_base_from_table: np.ndarray | None,
    summary: RecordSummary,
) -> None:
    from ecgrasp.viz.log_frame import log_camera
    from ecgrasp.viz.recording import set_frame_time

    t = rgbd.log_time_ns if rgbd is not None else fs.log_time_ns
    set_frame_time(rec, index=idx, log_time_ns=int(t or 0))
    summary.frames += 1

    # Camera pose in the world.
    T_world_from_camera = None
    if world == WORLD_TABLE:
        T_world_from_camera = _matrix(fs.meta_value("T_table_from_camera"))
        if (
            T_world_from_camera is None
            and rgbd is not None
            and T_base_from_table is not None
            and _matrix(rgbd.T_base_from_camera) is not None
        ):
            T_world_from_camera = invert_transform(T_base_from_table) @ rgbd.T_base_from_camera
        if T_world_from_camera is None:
            summary.warnings.append(f"frame {idx}: no table frame; the camera is not placed")
    elif world == WORLD_BASE and rgbd is not None:
        T_world_from_camera = _matrix(rgbd.T_base_from_camera)
    elif world == WORLD_CAMERA:
        T_world_from_camera = np.eye(4)

    intr = rgbd.intrinsics if rgbd is not None else _intrinsics_of(fs)
    if intr is not None:
        log_camera(
            rec,
            intrinsics=intr,
            T_world_from_camera=T_world_from_camera,
            color_rgb=None if rgbd is None else rgbd.color_rgb,
            depth_m=None if rgbd is None else rgbd.depth_m,
        )
        summary.images += int(rgbd is not None)

    for stage, frs in fs.by_stage.items():
        if stage == "field":
            from ecgrasp.viz.log_field import log_field_frames

            summary.fields += log_field_frames(rec, frs)
            continue
        fr = frs[-1]
        if stage == "fit-ellipses" and "segment" in fs.by_stage:
            # The segment artifact already drew the label image and the points.
            from ecgrasp.viz.log_objects import log_objects

            if world == WORLD_TABLE:
                summary.objects += log_objects(rec, fr.tables.get("objects", {}))
            continue
        _log_stage_frame(
            rec,
            stage,
            fr,
            rgbd=rgbd,
            T_world_from_camera=T_world_from_camera,
            world=world,
            summary=summary,
        )


def _intrinsics_of(fs: _Frames) -> CameraIntrinsics | None:
    for fr in fs.all():
        intr = _intrinsics(fr.meta)
        if intr is not None:
            return intr
    return None


def _log_stage_frame(
    rec: rr.RecordingStream,
    stage: str,
    fr: ArtifactFrame,
    *,
    rgbd: RGBDFrame | None,
    T_world_from_camera: np.ndarray | None,
    world: str,
    summary: RecordSummary,
) -> None:
    if stage == "detect":
        from ecgrasp.viz.log_detections import log_detections

        summary.detections += log_detections(rec, fr.tables.get("detections", {}))
    elif stage in ("segment", "fit-ellipses"):
        _log_objects_frame(
            rec,
            stage,
            fr,
            rgbd=rgbd,
            T_world_from_camera=T_world_from_camera,
            world=world,
            summary=summary,
        )


def _log_objects_frame(
    rec: rr.RecordingStream,
    stage: str,
    fr: ArtifactFrame,
    *,
    rgbd: RGBDFrame | None,
    T_world_from_camera: np.ndarray | None,
    world: str,
    summary: RecordSummary,
) -> None:
    from ecgrasp.viz.log_objects import log_objects
    from ecgrasp.viz.log_segment import (
        log_board,
        log_instance_labels,
        log_object_classes,
        log_object_points,
        log_table,
        object_points_from_labels,
    )

    tab = fr.tables.get("objects", {})
    ids = np.asarray(tab.get("id", np.zeros(0, np.int32)))
    labels = np.asarray(tab.get("label", np.zeros(0, str)))
    log_object_classes(rec, ids=ids, labels=labels)
    if world == WORLD_TABLE:
        log_table(
            rec,
            workspace_table_m=fr.meta.get("workspace_table_m"),
            hull_table_m=fr.meta.get("table_hull_table_m"),
            workspace_polygon_table_m=fr.meta.get("workspace_polygon_table_m"),
        )
        rej = fr.tables.get("rejected", {})
        rej_pts = fr.tables.get("rejected_points", {})
        log_board(
            rec,
            outline_table_m=fr.meta.get("board_outline_table_m"),
            rejected_points_table_m=rej_pts.get("point_table_m"),
            rejected_point_ids=rej_pts.get("rejected_id"),
            rejected_reasons=rej.get("reason"),
        )
    label_image = fr.arrays.get("labels")
    if label_image is not None:
        log_instance_labels(rec, label_image)
    if stage == "segment" and "detections" in fr.tables:
        from ecgrasp.viz.log_detections import log_naming

        # which detection names which object, and why the others were dropped
        log_naming(rec, fr.tables["detections"])
    # Object points: from the artifact when it carries them, else back-projected from the
    # label image and the log's depth.
    pts, pids = _artifact_points(fr, world)
    if (
        pts is None
        and label_image is not None
        and rgbd is not None
        and T_world_from_camera is not None
        and label_image.shape == rgbd.depth_m.shape
    ):
        pts, pids = object_points_from_labels(
            label_image, rgbd.depth_m, rgbd.intrinsics, T_world_from_camera
        )
    if pts is not None and pids is not None:
        summary.object_points += log_object_points(rec, pts, pids)
    if stage == "fit-ellipses" and world == WORLD_TABLE:
        summary.objects += log_objects(rec, tab)


def _artifact_points(fr: ArtifactFrame, world: str) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Table-frame object points stored in a segment artifact, if any (and if world = table)."""
    if world != WORLD_TABLE:
        return None, None
    pts = fr.arrays.get("points_table_m")
    ids = fr.arrays.get("point_object_id")
    if pts is None or ids is None:
        return None, None
    pts = np.asarray(pts).reshape(-1, 3)
    ids = np.asarray(ids).reshape(-1)
    if len(pts) != len(ids):
        return None, None
    return pts, ids


def _log_detection_classes(rec: rr.RecordingStream, artifacts: Sequence[Artifact]) -> None:
    from ecgrasp.viz.log_detections import coco_classes, log_detection_classes

    tables = [
        fr.tables.get("detections", {})
        for art in artifacts
        if art.stage == "detect"
        for fr in art.frames
    ]
    if tables:
        log_detection_classes(rec, coco_classes(tables))


def artifact_summary_markdown(art: Artifact) -> str:
    """A short Markdown description of an artifact: stage, provenance, per-frame status."""
    prov = art.provenance or {}
    lines = [f"# {art.stage}", ""]
    src = (prov.get("input") or {}).get("path")
    if src:
        lines.append(f"Input: `{src}`")
    if prov.get("version"):
        lines.append(f"Tool: {prov.get('tool', 'ecgrasp')} {prov.get('version')}")
    params = prov.get("parameters") or {}
    if params:
        lines.append("Parameters: " + ", ".join(f"{k}={v}" for k, v in params.items()))
    lines += [
        "",
        f"{len(art.frames)} frame(s)",
        "",
        "| frame | status | rows | reason |",
        "|---|---|---|---|",
    ]
    for fr in art.frames:
        rows = sum(len(next(iter(t.values()))) if t else 0 for t in fr.tables.values())
        lines.append(
            f"| {fr.index} | {fr.meta.get('status', '')} | {rows} | {fr.meta.get('reason') or ''} |"
        )
    return "\n".join(lines) + "\n"


def _log_artifact_summaries(rec: rr.RecordingStream, artifacts: Sequence[Artifact]) -> None:
    import rerun as rr

    for art in artifacts:
        rec.log(
            ent.summary(art.stage),
            rr.TextDocument(artifact_summary_markdown(art), media_type="text/markdown"),
            static=True,
        )


# ---------------------------------------------------------------------------------------------
# files


def blueprint_for(artifacts: Sequence[Artifact]) -> Any:
    """The default blueprint, its 3-D eye behind the camera looking at the workspace centre
    when an artifact gives the table frame and the workspace."""
    from ecgrasp.viz.blueprint import default_blueprint, eye_behind_camera

    for art in artifacts:
        for fr in art.frames:
            T = _matrix(fr.meta.get("T_table_from_camera"))
            ws = fr.meta.get("workspace_table_m")
            if T is not None and isinstance(ws, (list, tuple)) and len(ws) == 4:
                target = [0.5 * (ws[0] + ws[2]), 0.5 * (ws[1] + ws[3]), 0.0]
                eye, look = eye_behind_camera(T, target)
                return default_blueprint(eye_position_m=eye, look_target_m=look)
    return default_blueprint()


def read_plan(path: str | os.PathLike) -> dict[str, Any]:
    """Read an ``ecgrasp.plan/1`` JSON file; :class:`ArtifactError` if it is not one."""
    from ecgrasp.io.input_path import check_input_path

    p = check_input_path(
        path,
        what="plan",
        accepts="an ecgrasp.plan/1 JSON file",
        error=ArtifactError,
        directory=False,
    )
    from ecgrasp.io.structured_text import load_json, read_text_bounded

    # a plan is some kB to a few MB (moves, fields' minima); bounded so a wrong file is no OOM
    text = read_text_bounded(p, max_bytes=256 * 2**20, error=ArtifactError, what="plan")
    plan = load_json(text, error=ArtifactError, what=f"plan {p}")
    if not isinstance(plan, dict) or not str(plan.get("schema", "")).startswith(PLAN_SCHEMA_PREFIX):
        raise ArtifactError(f'{p} is JSON but not an ecgrasp plan (no "schema": "ecgrasp.plan/1")')
    return plan


def load_inputs(paths: Sequence[str | os.PathLike]) -> tuple[list[Artifact], dict[str, Any] | None]:
    """Read artifacts (MCAP/NPZ) and at most one plan (JSON) from ``paths``."""
    from ecgrasp.io.artifact import read_artifact

    artifacts: list[Artifact] = []
    plan = None
    for p in paths:
        pp = Path(p)
        if pp.suffix.lower() == ".json":
            if plan is not None:
                raise ArtifactError(f"{pp}: only one plan can be viewed at a time")
            plan = read_plan(pp)
        else:
            art = read_artifact(pp)
            if any(a.stage == art.stage for a in artifacts):
                raise ArtifactError(f"{pp}: two '{art.stage}' artifacts given; view one per stage")
            artifacts.append(art)
    return artifacts, plan


def source_log_of(artifacts: Sequence[Artifact], plan: Mapping[str, Any] | None) -> Path | None:
    """The recorded log the artifacts came from, if its path is recorded and names a file or
    directory (a recorded path that is now a FIFO or a device is passed over: opening it could
    block)."""
    from ecgrasp.io.artifact import artifact_stage
    from ecgrasp.io.input_path import special_kind

    candidates: list[str] = []
    for art in artifacts:
        for fr in art.frames[:1]:
            if isinstance(fr.meta.get("source_log"), str):
                candidates.append(fr.meta["source_log"])
        src = ((art.provenance or {}).get("input") or {}).get("path")
        if isinstance(src, str):
            candidates.append(src)
    if plan is not None and isinstance((plan.get("source") or {}).get("log"), str):
        candidates.append(plan["source"]["log"])
    for c in candidates:
        p = Path(c)
        try:
            mode = p.stat().st_mode
        except OSError:  # missing, a link loop, unreadable
            continue
        if special_kind(mode) is None and (p.is_dir() or artifact_stage(p) is None):
            return p
    return None


@dataclass(frozen=True)
class LogOptions:
    """How to open the source log (the reader's topic and calibration options)."""

    color_topic: str | None = None
    depth_topic: str | None = None
    info_topic: str | None = None
    extrinsics_path: str | None = None
    intrinsics: CameraIntrinsics | None = None
    pair_tolerance_ms: float | None = None

    def kwargs(self) -> dict[str, Any]:
        """Keyword arguments for :func:`ecgrasp.io.log_reader.open_log` (unset ones left out)."""
        d = {
            "color_topic": self.color_topic,
            "depth_topic": self.depth_topic,
            "info_topic": self.info_topic,
            "extrinsics_path": self.extrinsics_path,
            "intrinsics": self.intrinsics,
            "pair_tolerance_ms": self.pair_tolerance_ms,
        }
        return {k: v for k, v in d.items() if v is not None}


def view_files(
    paths: Sequence[str | os.PathLike],
    *,
    log_path: str | os.PathLike | None = None,
    rrd_path: str | os.PathLike | None = None,
    spawn: bool = False,
    url: str | None = None,
    overwrite: bool = False,
    log_options: LogOptions | None = None,
    find_log: bool = True,
) -> dict[str, Any]:
    """Read artifacts / a plan from files (and their log) and send them to Rerun.

    Parameters
    ----------
    paths : sequence of path-like
        Stage artifacts (``.mcap``/``.npz``) and at most one plan (``.json``).
    log_path : path-like, optional
        The source log; default the one the artifacts name (if it exists) when ``find_log``.
    rrd_path, spawn, url, overwrite
        Where the recording goes (see :func:`ecgrasp.viz.recording.open_recording`).
    log_options : LogOptions, optional
        How to open the log.

    Returns
    -------
    dict
        :meth:`RecordSummary.to_dict` plus ``"log"`` and ``"rrd"`` (paths or ``None``).
    """
    from ecgrasp.viz.recording import check_rrd_path

    if rrd_path is not None:
        check_rrd_path(rrd_path, overwrite=overwrite)
    artifacts, plan = load_inputs(paths)
    return view_data(
        artifacts=artifacts,
        plan=plan,
        log_path=log_path,
        rrd_path=rrd_path,
        spawn=spawn,
        url=url,
        overwrite=overwrite,
        log_options=log_options,
        find_log=find_log,
    )


def view_data(
    *,
    artifacts: Sequence[Artifact | str | os.PathLike] = (),
    plan: Mapping[str, Any] | str | os.PathLike | None = None,
    log_path: str | os.PathLike | None = None,
    rrd_path: str | os.PathLike | None = None,
    spawn: bool = False,
    url: str | None = None,
    overwrite: bool = False,
    log_options: LogOptions | None = None,
    find_log: bool = True,
) -> dict[str, Any]:
    """Send artifacts (in memory or files), a plan and their log to a viewer and/or a ``.rrd``.

    The same as :func:`view_files` for data a command already holds; see there.
    """
    from ecgrasp.viz.recording import check_rrd_path, open_recording

    if rrd_path is not None:
        check_rrd_path(rrd_path, overwrite=overwrite)
    arts: list[Artifact] = []
    paths = [a for a in artifacts if not isinstance(a, Artifact)]
    if isinstance(plan, (str, os.PathLike)):
        paths.append(plan)
        plan = None
    loaded, loaded_plan = load_inputs(paths)
    arts = [a for a in artifacts if isinstance(a, Artifact)] + loaded
    plan = plan if plan is not None else loaded_plan
    log = Path(log_path) if log_path is not None else None
    if log is None and find_log:
        log = source_log_of(arts, plan)
    if log is None and not arts and plan is None:
        raise ArtifactError("nothing to view: give artifacts, a plan or --log LOG")
    name = ", ".join([*(a.stage for a in arts), *(["plan"] if plan else [])]) or "log"
    opts = log_options or LogOptions()
    with open_recording(
        rrd_path=rrd_path,
        spawn=spawn,
        url=url,
        overwrite=overwrite,
        recording_name=f"ecgrasp {name}",
        blueprint=blueprint_for(arts),
    ) as rec:
        if log is not None:
            from ecgrasp.io.log_reader import open_log

            with open_log(log, **opts.kwargs()) as rgbd_log:
                summary = record(rec, artifacts=arts, frames=rgbd_log.frames(), plan=plan)
                summary.warnings.extend(rgbd_log.warnings)
        else:
            summary = record(rec, artifacts=arts, plan=plan)
    out = summary.to_dict()
    out["log"] = None if log is None else str(log)
    out["rrd"] = None if rrd_path is None else str(rrd_path)
    return out
