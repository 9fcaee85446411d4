"""One frame's segmentation (BRIEF.md stage 2): table plane, table frame, pass-through filter,
the objects by clustering (and its passes), then the detections name the objects they agree
with (``naming.py``; they never make or merge objects).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from ecgrasp.camera import CameraIntrinsics
from ecgrasp.segment import binning
from ecgrasp.segment.board import Board, workspace_of, workspace_polygon_of
from ecgrasp.segment.cluster import grid_components, relabel_by_size
from ecgrasp.segment.collect import object_names, objects_result
from ecgrasp.segment.context import FrameContext
from ecgrasp.segment.params import SegmentParams
from ecgrasp.segment.pass_order import (
    after_filter,
    elapsed_ms,
    find_passes,
    reject_passes,
    rewrite_passes,
    run_finds,
    run_rejects,
    run_rewrites,
)
from ecgrasp.segment.passes.box import ClusterBox
from ecgrasp.segment.passes.merge_fragments import merge_fragments
from ecgrasp.segment.passes.reject import Clusters
from ecgrasp.segment.plane import PlaneFit
from ecgrasp.segment.rejected import Rejected, joined, rejected_of
from ecgrasp.segment.result import SegmentResult
from ecgrasp.segment.standing import not_standing
from ecgrasp.segment.table_stage import TableStage, table_stage

__all__ = [
    "Geometry",
    "find_passes",
    "name_geometry",
    "reject_passes",
    "rewrite_passes",
    "segment_frame",
    "segment_geometry",
]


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
    plane_fit: PlaneFit | None = None,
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
    plane_fit : PlaneFit, optional
        The table plane when it is already fitted (:func:`ecgrasp.segment.table_stage.
        fit_frame_plane` with the same ``params``, extrinsics and ``rng``): not fitted again.

    Returns
    -------
    SegmentResult
        ``status="failed"`` (no valid depth, no plane) is a value, not an exception.

    The two halves, :func:`segment_geometry` and :func:`name_geometry`, let a caller find the
    detections while the geometry runs; this is the one after the other.
    """
    geometry = segment_geometry(
        depth_m,
        intrinsics,
        T_base_from_camera=T_base_from_camera,
        params=params,
        rng=rng,
        rgb=rgb,
        plane_fit=plane_fit,
    )
    return name_geometry(geometry, boxes_xyxy_px, box_labels, box_scores)


@dataclass
class Geometry:
    """One frame's objects as the geometry finds them, before any detection names them
    (:func:`segment_geometry`; :func:`name_geometry` finishes them).

    ``failed`` is a failed frame's result (then the rest is None); ``labels`` (H, W) int32
    the objects 1..``n`` (0 = none), ``timings`` the stages' times so far (ms). A frame
    segmented on its bins (``binning.py``) has its own cloud and readings in
    ``points_table_m`` (H, W, 3) and ``valid`` (H, W); else they are the table stage's."""

    params: SegmentParams
    timings: dict[str, float]
    failed: SegmentResult | None = None
    table: TableStage | None = None
    labels: np.ndarray | None = None
    n: int = 0
    board: Board | None = None
    rejected: Rejected | None = None
    workspace_table_m: np.ndarray | None = None
    workspace_polygon_m: np.ndarray | None = None
    points_table_m: np.ndarray | None = None
    valid: np.ndarray | None = None


def segment_geometry(
    depth_m: np.ndarray,
    intrinsics: CameraIntrinsics,
    *,
    T_base_from_camera: np.ndarray | None = None,
    params: SegmentParams | None = None,
    rng: np.random.Generator | int | None = None,
    rgb: np.ndarray | None = None,
    plane_fit: PlaneFit | None = None,
) -> Geometry:
    """:func:`segment_frame` without the detections: the table, the board and the objects
    (the arguments are its own). A frame of 2.8x ``params.work_pixels`` or more is segmented
    on its bins (``binning.py``) and its objects given back its own pixels."""
    p = params or SegmentParams()
    _check_registered(rgb, depth_m)
    b = binning.bin_factor(np.shape(depth_m), p.work_pixels)
    if b > 1:

        def segment(depth, K, rgb_b):
            return _geometry(depth, K, T_base_from_camera, p, rng, rgb_b, plane_fit)

        return binning.segment_on_bins(depth_m, intrinsics, rgb, b, segment)
    return _geometry(depth_m, intrinsics, T_base_from_camera, p, rng, rgb, plane_fit)


def _geometry(depth_m, intrinsics, T_base_from_camera, p, rng, rgb, plane_fit) -> Geometry:
    """:func:`segment_geometry` at the frame's own size."""
    timings: dict[str, float] = {}
    t_all = time.perf_counter()
    rng = np.random.default_rng(rng)
    table = table_stage(depth_m, intrinsics, p, T_base_from_camera, rng, timings, plane_fit)
    if isinstance(table, SegmentResult):  # a failed frame
        timings["total"] = elapsed_ms(t_all)
        return Geometry(p, timings, failed=table)
    t0 = time.perf_counter()
    comps = _components(table, intrinsics, p)
    timings["components"] = elapsed_ms(t0)
    t0 = time.perf_counter()
    rejected, board, comps, keep, default_ws = _board(comps, table, p)
    workspace_table, workspace_polygon = default_ws or (table.workspace_table_m, None)
    timings["board"] = elapsed_ms(t0)
    # the objects are what the geometry and its passes find; detections only name them
    t0 = time.perf_counter()
    frame = replace(
        table.frame, keep=keep, rgb=None if rgb is None else np.asarray(rgb), board=board
    )
    labels, n, dropped = _objects(comps, frame, p, timings=timings)
    if dropped is not None:
        rejected = joined(rejected, dropped)
    timings["cluster"] = elapsed_ms(t0)
    timings["total"] = elapsed_ms(t_all)
    return Geometry(
        p, timings, None, table, labels, n, board, rejected, workspace_table, workspace_polygon
    )


def name_geometry(
    geometry: Geometry,
    boxes_xyxy_px: np.ndarray | None = None,
    box_labels: np.ndarray | None = None,
    box_scores: np.ndarray | None = None,
) -> SegmentResult:
    """The :class:`SegmentResult` of a frame's :class:`Geometry`, its objects named by the
    detections they agree with (arguments as :func:`segment_frame`'s); ``timings_ms`` adds
    the naming's time to the geometry's, not the time between the two calls."""
    g, p = geometry, geometry.params
    if g.failed is not None:  # (its timings are the geometry's)
        return g.failed
    timings = dict(g.timings)
    total = timings.pop("total")  # (the last key, as the stages ran)
    t_all = time.perf_counter()
    pts_table = g.table.points_table_m if g.points_table_m is None else g.points_table_m
    valid = g.table.valid if g.valid is None else g.valid
    names = object_names(g.labels, g.n, boxes_xyxy_px, box_labels, box_scores, pts_table, p)
    if boxes_xyxy_px is not None:
        timings["detected"] = elapsed_ms(t_all)
    t0 = time.perf_counter()
    result = objects_result(g.labels, g.n, names, pts_table, valid, p, timings=timings)
    timings["collect"] = elapsed_ms(t0)
    timings["total"] = total + elapsed_ms(t_all)
    return _with_table(
        result, g.table, g.board, g.rejected, g.workspace_table_m, g.workspace_polygon_m
    )


def _check_registered(rgb: np.ndarray | None, depth_m: np.ndarray) -> None:
    """A colour image must be registered to the depth image: of its size."""
    if rgb is not None and np.shape(rgb)[:2] != np.shape(depth_m):
        raise ValueError(
            f"the colour image is {np.shape(rgb)[1]}x{np.shape(rgb)[0]} but the depth image "
            f"{np.shape(depth_m)[1]}x{np.shape(depth_m)[0]}: pass a registered colour image"
        )


def _components(table: TableStage, intrinsics: CameraIntrinsics, p: SegmentParams) -> np.ndarray:
    """The connected components of the kept readings on the pixel grid, (H, W) int32."""
    comps, _ = grid_components(
        table.points_table_m,
        table.keep,
        tolerance_m=p.cluster_tolerance_m,
        depth_m=table.points_camera_m[..., 2],
        focal_px=0.5 * (intrinsics.fx + intrinsics.fy),
        spacing_factor=p.cluster_spacing_factor,
        min_tolerance_m=p.cluster_tolerance_min_m,
    )
    return comps


def _with_table(
    result: SegmentResult,
    table: TableStage,
    board: Board | None,
    rejected: Rejected | None,
    workspace_table: np.ndarray,
    workspace_polygon: np.ndarray | None,
) -> SegmentResult:
    """The objects' result with the frame's geometry: plane, table frame, workspace, board."""
    return replace(
        result,
        plane_camera=table.fit.plane,
        T_table_from_camera=table.T_tc,
        T_base_from_table=table.T_bt,
        workspace_table_m=np.asarray(workspace_table, dtype=np.float64),
        plane_inliers=table.fit.inlier_count,
        plane_rms_m=table.fit.rms_m,
        table_hull_table_m=table.frame.hull_m,
        height_min_m=table.frame.height_min_m,
        board=board,
        rejected=rejected,
        workspace_polygon_table_m=workspace_polygon,
    )


def _board(
    comps: np.ndarray, table: TableStage, p: SegmentParams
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
    keep = table.keep
    rejected, board = not_standing(
        comps,
        table.points_table_m,
        table.points_camera_m[..., 2],
        table.frame.on_table,
        min_points=p.min_cluster_points,
        height_min_m=table.frame.height_min_m,
        max_foot_m=p.board_max_foot_m,
        beyond_m=p.board_beyond_m,
        rim_top_m=p.board_rim_top_m,
        plane_threshold_m=p.plane_threshold_m,
        tuning=p.tuning,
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
    timings: dict[str, float],
) -> tuple[np.ndarray, int, Rejected | None]:
    """The objects from the connected components: the size filter's first cut, the rewrite
    passes on the clusters' box, the find passes, the size filter (the reject passes) and the
    near merge, the find passes after it, and last the fattened edges freed. Returns the
    label image (H, W) int32 (1..n), n, and the clusters the size filter dropped (None when
    there were none to filter)."""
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
            T_table_from_camera=frame.T_table_from_camera,
        )
        rest[box] = run_rewrites(rest[box], view, rewrites, timings)
        if view.mixed_if_found is not None:
            mixed = np.zeros(rest.shape, dtype=bool)
            mixed[box] = view.mixed_if_found
    n_rest = int(rest.max()) if rest.size else 0
    n_rest = run_finds(rest, n_rest, frame, find_passes(p, colour=colour), timings)
    dropped = None
    if n_rest:
        n_rest, dropped = _size_filter(rest, n_rest, frame, p, mixed, timings)
    return rest, after_filter(rest, n_rest, frame, p, timings), dropped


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
    ok, dropped = run_rejects(clusters, reject_passes(p, colour=frame.rgb is not None), timings)
    gone = rejected_of(clusters.pixels, dropped, frame.points_table_m)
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
