"""Segmentation: the table plane, every object's points coloured by its id, the label image.

Object ids are class ids of an ``AnnotationContext`` logged on ``world`` for each frame
(id → "label #id" and a colour), so the points, the ``SegmentationImage`` and the boxes of the
fit stage share colours and names.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from ecgrasp.camera import CameraIntrinsics, back_project
from ecgrasp.transforms import apply_transform
from ecgrasp.viz import entities as ent
from ecgrasp.viz.colors import id_color

if TYPE_CHECKING:
    import rerun as rr

# More points than this per frame are subsampled (evenly, deterministically) for display.
MAX_POINTS = 300_000
TABLE_COLOR = (150, 150, 150)
WORKSPACE_COLOR = (255, 255, 255)


def object_class_name(object_id: int, label: str) -> str:
    """The name an object shows in the viewer, e.g. ``"cup #2"``."""
    return f"{label} #{int(object_id)}"


def log_object_classes(
    rec: rr.RecordingStream, *, ids: Sequence[int] | np.ndarray, labels: Sequence[str] | np.ndarray
) -> None:
    """Log (at the current time) the annotation context naming and colouring object ids.

    Parameters
    ----------
    ids : (N,) int
        Object ids (≥ 1, the values of the instance label image).
    labels : (N,) str
        Their class labels (``"unknown"`` for clustered objects).
    """
    import rerun as rr

    ids = np.asarray(ids, dtype=np.int64).reshape(-1)
    labels = np.asarray(labels).astype(str).reshape(-1)
    infos = [rr.AnnotationInfo(id=0, label="table / background", color=(0, 0, 0))]
    cols = id_color(ids) if len(ids) else np.zeros((0, 3), np.uint8)
    for i, lab, c in zip(ids.tolist(), labels.tolist(), cols, strict=True):
        infos.append(
            rr.AnnotationInfo(
                id=int(i), label=object_class_name(i, lab), color=tuple(int(v) for v in c)
            )
        )
    rec.log(ent.WORLD, rr.AnnotationContext(infos))


def log_table(
    rec: rr.RecordingStream,
    *,
    workspace_table_m: Sequence[float] | None,
    hull_table_m: np.ndarray | Sequence[Sequence[float]] | None = None,
    margin_m: float = 0.05,
    workspace_polygon_table_m: np.ndarray | Sequence[Sequence[float]] | None = None,
) -> None:
    """Log the table plane (z = 0 of the table frame) and the workspace outline.

    Parameters
    ----------
    workspace_table_m : (4,) float, optional
        ``[xmin, ymin, xmax, ymax]`` of the workspace in the table frame, metres; drawn as an
        outline. Without a hull, the plane is drawn over it (plus ``margin_m``).
    hull_table_m : (K, 2) float, optional
        The table's convex hull in the table frame (a segment artifact's
        ``table_hull_table_m``); the plane is drawn over it when given.
    margin_m : float
        How far a plane drawn from the workspace extends beyond it.
    workspace_polygon_table_m : (K, 2) float, optional
        The workspace as a polygon (the default: the board shrunk by the clearance), table
        frame; drawn as the workspace outline instead of the rectangle (its bounding box).
    """
    import rerun as rr

    ws = None
    if workspace_table_m is not None:
        w = np.asarray(workspace_table_m, dtype=np.float64).reshape(-1)
        if w.shape == (4,) and np.isfinite(w).all():
            ws = w
    hull = None
    if hull_table_m is not None:
        h = np.asarray(hull_table_m, dtype=np.float64)
        if h.ndim == 2 and h.shape[1] == 2 and len(h) >= 3 and np.isfinite(h).all():
            hull = h
    # Slightly below z = 0 so the points and outlines drawn on the table stay visible.
    z = -0.002
    if hull is not None:
        verts = np.column_stack([hull, np.full(len(hull), z)])
        # A convex polygon: a triangle fan from its first vertex.
        tris = [[0, k, k + 1] for k in range(1, len(hull) - 1)]
    elif ws is not None:
        x0, y0, x1, y1 = ws
        m = float(margin_m)
        verts = np.array(
            [[x0 - m, y0 - m, z], [x1 + m, y0 - m, z], [x1 + m, y1 + m, z], [x0 - m, y1 + m, z]]
        )
        tris = [[0, 1, 2], [0, 2, 3]]
    else:
        return
    rec.log(
        ent.TABLE_PLANE,
        rr.Mesh3D(
            vertex_positions=verts,
            triangle_indices=tris,
            vertex_normals=np.tile([0.0, 0.0, 1.0], (len(verts), 1)),
            albedo_factor=(*TABLE_COLOR, 255),
        ),
    )
    poly = None
    if workspace_polygon_table_m is not None:
        q = np.asarray(workspace_polygon_table_m, dtype=np.float64)
        if q.ndim == 2 and q.shape[1] == 2 and len(q) >= 3 and np.isfinite(q).all():
            poly = q
    outline = None
    if poly is not None:
        outline = np.column_stack([np.vstack([poly, poly[:1]]), np.zeros(len(poly) + 1)])
    elif ws is not None:
        x0, y0, x1, y1 = ws
        outline = np.array(
            [[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0], [x0, y0, 0.0]]
        )
    if outline is not None:
        rec.log(
            ent.WORKSPACE,
            rr.LineStrips3D([outline], colors=[WORKSPACE_COLOR], labels=["workspace"], radii=0.001),
        )


def log_instance_labels(rec: rr.RecordingStream, labels_image: np.ndarray) -> None:
    """Log the instance label image, (H, W) int (0 = table/background, k = object id)."""
    import rerun as rr

    lab = np.asarray(labels_image)
    if lab.ndim != 2:
        raise ValueError(f"labels image must be (H, W), got shape {lab.shape}")
    rec.log(ent.SEGMENTATION, rr.SegmentationImage(lab.astype(np.uint16), opacity=0.5))


def object_points_from_labels(
    labels_image: np.ndarray,
    depth_m: np.ndarray,
    intrinsics: CameraIntrinsics,
    T_world_from_camera: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Every labelled pixel with depth, back-projected into the world.

    Parameters
    ----------
    labels_image : ndarray, (H, W) int
        Instance labels (0 = background).
    depth_m : ndarray, (H, W) float
        Depth, metres, NaN/0 = none.
    intrinsics : CameraIntrinsics
    T_world_from_camera : ndarray, (4, 4)

    Returns
    -------
    points_world_m : ndarray, (M, 3) float32
    object_ids : ndarray, (M,) int32
    """
    pts = back_project(depth_m, intrinsics)
    lab = np.asarray(labels_image)
    sel = (lab > 0) & np.isfinite(pts[..., 2])
    pts_world = apply_transform(
        np.asarray(T_world_from_camera, np.float64), pts[sel].astype(np.float64)
    )
    return pts_world.astype(np.float32), lab[sel].astype(np.int32)


def log_object_points(
    rec: rr.RecordingStream,
    points_m: np.ndarray,
    object_ids: np.ndarray,
    *,
    radius_m: float = 0.002,
) -> int:
    """Log object points coloured by object id (class ids of the ``world`` context).

    Parameters
    ----------
    points_m : ndarray, (M, 3) float
        World-frame points, metres.
    object_ids : ndarray, (M,) int
        The object each point belongs to.

    Returns
    -------
    int
        The number of points logged (at most :data:`MAX_POINTS`).
    """
    import rerun as rr

    pts = np.asarray(points_m, dtype=np.float32).reshape(-1, 3)
    ids = np.asarray(object_ids).astype(np.uint16).reshape(-1)
    if len(ids) != len(pts):
        raise ValueError(f"{len(pts)} points but {len(ids)} object ids")
    if len(pts) > MAX_POINTS:
        keep = np.linspace(0, len(pts) - 1, MAX_POINTS).astype(np.int64)
        pts, ids = pts[keep], ids[keep]
    rec.log(ent.OBJECT_POINTS, rr.Points3D(pts, class_ids=ids, radii=radius_m))
    return len(pts)


BOARD_COLOR = (255, 200, 0)
REJECTED_COLOR = (110, 110, 110)
BOARD = "world/table/board"
REJECTED = "world/rejected"


def log_board(
    rec: rr.RecordingStream,
    *,
    outline_table_m: np.ndarray | Sequence[Sequence[float]] | None,
    rejected_points_table_m: np.ndarray | None = None,
    rejected_point_ids: np.ndarray | None = None,
    rejected_reasons: Sequence[str] | np.ndarray | None = None,
    radius_m: float = 0.002,
) -> None:
    """Log the board's outline (a closed line strip at z = 0 of the table frame) and the
    clusters that do not stand on it (their points in a muted grey, one entity per cluster,
    labelled with the reason it was dropped).

    Parameters
    ----------
    outline_table_m : (K, 2) float, optional
        The board's outline in the table frame (a segment artifact's ``board_outline_table_m``).
    rejected_points_table_m : (M, 3) float, optional
        The rejected clusters' points, table frame, metres.
    rejected_point_ids : (M,) int
        The rejected cluster (1..N) of each point.
    rejected_reasons : (N,) str
        Why each was dropped.
    """
    import rerun as rr

    if outline_table_m is not None:
        o = np.asarray(outline_table_m, dtype=np.float64)
        if o.ndim == 2 and o.shape[1] == 2 and len(o) >= 3 and np.isfinite(o).all():
            strip = np.column_stack([np.vstack([o, o[:1]]), np.zeros(len(o) + 1)])
            rec.log(
                BOARD,
                rr.LineStrips3D([strip], colors=[BOARD_COLOR], labels=["board"], radii=0.0015),
            )
    if rejected_points_table_m is None or rejected_reasons is None:
        return
    pts = np.asarray(rejected_points_table_m, dtype=np.float32).reshape(-1, 3)
    pid = np.asarray(rejected_point_ids).reshape(-1)
    for k, reason in enumerate(np.asarray(rejected_reasons).astype(str).tolist(), start=1):
        mine = pts[pid == k]
        if len(mine) > MAX_POINTS // 10:
            mine = mine[np.linspace(0, len(mine) - 1, MAX_POINTS // 10).astype(np.int64)]
        rec.log(
            f"{REJECTED}/{k}",
            rr.Points3D(mine, colors=[REJECTED_COLOR], radii=radius_m),
        )
        centre = mine.mean(axis=0) if len(mine) else np.zeros(3, np.float32)
        rec.log(
            f"{REJECTED}/{k}/reason",
            rr.Points3D([centre], colors=[REJECTED_COLOR], labels=[reason], radii=0.004),
        )
