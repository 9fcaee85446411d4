"""Stage ``detect``: a log → a detections artifact (+ ``foxglove.ImageAnnotations`` display).

Per frame the artifact holds (contract item 3, ``docs/artifacts.md``):

- table ``detections``: ``box_xyxy_px`` float32 (N, 4) colour-image pixels ``(x0, y0, x1, y1)``,
  ``label`` str, ``coco_id`` int32, ``score`` float32 (zero-length columns when none);
- meta: ``image_width``, ``image_height``, ``status`` ("ok"), ``reason`` (why the table ROI fell
  back to the full frame, else None), ``roi`` (mode used), ``crops_xyxy_px``,
  ``camera_frame_id``, ``timings_ms`` (``detect``, ``roi``, ``total``).

Display channel ``/ecgrasp/detect/annotations`` (``foxglove.ImageAnnotations``): each box as a
closed line loop and a text label, stamped with the frame's time.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ecgrasp.content_seed import frame_rng
from ecgrasp.errors import ConfigError
from ecgrasp.io.artifact import Artifact, ArtifactFrame, DisplayMessage, write_artifact
from ecgrasp.io.atomic import check_output_path
from ecgrasp.io.provenance import input_record, tool_version
from ecgrasp.stages.frame_selection import frames_in, wanted_frames
from ecgrasp.stats import sorted_unique

STAGE = "detect"
# COCO classes dropped by default: the table itself is no object to move or grasp, and its box
# (often the whole frame) would hand the segment stage every point left over.
DEFAULT_EXCLUDE: tuple[str, ...] = ("dining table", "bench")
ANNOTATION_TOPIC = "/ecgrasp/detect/annotations"

_POINT2 = {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}}}
_COLOR = {
    "type": "object",
    "properties": {k: {"type": "number"} for k in ("r", "g", "b", "a")},
}
_TIME = {
    "type": "object",
    "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}},
}
IMAGE_ANNOTATIONS_SCHEMA: dict[str, Any] = {
    "title": "foxglove.ImageAnnotations",
    "description": "Array of annotations for a 2D image",
    "type": "object",
    "properties": {
        "circles": {"type": "array", "items": {"type": "object"}},
        "points": {
            "type": "array",
            "items": {
                "type": "object",
                "properties": {
                    "timestamp": _TIME,
                    "type": {"type": "integer", "description": "1 points, 2 line loop, ..."},
                    "points": {"type": "array", "items": _POINT2},
                    "outline_color": _COLOR,
                    "outline_colors": {"type": "array", "items": _COLOR},
                    "fill_color": _COLOR,
                    "thickness": {"type": "number"},
                },
            },
        },
        "texts": {
            "type": "array",
            "items": {
                "type": "object",
                "properties": {
                    "timestamp": _TIME,
                    "position": _POINT2,
                    "text": {"type": "string"},
                    "font_size": {"type": "number"},
                    "text_color": _COLOR,
                    "background_color": _COLOR,
                },
            },
        },
    },
}
_LINE_LOOP = 2


def parse_classes(spec: str | None) -> list[str] | None:
    """``"apple, cup"`` → ``["apple", "cup"]``; None/empty → None (every class)."""
    if spec is None or not spec.strip():
        return None
    names = [s.strip() for s in spec.split(",") if s.strip()]
    if not names:
        raise ConfigError(f"--classes {spec!r}: expected class names like apple,cup")
    return names


def _color(i: int) -> dict[str, float]:
    # a fixed palette by class, so one class keeps its colour across frames
    palette = [
        (0.90, 0.30, 0.20),
        (0.20, 0.60, 0.90),
        (0.30, 0.80, 0.30),
        (0.95, 0.75, 0.10),
        (0.70, 0.40, 0.90),
        (0.10, 0.80, 0.80),
    ]
    r, g, b = palette[i % len(palette)]
    return {"r": r, "g": g, "b": b, "a": 1.0}


def image_annotations(dets: Any, *, log_time_ns: int) -> dict[str, Any]:
    """``foxglove.ImageAnnotations`` payload of one frame's detections."""
    stamp = {"sec": int(log_time_ns // 1_000_000_000), "nsec": int(log_time_ns % 1_000_000_000)}
    points, texts = [], []
    for box, label, cid, score in zip(
        dets.boxes_xyxy_px, dets.labels, dets.coco_ids, dets.scores, strict=True
    ):
        x0, y0, x1, y1 = (float(v) for v in box)
        col = _color(int(cid) if cid >= 0 else abs(hash(str(label))))
        points.append(
            {
                "timestamp": stamp,
                "type": _LINE_LOOP,
                "points": [
                    {"x": x0, "y": y0},
                    {"x": x1, "y": y0},
                    {"x": x1, "y": y1},
                    {"x": x0, "y": y1},
                ],
                "outline_color": col,
                "outline_colors": [],
                "fill_color": {"r": 0.0, "g": 0.0, "b": 0.0, "a": 0.0},
                "thickness": 2.0,
            }
        )
        texts.append(
            {
                "timestamp": stamp,
                "position": {"x": x0, "y": max(y0 - 2.0, 0.0)},
                "text": f"{label} {float(score):.2f}",
                "font_size": 12.0,
                "text_color": {"r": 1.0, "g": 1.0, "b": 1.0, "a": 1.0},
                "background_color": {**col, "a": 0.7},
            }
        )
    return {"circles": [], "points": points, "texts": texts}


def resolve_class_ids(
    detector: Any, *, classes: Sequence[str] | None = None, exclude: Sequence[str] = DEFAULT_EXCLUDE
) -> np.ndarray | None:
    """Class indices to keep: ``classes`` (default all) minus ``exclude``; None = all.

    Names match the detector's classes case-insensitively (``Cup`` is ``cup``). Unknown names
    raise DetectorError naming them, except the names of the default exclusion, which weights
    without those classes (fine-tuned ones) skip quietly.
    """
    from ecgrasp.detect.labels import label_key

    class_ids = detector.class_ids_of(classes) if classes else None
    known = {label_key(n) for n in detector.class_names}
    drop = (
        [n for n in exclude if label_key(n) in known]
        if tuple(label_key(n) for n in exclude) == DEFAULT_EXCLUDE
        else list(exclude)
    )
    if drop:
        keep_ids = class_ids if class_ids is not None else np.arange(1, len(detector.class_names))
        kept = sorted_unique(np.asarray(keep_ids))
        class_ids = kept[~np.isin(kept, np.asarray(detector.class_ids_of(drop)))]
    return class_ids


def run_detect(
    log_path: str | os.PathLike,
    output: str | os.PathLike,
    *,
    classes: Sequence[str] | None = None,
    exclude: Sequence[str] = DEFAULT_EXCLUDE,
    score_threshold: float = 0.4,
    iou_threshold: float = 0.5,
    roi: str = "table",
    backend: str = "onnxruntime",
    weights: str | os.PathLike | None = None,
    frames: Sequence[int] | None = None,
    seed: int = 0,
    num_threads: int | None = None,
    overwrite: bool = False,
    color_topic: str | None = None,
    depth_topic: str | None = None,
    info_topic: str | None = None,
    on_frame: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Detect objects in every colour frame of a log and write the detections artifact.

    Parameters
    ----------
    log_path : path-like
        A log :func:`ecgrasp.io.log_reader.open_log` reads.
    output : path-like
        ``.mcap`` or ``.npz`` artifact to write (atomically).
    classes : sequence of str, optional
        Keep only these class names (default: all).
    exclude : sequence of str
        Drop these class names (default ``("dining table", "bench")``; applied after ``classes``).
    score_threshold, iou_threshold : float
        Minimum score; per-class NMS IoU.
    roi : {"table", "full", "tiles"}
        See :mod:`ecgrasp.detect.roi`; ``table`` falls back to the full frame (and says so in
        the frame's ``reason``) when no table plane is found.
    backend : {"onnxruntime", "opencv", "torch"}
    weights : path-like, optional
        Default: the shipped COCO model; a weights file, or an ``.onnx`` (ONNX backends).
    frames : sequence of int, optional
        0-based frames to process (default: all).
    seed : int
        RANSAC seed of the table ROI, mixed with a hash of each frame's depth
        (:func:`ecgrasp.content_seed.frame_rng`).
    num_threads : int, optional
        CPU threads of the backend.
    on_frame : callable, optional
        Called with each frame's summary dict (progress display).

    Returns
    -------
    dict
        ``output``, ``frames`` (per frame: index, log_time_ns, detections (their number),
        labels, scores, boxes (:func:`detections_summary`), roi, reason, timings_ms), ``weights``
        and ``backend``.
    """
    from ecgrasp.detect.detector import load_detector
    from ecgrasp.detect.roi import ROI_MODES
    from ecgrasp.io.log_reader import open_log

    if roi not in ROI_MODES:
        raise ConfigError(f"--roi {roi!r}: choose one of {', '.join(ROI_MODES)}")
    if not 0.0 <= score_threshold <= 1.0:
        raise ConfigError(f"--score {score_threshold}: expected a score in [0, 1]")
    out_path = check_output_path(output, overwrite=overwrite)
    detector = load_detector(weights, backend=backend, num_threads=num_threads)
    class_ids = resolve_class_ids(detector, classes=classes, exclude=exclude)
    log_p = Path(log_path)
    records: list[ArtifactFrame] = []
    display: list[DisplayMessage] = []
    summary: list[dict[str, Any]] = []
    with open_log(
        log_p, color_topic=color_topic, depth_topic=depth_topic, info_topic=info_topic
    ) as log:
        info = log.describe()
        wanted = wanted_frames(frames, info.frame_count, log_path=log_p)
        for fr in frames_in(log, wanted):
            record, message, s = detect_frame(
                detector,
                fr,
                roi=roi,
                score_threshold=score_threshold,
                iou_threshold=iou_threshold,
                class_ids=class_ids,
                seed=seed,
            )
            records.append(record)
            display.append(message)
            summary.append(s)
            if on_frame is not None:
                on_frame(s)
    provenance = {
        "tool": "ecgrasp",
        "version": tool_version(),
        "stage": STAGE,
        "parameters": {
            "classes": list(classes) if classes else None,
            "exclude": list(exclude),
            "score_threshold": score_threshold,
            "iou_threshold": iou_threshold,
            "roi": roi,
            "backend": backend,
            "weights": str(detector.weights_path),
            "weights_sha256": detector.weights_sha256,
            "frames": None if frames is None else list(frames),
            "seed": seed,
        },
        "input": input_record(log_p),
        "source_frames": [r.log_time_ns for r in records],
    }
    write_artifact(
        out_path,
        Artifact(stage=STAGE, provenance=provenance, frames=records),
        overwrite=overwrite,
        display=display,
    )
    return {
        "output": str(out_path),
        "frame_count": len(records),
        "backend": backend,
        "roi": roi,
        "weights": str(detector.weights_path),
        "frames": summary,
    }


def detect_frame(
    detector: Any,
    fr: Any,
    *,
    roi: str = "table",
    score_threshold: float = 0.4,
    iou_threshold: float = 0.5,
    class_ids: Sequence[int] | None = None,
    seed: int = 0,
    plane_camera: np.ndarray | None = None,
) -> tuple[ArtifactFrame, DisplayMessage, dict[str, Any]]:
    """Detect in one :class:`~ecgrasp.camera.RGBDFrame`: its artifact record, its
    ``foxglove.ImageAnnotations`` message and its summary dict. ``plane_camera``: the table
    plane when it is already fitted; else ``--roi table`` fits it as the segmentation does
    (``segment.table_stage.fit_frame_plane``, default parameters, the same seed), so that
    ``ecgrasp detect`` crops as ``ecgrasp place`` does."""
    from ecgrasp.detect.roi import detect_with_roi

    t0 = time.perf_counter()
    if roi == "table" and plane_camera is None and getattr(fr, "depth_m", None) is not None:
        from ecgrasp.stages.table_plane import frame_plane

        fit = frame_plane(fr, seed=seed)
        plane_camera = fit.plane if fit.status == "ok" else None
    dets, roi_info = detect_with_roi(
        detector,
        fr.color_rgb,
        mode=roi,
        depth_m=fr.depth_m,
        intrinsics=fr.intrinsics,
        score_threshold=score_threshold,
        iou_threshold=iou_threshold,
        class_ids=class_ids,
        rng=frame_rng(seed, fr.depth_m),
        plane_camera=plane_camera,
    )
    total_ms = round((time.perf_counter() - t0) * 1000, 3)
    h, w = fr.color_rgb.shape[:2]
    meta = {
        "image_width": int(w),
        "image_height": int(h),
        "status": "ok",
        "reason": roi_info["reason"],
        "roi": roi_info["roi"],
        "crops_xyxy_px": roi_info["crops_xyxy_px"],
        "camera_frame_id": fr.camera_frame_id,
        "timings_ms": {"total": total_ms},
    }
    record = ArtifactFrame(
        index=fr.index,
        log_time_ns=fr.log_time_ns,
        meta=meta,
        tables={"detections": dets.to_table()},
    )
    message = DisplayMessage(
        topic=ANNOTATION_TOPIC,
        schema_name="foxglove.ImageAnnotations",
        schema=IMAGE_ANNOTATIONS_SCHEMA,
        log_time_ns=fr.log_time_ns,
        payload=image_annotations(dets, log_time_ns=fr.log_time_ns),
    )
    summary = {
        "index": fr.index,
        "log_time_ns": fr.log_time_ns,
        "detections": len(dets),
        "labels": [str(x) for x in dets.labels],
        "scores": [round(float(x), 4) for x in dets.scores],
        "boxes": detections_summary(dets),
        "roi": roi_info["roi"],
        "reason": roi_info["reason"],
        "timings_ms": meta["timings_ms"],
    }
    return record, message, summary


def detections_summary(dets: Any) -> list[dict[str, Any]]:
    """JSON-ready list of one image's detections, by decreasing score (``detect --json``).

    Each: ``label`` (class name), ``coco_id`` (COCO category id, -1 for a fine-tuned class not in
    COCO), ``score`` (4 decimals), ``box_xyxy_px`` (``[x0, y0, x1, y1]`` colour-image pixels,
    0.1 px), the artifact's ``detections`` row.
    """
    return [
        {
            "label": str(label),
            "coco_id": int(cid),
            "score": round(float(s), 4),
            "box_xyxy_px": [round(float(v), 1) for v in b],
        }
        for b, label, cid, s in zip(
            dets.boxes_xyxy_px, dets.labels, dets.coco_ids, np.asarray(dets.scores), strict=True
        )
    ]
