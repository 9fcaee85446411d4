"""The objects' part of one frame's segmentation result: their names from the detections,
their points grouped by object, the ones the height cap cuts; and the empty result of a
failed frame."""

from __future__ import annotations

import numpy as np

from ecgrasp.segment.cluster import pixels_by_label
from ecgrasp.segment.naming import Naming, NamingParams, name_objects
from ecgrasp.segment.params import SegmentParams
from ecgrasp.segment.result import SegmentResult


def empty_result(
    shape: tuple[int, int],
    status: str,
    reason: str | None,
    timings: dict[str, float],
    *,
    plane: np.ndarray | None = None,
) -> SegmentResult:
    return SegmentResult(
        status=status,
        reason=reason,
        plane_camera=np.full(4, np.nan) if plane is None else plane,
        T_table_from_camera=np.full((4, 4), np.nan),
        T_base_from_table=None,
        workspace_table_m=np.full(4, np.nan),
        labels=np.zeros(shape, dtype=np.int32),
        ids=np.zeros(0, np.int32),
        sources=np.zeros(0, dtype="<U9"),
        object_labels=np.zeros(0, dtype="<U1"),
        scores=np.zeros(0, np.float32),
        point_counts=np.zeros(0, np.int32),
        detection_index=np.zeros(0, np.int32),
        points_table_m=np.zeros((0, 3), np.float32),
        point_object_id=np.zeros(0, np.int32),
        timings_ms=timings,
    )


def _clipped_objects(
    labels: np.ndarray,
    pts_table: np.ndarray,
    valid: np.ndarray,
    height_max_m: float,
    *,
    cell_m: float = 0.01,
    min_points: int = 3,
) -> np.ndarray:
    """(K,) int32 ids of the objects that ``height_max_m`` cuts: at least ``min_points``
    readings above the cap stand over the object's footprint (on ``cell_m`` cells of the
    table plane holding its points): the object goes on upwards. A taller neighbour's
    readings stand over its own footprint."""
    z = pts_table[..., 2]
    with np.errstate(invalid="ignore"):
        above = valid & (z > height_max_m) & (labels == 0)
    if not above.any() or not labels.any():
        return np.zeros(0, np.int32)
    obj = labels > 0
    xo, yo = pts_table[..., 0][obj], pts_table[..., 1][obj]
    x0, y0 = float(xo.min()), float(yo.min())
    nx = int((float(xo.max()) - x0) / cell_m) + 1
    ny = int((float(yo.max()) - y0) / cell_m) + 1
    grid = np.zeros((ny, nx), dtype=np.int32)
    grid[((yo - y0) / cell_m).astype(np.int64), ((xo - x0) / cell_m).astype(np.int64)] = labels[obj]
    xa = (pts_table[..., 0][above] - x0) / cell_m
    ya = (pts_table[..., 1][above] - y0) / cell_m
    inside = (xa >= 0) & (xa < nx) & (ya >= 0) & (ya < ny)
    hits = grid[ya[inside].astype(np.int64), xa[inside].astype(np.int64)]
    counts = np.bincount(hits, minlength=int(labels.max()) + 1)
    counts[0] = 0
    return np.flatnonzero(counts >= min_points).astype(np.int32)


def object_names(
    labels: np.ndarray,
    n: int,
    boxes_xyxy_px: np.ndarray | None,
    box_labels: np.ndarray | None,
    box_scores: np.ndarray | None,
    pts_table: np.ndarray,
    p: SegmentParams,
) -> tuple[Naming | None, list[str], list[str], list[float], list[int]]:
    """What names the objects 1..n: (the naming or None without boxes, each object's source,
    label, score and detection row). The detections name the objects they agree with
    (``naming.py``); the rest are dropped, each with its reason."""
    sources, names = ["clustered"] * n, ["unknown"] * n
    scores, det_index = [float("nan")] * n, [-1] * n
    if boxes_xyxy_px is None:
        return None, sources, names, scores, det_index
    boxes = np.asarray(boxes_xyxy_px, dtype=np.float64).reshape(-1, 4)
    d = len(boxes)
    box_names = np.full(d, "unknown") if box_labels is None else np.asarray(box_labels).astype(str)
    box_sc = np.full(d, np.nan) if box_scores is None else np.asarray(box_scores, np.float64)
    naming = name_objects(
        labels,
        n,
        boxes,
        box_names,
        box_sc,
        xy_table_m=pts_table[..., :2],
        params=NamingParams(min_iou=p.name_min_iou, min_inside=p.name_min_inside),
    )
    for i in np.flatnonzero(naming.object_detection >= 0).tolist():
        row = int(naming.object_detection[i])
        sources[i] = "detected"
        names[i] = str(box_names[row])
        scores[i] = float(box_sc[row])
        det_index[i] = row
    return naming, sources, names, scores, det_index


def objects_result(
    labels: np.ndarray,
    n: int,
    names_of: tuple[Naming | None, list[str], list[str], list[float], list[int]],
    pts_table: np.ndarray,
    valid: np.ndarray,
    p: SegmentParams,
    *,
    timings: dict[str, float],
) -> SegmentResult:
    """The objects' part of the result: labels, ids, names, their points grouped by object
    (the frame's geometry is filled in by the caller)."""
    naming, sources, names, scores, det_index = names_of
    order_pix, _ = pixels_by_label(labels, n)
    point_object_id = labels.ravel()[order_pix].astype(np.int32, copy=False)
    points_obj = np.empty((len(order_pix), 3), dtype=np.float32)
    for k in range(3):
        points_obj[:, k] = pts_table[..., k].ravel().take(order_pix)
    counts = np.bincount(point_object_id, minlength=1 + n)[1:].astype(np.int32)
    return SegmentResult(
        status="ok",
        reason=None,
        plane_camera=np.full(4, np.nan),
        T_table_from_camera=np.full((4, 4), np.nan),
        T_base_from_table=None,
        workspace_table_m=np.full(4, np.nan),
        labels=labels,
        ids=np.arange(1, n + 1, dtype=np.int32),
        sources=np.asarray(sources, dtype=str) if sources else np.zeros(0, dtype="<U9"),
        object_labels=np.asarray(names, dtype=str) if names else np.zeros(0, dtype="<U1"),
        scores=np.asarray(scores, dtype=np.float32),
        point_counts=counts[:n],
        detection_index=np.asarray(det_index, dtype=np.int32),
        points_table_m=points_obj,
        point_object_id=point_object_id,
        clipped_ids=_clipped_objects(labels, pts_table, valid, p.height_max_m),
        timings_ms=timings,
        naming=naming,
    )
