"""Stage ``segment``: a log (+ optional detections artifact) → a segment artifact.

Per frame the artifact holds (see ``docs/perception.md``):

- meta: ``status`` ("ok"/"failed"), ``reason``, ``plane_camera`` [nx, ny, nz, d],
  ``T_table_from_camera``, ``T_base_from_table`` (or None), ``workspace_table_m`` (the
  default: the bounding box of ``workspace_polygon_table_m``, the board shrunk by 1 cm, (K, 2)
  or None when ``--workspace`` gave a rectangle),
  ``table_hull_table_m``, ``plane_inliers``, ``plane_rms_m``, ``height_min_m``,
  ``intrinsics``, ``camera_frame_id``, ``source_log``, ``detections``, ``timings_ms``;
- table ``objects``: ``id`` int32, ``label`` str, ``score`` float32, ``source`` str,
  ``point_count`` int32, ``detection_index`` int32 (-1 = clustered);
- meta ``board_outline_table_m`` (K, 2) (the support surface's outline, table frame) and
  ``board_extent_table_m`` [xmin, ymin, xmax, ymax] (its largest axis-aligned rectangle); table
  ``rejected`` (clusters that are no objects: they do not stand on the board, or a reject
  pass of the size filter dropped them): ``id`` int32, ``reason`` str, ``rule`` str
  (the reject pass's name, e.g. ``reject_hanging``, ``reject_small``), ``low_m``/``top_m`` float32,
  ``point_count`` int32; table ``rejected_points``:
  ``rejected_id`` int32, ``point_table_m`` (R, 3) float32;
- table ``detections`` (with detections): one row per detection, in the detections frame's
  order: ``detection_index`` int32, ``box_xyxy_px`` (D, 4) float32 (depth-image pixels),
  ``label`` str, ``score`` float32, ``object_id`` int32 (the object it names, -1 = dropped),
  ``reason`` str, ``iou`` float32, ``size_m`` float32 (see ``ecgrasp/segment/naming.py``);
- arrays ``labels`` (H, W) int32, ``points_table_m`` (M, 3) float32 (every object's points in
  the table frame, in id order), ``point_object_id`` (M,) int32 and ``depth_mm`` (H, W)
  uint16 (the frame's depth in whole millimetres, 0 = no reading: what the fit reads to judge
  a ball hidden in part, ``fit/hidden_ball.py``).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from ecgrasp.camera import depth_mm_of
from ecgrasp.content_seed import frame_rng
from ecgrasp.errors import ArtifactError, ConfigError
from ecgrasp.io.artifact import Artifact, ArtifactFrame, read_artifact, write_artifact
from ecgrasp.io.atomic import check_output_path
from ecgrasp.io.provenance import input_record, tool_version
from ecgrasp.segment.naming import unmatched
from ecgrasp.segment.params import SegmentParams
from ecgrasp.segment.result import SegmentResult
from ecgrasp.segment.segmenter import Geometry, name_geometry, segment_geometry
from ecgrasp.stages.frame_selection import frames_in, wanted_frames

STAGE = "segment"


def parse_frame_spec(spec: str | None) -> list[int] | None:
    """``"0,2,5-7"`` → ``[0, 2, 5, 6, 7]``; ``None``/empty → ``None`` (every frame).

    Raises :class:`ConfigError` for anything else.
    """
    if spec is None or not spec.strip():
        return None
    out: set[int] = set()
    for part in spec.split(","):
        part = part.strip()
        try:
            if "-" in part:
                a, b = (int(x) for x in part.split("-", 1))
                if a < 0 or b < a:
                    raise ValueError
                out.update(range(a, b + 1))
            else:
                k = int(part)
                if k < 0:
                    raise ValueError
                out.add(k)
        except ValueError:
            raise ConfigError(
                f"--frames {spec!r}: expected frame indices and ranges like 0,2,5-7 "
                f"(0-based), got {part!r}"
            ) from None
    return sorted(out)


def _list(a: np.ndarray | None) -> list | None:
    return None if a is None else np.asarray(a, dtype=np.float64).tolist()


def _finite_or_none(a: np.ndarray | None) -> list | None:
    if a is None:
        return None
    a = np.asarray(a, dtype=np.float64)
    return a.tolist() if np.isfinite(a).all() else None


def result_to_frame(
    res: SegmentResult,
    *,
    index: int,
    log_time_ns: int,
    intrinsics: dict[str, Any],
    camera_frame_id: str,
    source_log: str,
    n_detections: int | None,
    depth_m: np.ndarray | None = None,
) -> ArtifactFrame:
    """The artifact record of one :class:`SegmentResult`; with the frame's ``depth_m`` (H, W)
    float, metres, its ``depth_mm`` array too (what the fit's look at balls hidden in part
    reads: ``stages/fit.py``)."""
    meta = {
        "status": res.status,
        "reason": res.reason,
        "plane_camera": _finite_or_none(res.plane_camera),
        "T_table_from_camera": _finite_or_none(res.T_table_from_camera),
        "T_base_from_table": _finite_or_none(res.T_base_from_table),
        "workspace_table_m": _finite_or_none(res.workspace_table_m),
        "workspace_polygon_table_m": _list(res.workspace_polygon_table_m),
        "table_hull_table_m": _list(res.table_hull_table_m),
        "plane_inliers": int(res.plane_inliers),
        "plane_rms_m": float(res.plane_rms_m) if np.isfinite(res.plane_rms_m) else None,
        "height_min_m": float(res.height_min_m) if np.isfinite(res.height_min_m) else None,
        "image_width": int(res.labels.shape[1]),
        "image_height": int(res.labels.shape[0]),
        "intrinsics": intrinsics,
        "camera_frame_id": camera_frame_id,
        "source_log": source_log,
        "detections": n_detections,
        "timings_ms": dict(res.timings_ms),
        "board_outline_table_m": None if res.board is None else _list(res.board.outline_m),
        "board_extent_table_m": None if res.board is None else _list(res.board.extent_m),
    }
    table = {
        "id": res.ids.astype(np.int32),
        "label": res.object_labels.astype(str),
        "score": res.scores.astype(np.float32),
        "source": res.sources.astype(str),
        "point_count": res.point_counts.astype(np.int32),
        "detection_index": res.detection_index.astype(np.int32),
    }
    arrays = {
        "labels": res.labels.astype(np.int32),
        "points_table_m": res.points_table_m.astype(np.float32),
        "point_object_id": res.point_object_id.astype(np.int32),
    }
    if depth_m is not None:
        arrays["depth_mm"] = depth_mm_of(depth_m)
    tables = {"objects": table}
    rej = res.rejected
    if rej is not None:
        tables["rejected"] = {
            "id": np.arange(1, len(rej.reasons) + 1, dtype=np.int32),
            "reason": np.asarray(rej.reasons).astype(str),
            "rule": np.asarray(
                rej.rules if len(rej.rules) == len(rej.reasons) else [""] * len(rej.reasons)
            ).astype(str),
            "low_m": np.asarray(rej.low_m, dtype=np.float32),
            "top_m": np.asarray(rej.top_m, dtype=np.float32),
            "point_count": np.bincount(rej.point_id, minlength=len(rej.reasons) + 1)[1:].astype(
                np.int32
            ),
        }
        tables["rejected_points"] = {
            "rejected_id": rej.point_id.astype(np.int32),
            "point_table_m": rej.points_table_m.astype(np.float32).reshape(-1, 3),
        }
    if res.naming is not None:
        nm = res.naming
        tables["detections"] = {
            "detection_index": np.arange(len(nm.detection_object_id), dtype=np.int32),
            "box_xyxy_px": nm.boxes_xyxy_px.astype(np.float32).reshape(-1, 4),
            "label": nm.labels.astype(str),
            "score": nm.scores.astype(np.float32),
            "object_id": nm.detection_object_id.astype(np.int32),
            "reason": nm.detection_reason.astype(str),
            "iou": nm.detection_iou.astype(np.float32),
            "size_m": nm.detection_size_m.astype(np.float32),
        }
    return ArtifactFrame(
        index=index, log_time_ns=log_time_ns, meta=meta, tables=tables, arrays=arrays
    )


def _detections_by_frame(path: str | os.PathLike) -> dict[int, ArtifactFrame]:
    art = read_artifact(path, expect_stage="detect")
    return {fr.index: fr for fr in art.frames}


def _boxes_for(det: ArtifactFrame, width: int, height: int):
    tab = det.tables.get("detections", {})
    boxes = np.asarray(tab.get("box_xyxy_px", np.zeros((0, 4))), dtype=np.float64).reshape(-1, 4)
    labels = np.asarray(tab.get("label", np.zeros(0, dtype=str))).astype(str)
    scores = np.asarray(tab.get("score", np.full(len(boxes), np.nan)), dtype=np.float64)
    if not (len(labels) == len(scores) == len(boxes)):
        raise ArtifactError(
            f"detections of frame {det.index} have {len(boxes)} boxes, {len(labels)} labels "
            f"and {len(scores)} scores; re-run ecgrasp detect"
        )
    iw = int(det.meta.get("image_width") or width)
    ih = int(det.meta.get("image_height") or height)
    if (iw, ih) != (width, height) and len(boxes):
        # the detector saw the colour image at another size: scale its boxes to the depth grid
        boxes = boxes * np.array([width / iw, height / ih, width / iw, height / ih])
    return boxes, labels, scores


def run_segment(
    log_path: str | os.PathLike,
    output: str | os.PathLike,
    *,
    detections_path: str | os.PathLike | None = None,
    frames: Sequence[int] | None = None,
    params: SegmentParams | None = None,
    seed: int = 0,
    overwrite: bool = False,
    color_topic: str | None = None,
    depth_topic: str | None = None,
    info_topic: str | None = None,
    extrinsics_path: str | os.PathLike | None = None,
    intrinsics=None,
) -> dict[str, Any]:
    """Segment the frames of a log and write the segment artifact.

    Parameters
    ----------
    log_path : path-like
        A log :func:`ecgrasp.io.log_reader.open_log` reads.
    output : path-like
        ``.mcap`` or ``.npz`` artifact to write (atomically).
    detections_path : path-like, optional
        A ``detect`` artifact; its frames are matched by frame index.
    frames : sequence of int, optional
        0-based frame indices to process (default: all).
    params : SegmentParams, optional
    seed : int
        RANSAC seed, mixed with a hash of each frame's depth
        (:func:`ecgrasp.content_seed.frame_rng`): one frame gives one result wherever it is in
        the log.

    Returns
    -------
    dict
        Summary: output path, frame count, per frame index/status/reason/object counts and
        ``timings_ms``.

    Raises
    ------
    LogReadError, ArtifactError, ConfigError
        Bad input (before any output is written).
    """
    from ecgrasp.io.log_reader import open_log

    params = params or SegmentParams()
    out_path = check_output_path(output, overwrite=overwrite)
    dets = _detections_by_frame(detections_path) if detections_path is not None else None
    log_p = Path(log_path)
    records: list[ArtifactFrame] = []
    summary_frames: list[dict[str, Any]] = []
    missing_det: list[int] = []
    with open_log(
        log_p,
        color_topic=color_topic,
        depth_topic=depth_topic,
        info_topic=info_topic,
        extrinsics_path=extrinsics_path,
        intrinsics=intrinsics,
    ) as log:
        info = log.describe()
        wanted = wanted_frames(frames, info.frame_count, log_path=log_p)
        for fr in frames_in(log, wanted):
            det = dets.get(fr.index) if dets is not None else None
            if dets is not None and det is None:
                missing_det.append(fr.index)
            record, s = segment_log_frame(
                fr,
                det,
                params=params,
                seed=seed,
                source_log=str(log_p),
            )
            records.append(record)
            summary_frames.append(s)
        warnings = list(log.warnings)
    warnings += [
        w for s in summary_frames if (w := clipped_warning(s, params.height_max_m)) is not None
    ]
    if missing_det:
        warnings.append(
            f"{detections_path} has no detections for frame(s) "
            f"{', '.join(str(k) for k in missing_det[:10])}"
            f"{' ...' if len(missing_det) > 10 else ''}; those frames were only clustered"
        )
    if not records:
        raise ConfigError(f"{log_p}: no frames to segment (the log has {info.frame_count})")
    provenance = {
        "tool": "ecgrasp",
        "version": tool_version(),
        "stage": STAGE,
        "parameters": {
            **{k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(params).items()},
            "seed": seed,
            "frames": None if frames is None else list(frames),
            "detections": None if detections_path is None else str(detections_path),
        },
        "input": input_record(log_p),
        "source_frames": [r.log_time_ns for r in records],
    }
    write_artifact(
        out_path,
        Artifact(stage=STAGE, provenance=provenance, frames=records),
        overwrite=overwrite,
    )
    return {
        "output": str(out_path),
        "stage": STAGE,
        "frames": len(records),
        "failed": sum(1 for f in summary_frames if f["status"] != "ok"),
        "per_frame": summary_frames,
        "warnings": warnings,
    }


def segment_log_frame(
    fr: Any,
    detections: ArtifactFrame | None,
    *,
    params: SegmentParams,
    seed: int = 0,
    source_log: str = "",
    plane_fit: Any = None,
) -> tuple[ArtifactFrame, dict[str, Any]]:
    """Segment one :class:`~ecgrasp.camera.RGBDFrame` (with its detections record, if any;
    ``plane_fit``: its table plane when already fitted,
    :func:`ecgrasp.stages.table_plane.frame_plane`).

    Returns the segment-artifact record and the frame's summary dict. The two halves,
    :func:`segment_log_geometry` and :func:`name_log_frame`, let the detections be found while
    the geometry runs.
    """
    geometry = segment_log_geometry(fr, params=params, seed=seed, plane_fit=plane_fit)
    return name_log_frame(geometry, fr, detections, source_log=source_log)


def segment_log_geometry(
    fr: Any, *, params: SegmentParams, seed: int = 0, plane_fit: Any = None
) -> Geometry:
    """The frame's objects as the geometry finds them (:func:`segment_log_frame`'s first half;
    the arguments are its own)."""
    h, w = fr.depth_m.shape
    # the colour image is registered to the depth image (RGBDFrame); it splits touching objects
    rgb = getattr(fr, "color_rgb", None)
    if rgb is not None and np.shape(rgb)[:2] != (h, w):
        rgb = None
    return segment_geometry(
        fr.depth_m,
        fr.intrinsics,
        T_base_from_camera=fr.T_base_from_camera,
        params=params,
        rng=frame_rng(seed, fr.depth_m),
        rgb=rgb,
        plane_fit=plane_fit,
    )


def name_log_frame(
    geometry: Geometry, fr: Any, detections: ArtifactFrame | None, *, source_log: str = ""
) -> tuple[ArtifactFrame, dict[str, Any]]:
    """The segment-artifact record and summary of the frame ``fr`` whose geometry is
    ``geometry`` (:func:`segment_log_geometry`), its objects named by ``detections``."""
    h, w = fr.depth_m.shape
    boxes = labels = scores = None
    n_det = None
    if detections is not None:
        boxes, labels, scores = _boxes_for(detections, w, h)
        n_det = len(boxes)
    res = name_geometry(geometry, boxes, labels, scores)
    # the segmentation's own time (the geometry and the naming, not what ran between them)
    res.timings_ms["stage_total"] = round(res.timings_ms["total"], 3)
    if boxes is not None and res.naming is None:
        # a failed frame has no objects to name: every detection is dropped, with why
        res.naming = unmatched(boxes, labels, scores, reason=f"frame failed: {res.reason}")
    record = result_to_frame(
        res,
        index=fr.index,
        log_time_ns=fr.log_time_ns,
        intrinsics=fr.intrinsics.to_dict(),
        camera_frame_id=fr.camera_frame_id,
        source_log=source_log,
        n_detections=n_det,
        depth_m=fr.depth_m,
    )
    summary = {
        "index": fr.index,
        "log_time_ns": fr.log_time_ns,
        "status": res.status,
        "reason": res.reason,
        "objects": len(res.ids),
        "detected": int(np.sum(res.sources == "detected")),
        "clustered": int(np.sum(res.sources == "clustered")),
        "detections_dropped": (
            None if res.naming is None else int(np.sum(res.naming.detection_object_id < 0))
        ),
        "clipped_ids": [int(k) for k in res.clipped_ids],
        "timings_ms": dict(res.timings_ms),
    }
    return record, summary


def clipped_warning(summary: dict, height_max_m: float) -> str | None:
    """The warning for a frame whose objects ``segment.height_max_m`` cuts, or None."""
    ids = summary.get("clipped_ids") or []
    if not ids:
        return None
    return (
        f"frame {summary['index']}: object(s) {', '.join(str(k) for k in ids)} go on above "
        f"segment.height_max_m ({height_max_m:g} m) and are cut there (their height reads "
        "as the cap): raise it (`ecgrasp segment --height-max`, or height_max_m in the "
        "config's [segment] section)"
    )
