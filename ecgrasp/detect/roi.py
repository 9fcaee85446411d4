"""Where the detector looks: the whole frame, the table region, or overlapping tiles.

The network sees a 300x300 image: in a 640x480 frame where the table fills a third of the view,
a 6 cm cup shrinks to a dozen network pixels. Two remedies (``ecgrasp detect --roi``):

- ``table``: the table plane in the depth image (the one the segmentation fits, handed in as
  ``plane_camera`` by the stages; else :func:`ecgrasp.segment.plane.fit_table_plane` here),
  take the pixels of the plane's inliers together with every
  point up to ``max_height_m`` above the table whose foot on the plane projects inside the
  table's pixel box, and run the detector on that box plus a margin
  (:func:`table_roi`);
- ``tiles``: a grid of overlapping tiles plus the whole frame, run as one batch; detections that
  touch a tile's inner edge are dropped (the object is cut there, and with the overlap another
  tile or the full frame holds it whole), then everything goes through per-class NMS
  (:func:`tile_boxes`, :func:`merge_detections`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ecgrasp.stats import percentile

ROI_MODES = ("table", "full", "tiles")


@dataclass(frozen=True)
class TableRoi:
    """The table region of a frame.

    Attributes
    ----------
    status : str
        ``"ok"``, or ``"failed"`` when no table plane was found (the caller falls back to the
        whole frame).
    reason : str or None
    box_xyxy_px : tuple of int or None
        ``(x0, y0, x1, y1)``, end exclusive, in colour-image pixels.
    plane_camera : ndarray, (4,) float64
        The fitted plane ``[nx, ny, nz, d]`` in the camera frame (NaN if failed).
    """

    status: str
    reason: str | None
    box_xyxy_px: tuple[int, int, int, int] | None
    plane_camera: np.ndarray


def table_roi(
    depth_m: np.ndarray,
    intrinsics: Any,
    *,
    max_height_m: float = 0.30,
    inlier_threshold_m: float = 0.015,
    margin_frac: float = 0.05,
    min_side_px: int = 64,
    rng: np.random.Generator | int | None = 0,
    plane_camera: np.ndarray | None = None,
) -> TableRoi:
    """The pixel box of the table and what stands on it.

    Parameters
    ----------
    depth_m : ndarray, (H, W) float32
        Registered depth in metres, NaN/0 = no reading.
    intrinsics : CameraIntrinsics
        Of the depth image (= colour image).
    max_height_m : float
        Points up to this height above the plane count as objects on the table.
    inlier_threshold_m : float
        Distance to the plane of a table pixel.
    margin_frac : float
        The box grows by this fraction of its size on every side (clipped to the image).
    min_side_px : int
        A box smaller than this on a side is no table: ``status="failed"``.
    rng : Generator, int or None
        Seeds the RANSAC.
    plane_camera : ndarray, (4,) float, optional
        The table plane ``[nx, ny, nz, d]`` (camera frame, normal towards the camera) when it
        is already fitted (the pipeline fits it once, for this and the segmentation): no
        RANSAC here.
    """
    from ecgrasp.camera import back_project
    from ecgrasp.segment.plane import fit_table_plane, plane_distance

    depth = np.asarray(depth_m, dtype=np.float32)
    h, w = depth.shape
    pts = back_project(depth, intrinsics)
    valid = np.isfinite(pts[..., 2])
    if plane_camera is None:
        fit = fit_table_plane(pts[valid], rng=rng)
        if fit.status != "ok":
            return TableRoi("failed", f"no table plane: {fit.reason}", None, fit.plane)
        plane_camera = fit.plane
    plane = np.asarray(plane_camera, dtype=np.float64)
    dist = np.where(valid, plane_distance(pts, plane), np.nan)
    table = np.abs(dist) < inlier_threshold_m
    if table.sum() < 100:
        return TableRoi("failed", "too few table pixels", None, plane)
    vs, us = np.nonzero(table)
    # robust extent: ignore the 0.5 % farthest inliers each way (stray co-planar pixels)
    # (ecgrasp.stats.percentile: np.percentile's values, without its np.unique, which imports
    # numpy.ma on first use)
    u0, u1 = percentile(us.astype(np.float64), [0.5, 99.5])
    v0, v1 = percentile(vs.astype(np.float64), [0.5, 99.5])
    # objects: above the plane (towards the camera: distance > 0) and below max_height_m,
    # whose foot p - dist * n projects inside the table box.
    above = valid & (dist > inlier_threshold_m) & (dist < max_height_m)
    if above.any():
        p = pts[above].astype(np.float64)
        foot = p - dist[above][:, None] * plane[None, :3]
        z = np.where(foot[:, 2] > 1e-6, foot[:, 2], np.nan)
        fu = intrinsics.fx * foot[:, 0] / z + intrinsics.cx
        fv = intrinsics.fy * foot[:, 1] / z + intrinsics.cy
        inside = (fu >= u0) & (fu <= u1) & (fv >= v0) & (fv <= v1)
        if inside.any():
            av, au = np.nonzero(above)
            u0 = min(u0, au[inside].min())
            u1 = max(u1, au[inside].max())
            v0 = min(v0, av[inside].min())
            v1 = max(v1, av[inside].max())
    mu = margin_frac * (u1 - u0)
    mv = margin_frac * (v1 - v0)
    x0 = int(max(np.floor(u0 - mu), 0))
    y0 = int(max(np.floor(v0 - mv), 0))
    x1 = int(min(np.ceil(u1 + mu) + 1, w))
    y1 = int(min(np.ceil(v1 + mv) + 1, h))
    if x1 - x0 < min_side_px or y1 - y0 < min_side_px:
        return TableRoi("failed", f"table region {x1 - x0}x{y1 - y0} px is too small", None, plane)
    return TableRoi("ok", None, (x0, y0, x1, y1), plane)


def tile_boxes(
    width: int, height: int, *, grid: tuple[int, int] = (2, 2), overlap_frac: float = 0.25
) -> list[tuple[int, int, int, int]]:
    """Overlapping tiles covering a ``width`` x ``height`` image, row-major.

    Each of the ``grid = (columns, rows)`` tiles is ``size = extent / (n - (n - 1) * overlap)``
    wide, so neighbours share ``overlap_frac`` of a tile.
    """
    out = []
    nx, ny = grid

    def spans(extent: int, n: int) -> list[tuple[int, int]]:
        if n == 1:
            return [(0, extent)]
        size = extent / (n - (n - 1) * overlap_frac)
        step = (extent - size) / (n - 1)
        return [(round(i * step), min(round(i * step + size), extent)) for i in range(n)]

    for y0, y1 in spans(height, ny):
        for x0, x1 in spans(width, nx):
            out.append((x0, y0, x1, y1))
    return out


def touches_inner_edge(
    boxes_xyxy_px: np.ndarray,
    tile_xyxy_px: tuple[int, int, int, int],
    *,
    width: int,
    height: int,
    tolerance_px: float = 3.0,
) -> np.ndarray:
    """(N,) bool: the box reaches a side of the tile that is not a side of the image."""
    b = np.asarray(boxes_xyxy_px, dtype=np.float64).reshape(-1, 4)
    x0, y0, x1, y1 = tile_xyxy_px
    hit = np.zeros(len(b), dtype=bool)
    if x0 > 0:
        hit |= b[:, 0] <= x0 + tolerance_px
    if y0 > 0:
        hit |= b[:, 1] <= y0 + tolerance_px
    if x1 < width:
        hit |= b[:, 2] >= x1 - tolerance_px
    if y1 < height:
        hit |= b[:, 3] >= y1 - tolerance_px
    return hit


def merge_detections(
    parts: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]],
    *,
    iou_threshold: float = 0.5,
) -> np.ndarray:
    """Per-class NMS over detections from several crops.

    Parameters
    ----------
    parts : list of (boxes_xyxy_px (N, 4), class_ids (N,), scores (N,), keep (N,) bool)
        Per crop; ``keep`` false drops a row before the NMS.

    Returns
    -------
    ndarray, (K, 2) int64
        ``(part index, row)`` of each kept detection, by decreasing score.
    """
    from ecgrasp.detect.postprocess import batched_nms

    rows = [
        (k, i) for k, (_, _, _, keep) in enumerate(parts) for i in np.flatnonzero(np.asarray(keep))
    ]
    if not rows:
        return np.zeros((0, 2), dtype=np.int64)
    ref = np.array(rows, dtype=np.int64)
    boxes = np.stack([parts[k][0][i] for k, i in rows]).astype(np.float64)
    cls = np.array([parts[k][1][i] for k, i in rows])
    sc = np.array([parts[k][2][i] for k, i in rows], dtype=np.float64)
    keep = batched_nms(boxes, sc, cls, iou_threshold=iou_threshold)
    return ref[keep]


def detect_with_roi(
    detector: Any,
    image_rgb: np.ndarray,
    *,
    mode: str = "table",
    depth_m: np.ndarray | None = None,
    intrinsics: Any = None,
    score_threshold: float = 0.4,
    iou_threshold: float = 0.5,
    class_ids: np.ndarray | None = None,
    tile_grid: tuple[int, int] = (2, 2),
    rng: np.random.Generator | int | None = 0,
    plane_camera: np.ndarray | None = None,
) -> tuple[Any, dict[str, Any]]:
    """Run ``detector`` on one frame with a region-of-interest strategy.

    Parameters
    ----------
    detector : Detector
        From :func:`ecgrasp.detect.detector.load_detector`.
    image_rgb : ndarray, (H, W, 3) uint8
    mode : {"table", "full", "tiles"}
        ``table`` needs ``depth_m`` and ``intrinsics``; when the table is not found it falls
        back to the whole frame and says so in the returned info.
    depth_m, intrinsics
        The registered depth (H, W) float32 metres and its CameraIntrinsics.
    score_threshold, iou_threshold, class_ids
        As :meth:`Detector.detect`.
    plane_camera : ndarray, (4,) float, optional
        ``table``: the table plane when it is already fitted (:func:`table_roi`).

    Returns
    -------
    detections : Detections
        Boxes in pixels of the whole image.
    info : dict
        ``roi`` (the mode used), ``crops_xyxy_px`` (list of boxes run), ``status`` ("ok" or
        "fallback") and ``reason``.
    """
    from ecgrasp.detect.detector import Detections
    from ecgrasp.errors import DetectorError

    if mode not in ROI_MODES:
        raise DetectorError(f"unknown roi {mode!r}; choose one of {', '.join(ROI_MODES)}")
    h, w = np.asarray(image_rgb).shape[:2]
    kw = {
        "score_threshold": score_threshold,
        "iou_threshold": iou_threshold,
        "class_ids": class_ids,
    }
    if mode == "full":
        return detector.detect(image_rgb, **kw), _info("full", [None], w, h)
    if mode == "table":
        if depth_m is None or intrinsics is None:
            dets = detector.detect(image_rgb, **kw)
            return dets, _info("full", [None], w, h, "fallback", "no depth image for --roi table")
        roi = table_roi(depth_m, intrinsics, rng=rng, plane_camera=plane_camera)
        if roi.status != "ok":
            dets = detector.detect(image_rgb, **kw)
            return dets, _info("full", [None], w, h, "fallback", roi.reason)
        return detector.detect(image_rgb, crop_xyxy_px=roi.box_xyxy_px, **kw), _info(
            "table", [roi.box_xyxy_px], w, h
        )
    tiles = tile_boxes(w, h, grid=tile_grid)
    crops: list[tuple[int, int, int, int] | None] = [None, *tiles]
    results = detector.detect_crops(image_rgb, crops, **kw)
    parts = []
    for crop, d in zip(crops, results, strict=True):
        keep = (
            np.ones(len(d), dtype=bool)
            if crop is None
            else ~touches_inner_edge(d.boxes_xyxy_px, crop, width=w, height=h)
        )
        parts.append((d.boxes_xyxy_px, d.labels, d.scores, keep))
    kept = merge_detections(parts, iou_threshold=iou_threshold)
    if len(kept) == 0:
        return Detections.empty(), _info("tiles", crops, w, h)
    pick = [(results[k], int(i)) for k, i in kept]
    dets = Detections(
        boxes_xyxy_px=np.stack([d.boxes_xyxy_px[i] for d, i in pick]).astype(np.float32),
        labels=np.array([d.labels[i] for d, i in pick], dtype=str),
        coco_ids=np.array([d.coco_ids[i] for d, i in pick], dtype=np.int32),
        scores=np.array([d.scores[i] for d, i in pick], dtype=np.float32),
    )
    return dets, _info("tiles", crops, w, h)


def _info(mode, crops, w, h, status="ok", reason=None) -> dict[str, Any]:
    return {
        "roi": mode,
        "crops_xyxy_px": [[0, 0, w, h] if c is None else [int(v) for v in c] for c in crops],
        "status": status,
        "reason": reason,
    }
