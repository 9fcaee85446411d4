"""One frame's segmentation (BRIEF.md stage 2): table plane, table frame, pass-through filter,
the objects by clustering (and its passes), then the detections name the objects they agree
with (``naming.py``; they never make or merge objects).
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from ecgrasp.camera import CameraIntrinsics
from ecgrasp.segment.board import Board, workspace_of, workspace_polygon_of
from ecgrasp.segment.cluster import grid_components, pixels_by_label, relabel_by_size
from ecgrasp.segment.context import FrameContext
from ecgrasp.segment.flying import flying_pixels
from ecgrasp.segment.label_runs import label_runs, merged_runs
from ecgrasp.segment.naming import Naming, NamingParams, name_objects
from ecgrasp.segment.params import SegmentParams
from ecgrasp.segment.passes import (
    find_coloured,
    find_dark,
    find_flat,
    find_sparse,
    reject_low,
    reject_short,
    reject_small,
    reject_smear,
    reject_table_edge,
)
from ecgrasp.segment.passes import merge_fragments as merge_fragments_pass
from ecgrasp.segment.passes import merge_occluded as merge_occluded_pass
from ecgrasp.segment.passes import merge_overlapping as merge_overlapping_pass
from ecgrasp.segment.passes import merge_rims as merge_rims_pass
from ecgrasp.segment.passes import split_bridged as split_bridged_pass
from ecgrasp.segment.passes import split_stacked as split_stacked_pass
from ecgrasp.segment.passes import split_touching as split_touching_pass
from ecgrasp.segment.passes.box import ClusterBox, RewritePass
from ecgrasp.segment.passes.find import FindPass
from ecgrasp.segment.passes.merge_fragments import merge_fragments
from ecgrasp.segment.passes.reject import Clusters, RejectPass
from ecgrasp.segment.passthrough import passthrough_mask, table_hull
from ecgrasp.segment.plane import PlaneFit, fit_table_plane
from ecgrasp.segment.rejected import Rejected, joined, rejected_of
from ecgrasp.segment.result import SegmentResult
from ecgrasp.segment.standing import not_standing
from ecgrasp.segment.table_frame import table_frame


def _empty_result(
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


def _back_project_planar(depth_m: np.ndarray, intrinsics: CameraIntrinsics) -> np.ndarray:
    """:func:`ecgrasp.camera.back_project` with component-major storage: a (3, H, W) array
    viewed as (H, W, 3), so that every ``[..., k]`` is contiguous (3-10x faster arithmetic)."""
    h, w = depth_m.shape
    if (w, h) != (intrinsics.width, intrinsics.height):
        raise ValueError(
            f"depth image is {w}x{h} but the intrinsics are for "
            f"{intrinsics.width}x{intrinsics.height}"
        )
    out = np.empty((3, h, w), dtype=np.float32)
    z = np.asarray(depth_m, dtype=np.float32)
    with np.errstate(invalid="ignore"):
        np.copyto(out[2], np.where(z > 0, z, np.float32(np.nan)))
    u = (np.arange(w, dtype=np.float32) - np.float32(intrinsics.cx)) / np.float32(intrinsics.fx)
    v = (np.arange(h, dtype=np.float32) - np.float32(intrinsics.cy)) / np.float32(intrinsics.fy)
    np.multiply(out[2], u[None, :], out=out[0])
    np.multiply(out[2], v[:, None], out=out[1])
    return out.transpose(1, 2, 0)


def _transform_planar(T: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """``T`` applied to an (H, W, 3) cloud, returned in component-major storage."""
    R = np.asarray(T, dtype=np.float32)[:3, :3]
    t = np.asarray(T, dtype=np.float32)[:3, 3]
    x, y, z = pts[..., 0], pts[..., 1], pts[..., 2]
    out = np.empty((3, *x.shape), dtype=np.float32)
    for k in range(3):
        np.multiply(x, R[k, 0], out=out[k])
        out[k] += y * R[k, 1]
        out[k] += z * R[k, 2]
        out[k] += t[k]
    return out.transpose(1, 2, 0)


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


def _ms(t0: float) -> float:
    return round((time.perf_counter() - t0) * 1000.0, 3)


def _add_objects(rest: np.ndarray, n_rest: int, new: np.ndarray, n_new: int) -> int:
    """Write the new objects ``new`` (1..n_new, 0 = none) into ``rest`` after its n_rest
    clusters, in place; the new count."""
    if n_new:
        sel = new > 0
        rest[sel] = new[sel] + n_rest
    return n_rest + n_new


def reject_passes(p: SegmentParams, *, colour: bool) -> list[RejectPass]:
    """The reject passes of the size filter, in order, as ``p`` sets them (a pass whose
    parameters are off is left out; the colour passes need the colour image)."""
    area = p.min_cluster_area_m2 > 0
    small_low = area and p.small_low_area_m2 > 0
    steps: list[RejectPass | None] = [
        reject_short.Params(min_height_m=p.min_object_height_m)
        if p.min_object_height_m > 0
        else None,
        reject_small.Params(min_area_m2=p.min_cluster_area_m2) if area else None,
        reject_low.Params(max_area_m2=p.small_low_area_m2, min_top_m=p.small_low_top_m)
        if small_low
        else None,
        reject_smear.Params(max_area_m2=p.small_low_area_m2)
        if small_low and colour and p.drop_smears
        else None,
        reject_table_edge.Params(max_top_m=p.small_low_top_m)
        if colour and p.drop_table_edges
        else None,
    ]
    return [s for s in steps if s is not None]


def _reject(
    clusters: Clusters, passes: list[RejectPass], timings: dict[str, float]
) -> tuple[np.ndarray, dict[int, tuple[str, str]]]:
    """Run the reject passes in order on the clusters still kept, each timed by its name:
    which are kept, (n,) bool, and the dropped ones {k: (pass name, reason)}."""
    ok = np.ones(clusters.n, dtype=bool)
    dropped: dict[int, tuple[str, str]] = {}
    for step in passes:
        t0 = time.perf_counter()
        for k, why in step.run(clusters, ok).items():
            ok[k - 1] = False
            dropped[k] = (step.name, why)
        timings[step.name] = _ms(t0)
    return ok, dropped


def rewrite_passes(p: SegmentParams, *, colour: bool) -> list[RewritePass]:
    """The rewrite passes of the clusters' box, in order, as ``p`` sets them (a pass whose
    parameters are off is left out; the colour passes need the colour image)."""
    bridged = p.split_bridged_gap_m > 0 and not p.drop_flying_pixels
    steps: list[RewritePass | None] = [
        merge_overlapping_pass.Params(min_overlap=p.merge_overlap) if p.merge_overlap > 0 else None,
        split_bridged_pass.Params(
            min_gap_m=p.split_bridged_gap_m,
            min_points=p.min_cluster_points,
            tolerance_m=p.cluster_tolerance_m,
            spacing_factor=p.cluster_spacing_factor,
            min_tolerance_m=p.cluster_tolerance_min_m,
        )
        if bridged
        else None,
        # after the cut: the two halves of a hollow object stand apart, but on one rim
        merge_rims_pass.Params() if p.merge_rims else None,
        merge_fragments_pass.Params(
            max_area_m2=p.merge_fragments_area_m2,
            min_spacing_m=p.merge_fragments_spacing_m,
        )
        if p.merge_fragments_area_m2 > 0
        else None,
        merge_occluded_pass.Params(max_seen_through=p.merge_occluded_max_seen)
        if p.merge_occluded_max_seen > 0
        else None,
        split_touching_pass.Params(min_part_area_m2=p.split_touching_area_m2)
        if colour and p.split_touching_area_m2 > 0
        else None,
        split_stacked_pass.Params(min_face_area_m2=p.split_stacked_face_m2)
        if colour and p.split_stacked_face_m2 > 0
        else None,
    ]
    return [s for s in steps if s is not None]


def _rewrite(
    labels: np.ndarray,
    box: ClusterBox,
    passes: list[RewritePass],
    timings: dict[str, float],
) -> np.ndarray:
    """Run the rewrite passes in order on the box's labels, each timed by its name; the label
    runs (``cluster.label_runs``) are shared while the labels stay the same, and regrouped
    after a change for the passes still to come that read them."""
    runs = label_runs(labels, box.points_table_m) if any(s.uses_runs for s in passes) else None
    for i, step in enumerate(passes):
        t0 = time.perf_counter()
        new = step.run(labels, box, runs if step.uses_runs else None)
        if any(s.uses_runs for s in passes[i + 1 :]) and not np.array_equal(new, labels):
            # after a merge: regrouped from the runs of the old labels (the same arrays)
            merged = merged_runs(runs, labels, new)
            runs = merged if merged is not None else label_runs(new, box.points_table_m)
        labels = new
        timings[step.name] = _ms(t0)
    return labels


def find_passes(p: SegmentParams, *, colour: bool, after_filter: bool = False) -> list[FindPass]:
    """The find passes, in order, as ``p`` sets them: those before the size filter (sparse
    readings, dark objects), or with ``after_filter`` those after it (coloured and flat
    objects, in the readings the filter left free). The colour passes need the colour image."""
    if after_filter:
        steps: list[FindPass | None] = [
            find_coloured.Params(min_hue_deg=p.coloured_min_hue_deg)
            if colour and p.coloured_min_hue_deg > 0
            else None,
            find_flat.Params(min_area_m2=p.flat_min_area_m2, peel_outside_m=p.flat_peel_m)
            if colour and p.flat_min_area_m2 > 0
            else None,
        ]
    else:
        steps = [
            find_sparse.Params(cell_m=p.sparse_cell_m, min_points=p.min_cluster_points)
            if p.sparse_cell_m > 0
            else None,
            find_dark.Params(max_luma_ratio=p.dark_max_luma_ratio)
            if colour and p.dark_max_luma_ratio > 0
            else None,
        ]
    return [s for s in steps if s is not None]


def _find(
    objects: np.ndarray,
    n: int,
    frame: FrameContext,
    passes: list[FindPass],
    timings: dict[str, float],
) -> int:
    """Run the find passes in order, each on the kept readings no object holds yet, adding
    their objects to ``objects`` (in place, after its ``n``) and timing each by its name;
    the new count."""
    for step in passes:
        t0 = time.perf_counter()
        new, n_new = step.run(objects, frame.keep & (objects == 0), frame)
        n = _add_objects(objects, n, new, n_new)
        timings[step.name] = _ms(t0)
    return n


def segment_frame(
    depth_m: np.ndarray,
    intrinsics: CameraIntrinsics,
    *,
    T_base_from_camera: np.ndarray | None = None,
    boxes_xyxy_px: np.ndarray | None = None,
    box_labels: np.ndarray | None = None,
    box_scores: np.ndarray | None = None,
    params: SegmentParams | None = None,
    rng: np.random.Generator | int | None = None,
    rgb: np.ndarray | None = None,
) -> SegmentResult:
    """Segment one depth frame into the table and the objects standing on it.

    Parameters
    ----------
    depth_m : ndarray, (H, W) float
        Depth in metres, NaN or 0 = no reading.
    intrinsics : CameraIntrinsics
        Of the depth image.
    T_base_from_camera : ndarray, (4, 4), optional
        Extrinsics (base from camera optical frame).
    boxes_xyxy_px : ndarray, (N, 4) float, optional
        Detection boxes in this image's pixels; with ``box_labels`` (N,) str and
        ``box_scores`` (N,) float. They change no object: each names the object it agrees
        with, or is dropped with its reason (``SegmentResult.naming``).
    params : SegmentParams, optional
    rng : Generator, int or None
        Seeds the RANSAC.
    rgb : ndarray, (H, W, 3) uint8, optional
        Colour image registered to the depth image (RGB order): touching objects are split
        along concave creases between parts of different colours (``split_touching_area_m2``).

    Returns
    -------
    SegmentResult
        ``status="failed"`` (no valid depth, no plane) is a value, not an exception.
    """
    p = params or SegmentParams()
    if rgb is not None and np.shape(rgb)[:2] != np.shape(depth_m):
        raise ValueError(
            f"the colour image is {np.shape(rgb)[1]}x{np.shape(rgb)[0]} but the depth image "
            f"{np.shape(depth_m)[1]}x{np.shape(depth_m)[0]}: pass a registered colour image"
        )
    rng = np.random.default_rng(rng)
    timings: dict[str, float] = {}
    t_all = time.perf_counter()
    t0 = time.perf_counter()
    pts_cam = _back_project_planar(depth_m, intrinsics)
    valid = np.isfinite(pts_cam[..., 2])
    timings["back_project"] = _ms(t0)
    shape = valid.shape
    valid_idx = np.flatnonzero(valid.ravel())
    if len(valid_idx) < 100:
        timings["total"] = _ms(t_all)
        why = f"only {len(valid_idx)} pixels have a depth reading"
        return _empty_result(shape, "failed", why, timings)

    t0 = time.perf_counter()
    fit = _fit_plane(pts_cam, valid_idx, p=p, T_base_from_camera=T_base_from_camera, rng=rng)
    timings["plane"] = _ms(t0)
    if fit.status != "ok":
        timings["total"] = _ms(t_all)
        return _empty_result(shape, "failed", f"no table plane: {fit.reason}", timings)

    t0 = time.perf_counter()
    T_tc, T_bt = table_frame(fit.plane, T_base_from_camera=T_base_from_camera)
    pts_table = _transform_planar(T_tc, pts_cam)
    on_table = valid & (np.abs(pts_table[..., 2]) < p.plane_threshold_m)
    ws = _workspace(p, pts_cam, pts_table, on_table, T_bt, T_base_from_camera)
    if ws is None:
        timings["total"] = _ms(t_all)
        why = "the table plane has no extent"
        return _empty_result(shape, "failed", why, timings, plane=fit.plane)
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
    timings["passthrough"] = _ms(t0)

    t0 = time.perf_counter()
    comps, _ = grid_components(
        pts_table,
        keep,
        tolerance_m=p.cluster_tolerance_m,
        depth_m=pts_cam[..., 2],
        focal_px=0.5 * (intrinsics.fx + intrinsics.fy),
        spacing_factor=p.cluster_spacing_factor,
        min_tolerance_m=p.cluster_tolerance_min_m,
    )
    timings["components"] = _ms(t0)

    t0 = time.perf_counter()
    board_stage = _board(comps, pts_table, pts_cam[..., 2], on_table, keep, p, height_min)
    rejected, board, comps, keep, default_ws = board_stage
    workspace_polygon = None
    if default_ws is not None:
        workspace_table, workspace_polygon = default_ws
    timings["board"] = _ms(t0)

    # the objects are what the geometry and its passes find; detections only name them
    t0 = time.perf_counter()
    frame = FrameContext(
        points_table_m=pts_table,
        points_camera_m=pts_cam,
        rgb=None if rgb is None else np.asarray(rgb),
        intrinsics=intrinsics,
        on_table=on_table,
        keep=keep,
        height_min_m=float(height_min),
        workspace_m=ws_test,
        xy_m=xy_ws,
        hull_m=hull,
    )
    labels, n, dropped = _objects(comps, frame, p, T_table_from_camera=T_tc, timings=timings)
    if dropped is not None:
        rejected = joined(rejected, dropped)
    timings["cluster"] = _ms(t0)

    t0 = time.perf_counter()
    names = _names(labels, n, boxes_xyxy_px, box_labels, box_scores, pts_table, p)
    if boxes_xyxy_px is not None:
        timings["detected"] = _ms(t0)

    t0 = time.perf_counter()
    result = _result(labels, n, names, pts_table, valid, p, timings=timings)
    timings["collect"] = _ms(t0)
    timings["total"] = _ms(t_all)
    return replace(
        result,
        plane_camera=fit.plane,
        T_table_from_camera=T_tc,
        T_base_from_table=T_bt,
        workspace_table_m=np.asarray(workspace_table, dtype=np.float64),
        plane_inliers=fit.inlier_count,
        plane_rms_m=fit.rms_m,
        table_hull_table_m=hull,
        height_min_m=float(height_min),
        board=board,
        rejected=rejected,
        workspace_polygon_table_m=workspace_polygon,
    )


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
    # the plane fit sees at most 60 000 valid points (a random stride-free subsample); its
    # final refinement then uses their inliers
    if n_valid > 60000:
        valid_idx = valid_idx[rng.integers(0, n_valid, size=60000)]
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
    xy_ws = _transform_planar(np.asarray(T_base_from_camera), pts_cam)[..., :2]
    return ws_test, np.array([*ct.min(axis=0), *ct.max(axis=0)]), xy_ws, np.zeros((0, 2))


def _board(
    comps: np.ndarray,
    pts_table: np.ndarray,
    depth_m: np.ndarray,
    on_table: np.ndarray,
    keep: np.ndarray,
    p: SegmentParams,
    height_min: float,
) -> tuple[
    Rejected | None,
    Board | None,
    np.ndarray,
    np.ndarray,
    tuple[np.ndarray, np.ndarray | None] | None,
]:
    """The board and the connected clusters that do not stand on it (``standing.py``):
    (rejected or None, board or None, the components and the kept readings without the
    rejected ones, and the default workspace (its bounding box, its polygon) when the
    configuration sets none)."""
    rejected, board = not_standing(
        comps,
        pts_table,
        depth_m,
        on_table,
        min_points=p.min_cluster_points,
        height_min_m=height_min,
        max_foot_m=p.board_max_foot_m,
        beyond_m=p.board_beyond_m,
        rim_top_m=p.board_rim_top_m,
        plane_threshold_m=p.plane_threshold_m,
    )
    default_ws = None
    if board is not None and p.workspace_m is None:
        # the default workspace: the board shrunk by the clearance, a polygon (a board at an
        # angle to the table frame's axes holds far more than its axis-aligned rectangle);
        # the rectangle recorded with it is its bounding box (the field grid)
        rect = workspace_of(board, clearance_m=p.board_clearance_m)
        polygon = workspace_polygon_of(board, clearance_m=p.board_clearance_m)
        if polygon is not None:
            rect = np.array([*polygon.min(axis=0), *polygon.max(axis=0)])
        default_ws = (rect, polygon)
    if not p.board_reject:
        rejected = None
    elif len(rejected.reasons):
        gone = rejected.labels > 0
        comps = np.where(gone, 0, comps)
        keep = keep & ~gone
    return rejected, board, comps, keep, default_ws


def _objects(
    comps: np.ndarray,
    frame: FrameContext,
    p: SegmentParams,
    *,
    T_table_from_camera: np.ndarray,
    timings: dict[str, float],
) -> tuple[np.ndarray, int, Rejected | None]:
    """The objects from the connected components: the size filter's first cut, the rewrite
    passes on the clusters' box, the find passes, the size filter (the reject passes) and the
    near merge, the find passes after it. Returns the label image (H, W) int32 (1..n), n, and
    the clusters the size filter dropped (None when there were none to filter)."""
    rest, _ = relabel_by_size(
        comps, min_points=p.min_cluster_points, max_points=p.max_cluster_points
    )
    colour = frame.rgb is not None
    mixed = None  # the mixed pixels, where the rewrite passes found them
    rewrites = rewrite_passes(p, colour=colour)
    if rest.any() and rewrites:
        # these steps work on the clusters' bounding box (1 pixel margin) only
        rows = np.flatnonzero(rest.any(axis=1))
        cols = np.flatnonzero(rest.any(axis=0))
        box = (
            slice(max(rows[0] - 1, 0), rows[-1] + 2),
            slice(max(cols[0] - 1, 0), cols[-1] + 2),
        )
        view = ClusterBox(
            slices=box,
            points_table_m=frame.points_table_m[box],
            frame_depth_m=frame.depth_m,
            rgb=frame.rgb[box] if colour else None,
            intrinsics=frame.intrinsics,
            T_table_from_camera=T_table_from_camera,
        )
        rest[box] = _rewrite(rest[box], view, rewrites, timings)
        if view.mixed_if_found is not None:
            mixed = np.zeros(rest.shape, dtype=bool)
            mixed[box] = view.mixed_if_found
    n_rest = int(rest.max()) if rest.size else 0
    n_rest = _find(rest, n_rest, frame, find_passes(p, colour=colour), timings)
    dropped = None
    if n_rest:
        n_rest, dropped = _size_filter(rest, n_rest, frame, p, mixed, timings)
    # after the size filter: the readings of the small clusters it dropped are free again
    after = find_passes(p, colour=colour, after_filter=True)
    return rest, _find(rest, n_rest, frame, after, timings), dropped


def _size_filter(
    rest: np.ndarray,
    n_rest: int,
    frame: FrameContext,
    p: SegmentParams,
    mixed: np.ndarray | None,
    timings: dict[str, float],
) -> tuple[int, Rejected]:
    """Drop the clusters 1..n_rest of ``rest`` that are no objects (the reject passes,
    :func:`reject_passes`), in place, renumbered; then the near merge of the small ones left.
    The new count, and the dropped clusters with their reasons."""
    clusters = Clusters(rest, n_rest, frame)  # (read before ``rest`` is renumbered)
    ok, dropped = _reject(clusters, reject_passes(p, colour=frame.rgb is not None), timings)
    gone = rejected_of(clusters.labels, dropped, frame.points_table_m)
    sel = clusters.selected
    lut = np.zeros(n_rest + 1, dtype=np.int32)
    lut[1:][ok] = np.arange(1, int(ok.sum()) + 1, dtype=np.int32)
    rest[sel] = lut.take(clusters.ids)
    n_rest = int(ok.sum())
    near = p.merge_fragments_near_gap_m > 0 and p.min_cluster_area_m2 > 0
    if near and mixed is not None and n_rest > 1:
        # a small cluster left whose footprint comes within merge_fragments_near_gap_m of a
        # larger one of its height, wherever the points are, is a piece of it (a container's
        # far rim cut off by a row of mixed pixels); the filter has dropped the other
        # fragments, so few are tested
        small_left = ok & (clusters.seen_area_m2[1:] <= p.merge_fragments_area_m2)
        if small_left.any():
            rows, cols = np.flatnonzero(rest.any(axis=1)), np.flatnonzero(rest.any(axis=0))
            b2 = (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))
            sub, n_rest = merge_fragments(
                rest[b2],
                frame.points_table_m[b2],
                mixed[b2],
                frame.depth_m[b2],
                fx=frame.intrinsics.fx,
                fy=frame.intrinsics.fy,
                max_area_m2=p.merge_fragments_area_m2,
                min_spacing_m=0.0,
                max_gap_m=p.merge_fragments_near_gap_m,
                local=True,
            )
            rest[b2] = sub
    return n_rest, gone


def _names(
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


def _result(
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
