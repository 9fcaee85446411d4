"""Stage ``fit-ellipses``: a segment artifact → the objects artifact (interfaces item 4).

Per frame: meta ``status``, ``reason``, ``T_table_from_camera``, ``T_base_from_table``,
``plane_camera``, ``workspace_table_m``, ``workspace_polygon_table_m``, ``intrinsics``,
``source_log``, ``timings_ms``; table
``objects`` (id, label, source, score, point_count, center_table_m, center_base_m, yaw_rad,
size_m, corners_table_m, ellipse_center_m, ellipse_semi_axes_m, ellipse_yaw_rad, round); array
``labels`` (H, W) int32.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from ecgrasp.errors import ArtifactError
from ecgrasp.fit.footprint import fit_footprints
from ecgrasp.fit.hidden_ball import CameraView
from ecgrasp.io.artifact import Artifact, ArtifactFrame, read_artifact, write_artifact
from ecgrasp.io.atomic import check_output_path
from ecgrasp.io.provenance import tool_version

STAGE = "fit-ellipses"
RECT_METHODS = ("pca", "min-area")


def empty_objects_table() -> dict[str, np.ndarray]:
    """The objects table with zero rows and the contract's dtypes."""
    return {
        "id": np.zeros(0, np.int32),
        "label": np.zeros(0, dtype="<U7"),
        "source": np.zeros(0, dtype="<U9"),
        "score": np.zeros(0, np.float32),
        "point_count": np.zeros(0, np.int32),
        "center_table_m": np.zeros((0, 3)),
        "center_base_m": np.zeros((0, 3)),
        "yaw_rad": np.zeros(0),
        "size_m": np.zeros((0, 3)),
        "corners_table_m": np.zeros((0, 4, 2)),
        "ellipse_center_m": np.zeros((0, 2)),
        "ellipse_semi_axes_m": np.zeros((0, 2)),
        "ellipse_yaw_rad": np.zeros(0),
        "round": np.zeros(0, dtype=bool),
    }


def fit_objects(
    points_table_m: np.ndarray,
    point_object_id: np.ndarray,
    objects: dict[str, np.ndarray],
    *,
    T_base_from_table: np.ndarray | None,
    rect: str = "pca",
    noise_sigma_m: float = 0.0,
    view: CameraView | None = None,
) -> dict[str, np.ndarray]:
    """Fit every object of one segmented frame.

    Parameters
    ----------
    points_table_m : ndarray, (M, 3) float
        All objects' points in the table frame, metres.
    point_object_id : ndarray, (M,) int
        The object id of each point.
    objects : dict of str to ndarray
        The segment artifact's ``objects`` table (id, label, source, score, point_count).
    T_base_from_table : ndarray, (4, 4) or None
        For ``center_base_m`` (NaN without extrinsics).
    rect : {"pca", "min-area"}
    noise_sigma_m : float
        Depth noise for the height estimate (the segment's ``plane_rms_m``), see
        :func:`ecgrasp.fit.footprint.fit_footprint`.
    view : CameraView, optional
        The frame the objects were seen in (their labels are the segment's ids): an object
        taken for no ball gets a look as a ball hidden in part behind nearer objects
        (``fit_footprints``; :mod:`ecgrasp.fit.hidden_ball`). Without it, no such look.

    Returns
    -------
    dict of str to ndarray
        The objects table of the contract; objects with fewer than 3 points are left out.
    """
    ids = np.asarray(objects.get("id", np.zeros(0, np.int32)), dtype=np.int32)
    if len(ids) == 0:
        return empty_objects_table()
    pts = np.asarray(points_table_m)
    pid = np.asarray(point_object_id)
    if len(pid) and np.all(pid[:-1] <= pid[1:]):
        order = None  # already grouped by id (segment_frame's order): slices, no gathers
        pid_sorted = pid
    else:
        order = np.argsort(pid, kind="stable")
        pid_sorted = pid[order]
    starts = np.searchsorted(pid_sorted, ids, side="left")
    ends = np.searchsorted(pid_sorted, ids, side="right")
    sel = np.flatnonzero(ends - starts >= 3)
    if len(sel) == 0:
        return empty_objects_table()
    fits = fit_footprints(
        pts if order is None else pts[order],
        starts[sel],
        ends[sel],
        method=rect,
        noise_sigma_m=noise_sigma_m,
        view=view,
        object_ids=ids[sel],
    )
    center_t = np.array([f.center_m for f in fits])
    if T_base_from_table is not None:
        T = np.asarray(T_base_from_table, dtype=np.float64)
        center_b = center_t @ T[:3, :3].T + T[:3, 3]
    else:
        center_b = np.full_like(center_t, np.nan)
    n = len(ids)
    score = np.asarray(objects.get("score", np.full(n, np.nan)), dtype=np.float32)
    return {
        "id": ids[sel],
        "label": np.asarray(objects.get("label", np.full(n, "unknown"))).astype(str)[sel],
        "source": np.asarray(objects.get("source", np.full(n, "clustered"))).astype(str)[sel],
        "score": score[sel],
        "point_count": (ends - starts).astype(np.int32)[sel],
        "center_table_m": center_t,
        "center_base_m": center_b,
        "yaw_rad": np.array([f.yaw_rad for f in fits]),
        "size_m": np.array([f.size_m for f in fits]),
        "corners_table_m": np.array([f.corners_m for f in fits]),
        "ellipse_center_m": center_t[:, :2].copy(),
        "ellipse_semi_axes_m": np.array([f.ellipse_semi_axes_m for f in fits]),
        "ellipse_yaw_rad": np.array([f.yaw_rad for f in fits]),
        # fitted as a sphere: the gripper's width across it is its diameter at every yaw
        "round": np.array([f.round_ for f in fits], dtype=bool).reshape(len(fits)),
    }


def camera_view(
    labels: np.ndarray,
    depth_mm: np.ndarray,
    intrinsics: dict[str, Any],
    T_table_from_camera: np.ndarray,
) -> CameraView:
    """The :class:`CameraView` of a segmented frame: its ``labels`` (H, W), its depth in
    millimetres (``camera.depth_mm_of``, as the segment artifact holds it), the intrinsics
    (``fx``, ``fy``, ``cx``, ``cy``) and the table frame's pose."""
    return CameraView(
        labels=np.asarray(labels),
        depth_mm=np.asarray(depth_mm, dtype=np.uint16),
        fx=float(intrinsics["fx"]),
        fy=float(intrinsics["fy"]),
        cx=float(intrinsics["cx"]),
        cy=float(intrinsics["cy"]),
        T_camera_from_table=np.linalg.inv(np.asarray(T_table_from_camera, dtype=np.float64)),
    )


def _record_view(seg: ArtifactFrame) -> CameraView | None:
    """The :class:`CameraView` of a segment-artifact record; None when it lacks its depth
    (an artifact written before ``depth_mm`` was recorded), labels, intrinsics or pose."""
    K = seg.meta.get("intrinsics") or {}
    T_tc = seg.meta.get("T_table_from_camera")
    depth_mm, labels = seg.arrays.get("depth_mm"), seg.arrays.get("labels")
    if depth_mm is None or labels is None or T_tc is None:
        return None
    if not all(key in K for key in ("fx", "fy", "cx", "cy")):
        return None
    return camera_view(labels, depth_mm, K, np.asarray(T_tc))


def fit_frame(seg: ArtifactFrame, *, rect: str = "pca") -> ArtifactFrame:
    """The objects-artifact record of one segment-artifact record."""
    t0 = time.perf_counter()
    meta_in = seg.meta
    status = meta_in.get("status", "failed")
    reason = meta_in.get("reason")
    labels = seg.arrays.get("labels")
    T_bt = meta_in.get("T_base_from_table")
    if status == "ok":
        for key in ("points_table_m", "point_object_id", "labels"):
            if key not in seg.arrays:
                raise ArtifactError(
                    f"segment artifact frame {seg.index} has no '{key}' array; re-run "
                    "ecgrasp segment"
                )
        table = fit_objects(
            seg.arrays["points_table_m"],
            seg.arrays["point_object_id"],
            seg.tables.get("objects", {}),
            T_base_from_table=None if T_bt is None else np.asarray(T_bt),
            rect=rect,
            noise_sigma_m=float(meta_in.get("plane_rms_m") or 0.0),
            view=_record_view(seg),
        )
    else:
        table = empty_objects_table()
    if labels is None:
        h = int(meta_in.get("image_height") or 0)
        w = int(meta_in.get("image_width") or 0)
        labels = np.zeros((h, w), dtype=np.int32)
    timings = {"fit": round((time.perf_counter() - t0) * 1000, 3)}
    meta = {
        "status": status,
        "reason": reason,
        "T_table_from_camera": meta_in.get("T_table_from_camera"),
        "T_base_from_table": T_bt,
        "plane_camera": meta_in.get("plane_camera"),
        "workspace_table_m": meta_in.get("workspace_table_m"),
        "workspace_polygon_table_m": meta_in.get("workspace_polygon_table_m"),
        "intrinsics": meta_in.get("intrinsics"),
        "source_log": meta_in.get("source_log"),
        "rect": rect,
        "timings_ms": timings,
        "segment_timings_ms": meta_in.get("timings_ms", {}),
    }
    return ArtifactFrame(
        index=seg.index,
        log_time_ns=seg.log_time_ns,
        meta=meta,
        tables={"objects": table},
        arrays={"labels": np.asarray(labels, dtype=np.int32)},
    )


def run_fit(
    segment_path: str | os.PathLike,
    output: str | os.PathLike,
    *,
    rect: str = "pca",
    overwrite: bool = False,
) -> dict[str, Any]:
    """Fit footprints and ellipses to every object of a segment artifact; write the objects
    artifact.

    Returns
    -------
    dict
        Summary: output path, frame count, per frame index/status/reason/objects/timings_ms.

    Raises
    ------
    ArtifactError
        Missing or wrong-stage input, output exists without ``overwrite``.
    """
    if rect not in RECT_METHODS:
        raise ValueError(f"rect must be one of {RECT_METHODS}, got {rect!r}")
    out_path = check_output_path(output, overwrite=overwrite)
    seg_p = Path(segment_path)
    art = read_artifact(seg_p, expect_stage="segment")
    frames = [fit_frame(fr, rect=rect) for fr in art.frames]
    provenance = {
        "tool": "ecgrasp",
        "version": tool_version(),
        "stage": STAGE,
        "parameters": {"rect": rect},
        "input": {"path": str(seg_p), "size_bytes": seg_p.stat().st_size},
        "source_frames": [fr.log_time_ns for fr in frames],
        "segment_provenance": art.provenance,
    }
    write_artifact(
        out_path, Artifact(stage=STAGE, provenance=provenance, frames=frames), overwrite=overwrite
    )
    return {
        "output": str(out_path),
        "stage": STAGE,
        "frames": len(frames),
        "failed": sum(1 for fr in frames if fr.meta["status"] != "ok"),
        "per_frame": [
            {
                "index": fr.index,
                "log_time_ns": fr.log_time_ns,
                "status": fr.meta["status"],
                "reason": fr.meta["reason"],
                "objects": len(fr.tables["objects"]["id"]),
                "timings_ms": fr.meta["timings_ms"],
            }
            for fr in frames
        ],
    }
