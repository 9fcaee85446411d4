"""The fixed stages of one frame's segmentation up to the pass-through: back-projection, the
table plane, the table frame, the workspace, and what the pass-through keeps."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ecgrasp.camera import CameraIntrinsics
from ecgrasp.segment.collect import empty_result
from ecgrasp.segment.context import FrameContext
from ecgrasp.segment.flying import flying_pixels
from ecgrasp.segment.organized import back_project_planar, transform_planar
from ecgrasp.segment.params import SegmentParams
from ecgrasp.segment.pass_order import elapsed_ms
from ecgrasp.segment.passthrough import passthrough_mask, table_hull
from ecgrasp.segment.plane import PlaneFit, fit_table_plane
from ecgrasp.segment.result import SegmentResult
from ecgrasp.segment.table_frame import table_frame


@dataclass(frozen=True)
class TableStage:
    """The fixed stages up to the pass-through: the plane, the table frame, the workspace and
    what the pass-through keeps (``frame``, without the colour image)."""

    frame: FrameContext
    fit: PlaneFit
    T_tc: np.ndarray
    T_bt: np.ndarray | None
    valid: np.ndarray
    workspace_table_m: np.ndarray

    @property
    def points_table_m(self) -> np.ndarray:
        return self.frame.points_table_m

    @property
    def points_camera_m(self) -> np.ndarray:
        return self.frame.points_camera_m

    @property
    def keep(self) -> np.ndarray:
        return self.frame.keep


def table_stage(
    depth_m: np.ndarray,
    intrinsics: CameraIntrinsics,
    p: SegmentParams,
    T_base_from_camera: np.ndarray | None,
    rng: np.random.Generator,
    timings: dict[str, float],
    plane_fit: PlaneFit | None = None,
) -> TableStage | SegmentResult:
    """Back-projection, the table plane (``plane_fit`` when it is already fitted), the table
    frame, the workspace and the pass-through, each timed; a failed result when there is too
    little depth, no plane or no extent."""
    t0 = time.perf_counter()
    pts_cam = back_project_planar(depth_m, intrinsics)
    valid = np.isfinite(pts_cam[..., 2])
    timings["back_project"] = elapsed_ms(t0)
    valid_idx = np.flatnonzero(valid.ravel())
    if len(valid_idx) < 100:
        why = f"only {len(valid_idx)} pixels have a depth reading"
        return empty_result(valid.shape, "failed", why, timings)
    t0 = time.perf_counter()
    fit = plane_fit or _fit_plane(
        pts_cam, valid_idx, p=p, T_base_from_camera=T_base_from_camera, rng=rng
    )
    timings["plane"] = elapsed_ms(t0)
    if fit.status != "ok":
        return empty_result(valid.shape, "failed", f"no table plane: {fit.reason}", timings)
    t0 = time.perf_counter()
    T_tc, T_bt = table_frame(fit.plane, T_base_from_camera=T_base_from_camera)
    pts_table = transform_planar(T_tc, pts_cam)
    on_table = valid & (np.abs(pts_table[..., 2]) < p.plane_threshold_m)
    ws = _workspace(p, pts_cam, pts_table, on_table, T_bt, T_base_from_camera)
    if ws is None:
        why = "the table plane has no extent"
        return empty_result(valid.shape, "failed", why, timings, plane=fit.plane)
    ws_test, workspace_table, xy_ws, hull = ws
    height_min = max(p.height_min_m, p.noise_sigmas * fit.rms_m)
    keep = valid & passthrough_mask(
        pts_table,
        height_min_m=height_min,
        height_max_m=p.height_max_m,
        workspace_m=ws_test,
        xy_m=xy_ws,
        polygon_m=hull if len(hull) >= 3 else None,
    )
    if p.drop_flying_pixels:
        keep &= ~flying_pixels(pts_cam[..., 2])
    timings["passthrough"] = elapsed_ms(t0)
    frame = FrameContext(
        points_table_m=pts_table,
        points_camera_m=pts_cam,
        rgb=None,
        intrinsics=intrinsics,
        on_table=on_table,
        keep=keep,
        height_min_m=float(height_min),
        workspace_m=ws_test,
        xy_m=xy_ws,
        hull_m=hull,
        T_table_from_camera=T_tc,
        plane_rms_m=float(fit.rms_m),
    )
    return TableStage(frame, fit, T_tc, T_bt, valid, workspace_table)


def fit_frame_plane(
    depth_m: np.ndarray,
    intrinsics: CameraIntrinsics,
    *,
    params: SegmentParams | None = None,
    T_base_from_camera: np.ndarray | None = None,
    rng: np.random.Generator | int | None = None,
) -> PlaneFit:
    """The table plane of one depth frame, exactly as :func:`ecgrasp.segment.segmenter.
    segment_frame` fits it with the same arguments (``rng`` seeds RANSAC's samples):
    fitted once, it is handed to the detector's table ROI and to ``segment_frame(plane_fit=)``.
    A frame of under 100 readings gives ``status="failed"``."""
    p = params or SegmentParams()
    pts_cam = back_project_planar(depth_m, intrinsics)
    valid_idx = np.flatnonzero(np.isfinite(pts_cam[..., 2]).ravel())
    if len(valid_idx) < 100:
        why = f"only {len(valid_idx)} pixels have a depth reading"
        return PlaneFit("failed", why, np.full(4, np.nan))
    rng = np.random.default_rng(rng)
    return _fit_plane(pts_cam, valid_idx, p=p, T_base_from_camera=T_base_from_camera, rng=rng)


def _fit_plane(
    pts_cam: np.ndarray,
    valid_idx: np.ndarray,
    *,
    p: SegmentParams,
    T_base_from_camera: np.ndarray | None,
    rng: np.random.Generator,
) -> PlaneFit:
    """The table plane (``plane.fit_table_plane``) of the valid readings ``valid_idx`` (flat
    pixel indices) of the organized camera-frame cloud (H, W, 3)."""
    up = None
    if T_base_from_camera is not None:
        up = np.asarray(T_base_from_camera, dtype=np.float64)[:3, :3].T @ np.array([0, 0, 1.0])
    n_valid = len(valid_idx)
    # the plane fit sees at most 60 000 valid points: every k-th, so the same for every seed
    # (RANSAC samples them at random; the final fit reads them all, seed-free)
    if n_valid > 60000:
        valid_idx = valid_idx[:: -(-n_valid // 60000)]
    # the subsample gathered plane by plane (3x faster than a row gather from the
    # component-major storage) into component-major storage too, viewed as (n, 3) (the
    # plane's distances read contiguous planes)
    sub_cam = np.empty((3, len(valid_idx)), dtype=np.float32)
    for k in range(3):
        pts_cam[..., k].ravel().take(valid_idx, out=sub_cam[k])
    return fit_table_plane(
        sub_cam.T,
        pixel_index=valid_idx,
        image_shape=pts_cam.shape[:2],
        threshold_m=p.plane_threshold_m,
        n_hypotheses=p.ransac_hypotheses,
        up_base_cam=up,
        rng=rng,
    )


def _workspace(
    p: SegmentParams,
    pts_cam: np.ndarray,
    pts_table: np.ndarray,
    on_table: np.ndarray,
    T_bt: np.ndarray | None,
    T_base_from_camera: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray] | None:
    """What the pass-through tests: (its rectangle, the workspace recorded in the table frame,
    the points' (x, y) in the rectangle's frame or None for the table frame, the table's
    hull (K, 2) or empty); None when the table plane has no extent."""
    if p.workspace_m is None:
        hull = table_hull(pts_table, on_table)
        if len(hull) < 3:
            return None
        ws_test = np.array([*hull.min(axis=0), *hull.max(axis=0)])
        return ws_test, ws_test, None, hull
    ws_test = np.asarray(p.workspace_m, dtype=np.float64)
    if T_bt is None:
        return ws_test, ws_test, None, np.zeros((0, 2))
    # the base-frame rectangle is tested on base x, y; recorded as its bounding box in the
    # table frame
    T_tb = np.linalg.inv(T_bt)
    x0, y0, x1, y1 = ws_test
    corners = np.array([[x0, y0, 0, 1], [x1, y0, 0, 1], [x1, y1, 0, 1], [x0, y1, 0, 1]])
    ct = (corners @ T_tb.T)[:, :2]
    xy_ws = transform_planar(np.asarray(T_base_from_camera), pts_cam)[..., :2]
    return ws_test, np.array([*ct.min(axis=0), *ct.max(axis=0)]), xy_ws, np.zeros((0, 2))
