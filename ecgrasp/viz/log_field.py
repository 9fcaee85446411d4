"""Potential fields: a heatmap lying in the table plane (3-D) and a top-view image (2-D).

A field is a grid of values over the workspace, ``values[i, j]`` at table point
``(x_m[j], y_m[i])`` (cell centres, metres). In 3-D it is a flat textured rectangle at z ≈ 0 of
the table frame; in 2-D an RGB image whose rows run from the workspace's far edge (+Y, top) to
its near edge, so it looks like the 3-D view from above. Colours: viridis from the minimum
(dark) to the 98th percentile (yellow) — repulsive peaks would otherwise flatten the rest. The
minimum is marked in both.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ecgrasp.viz import entities as ent
from ecgrasp.viz.colors import colormap_viridis

if TYPE_CHECKING:
    import rerun as rr

# Just below z = 0: the table's depth points and the objects stay visible on top of it.
FIELD_Z_M = -0.001
UPPER_PERCENTILE = 98.0
MINIMUM_COLOR = (255, 0, 0)
INVALID_RGB = (40, 40, 40)


@dataclass(frozen=True)
class FieldMinimum:
    """Where a logged field is smallest.

    Attributes
    ----------
    point_table_m : ndarray, (2,) float64
        Table-frame position, metres.
    value : float
    pixel : ndarray, (2,) float64
        Position in the 2-D image, pixels (x right, y down; pixel centres at +0.5).
    """

    point_table_m: np.ndarray
    value: float
    pixel: np.ndarray


def field_image(values: np.ndarray, *, y_increasing: bool = True) -> np.ndarray:
    """(H, W, 3) uint8 top-view image of a field grid (rows flipped so +Y is up)."""
    v = np.asarray(values, dtype=np.float64)
    finite = np.isfinite(v)
    if finite.any():
        lo = float(np.min(v[finite]))
        hi = float(np.percentile(v[finite], UPPER_PERCENTILE))
        if hi <= lo:
            hi = float(np.max(v[finite]))
        rgba = colormap_viridis(v, vmin=lo, vmax=hi)
    else:
        rgba = np.zeros((*v.shape, 4), np.uint8)
    rgb = rgba[..., :3].copy()
    rgb[~finite] = INVALID_RGB
    return rgb[::-1] if y_increasing else rgb


def table_to_pixel(point_table_m: np.ndarray, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
    """Pixel (x, y) in :func:`field_image` of table point(s) (..., 2), metres."""
    p = np.asarray(point_table_m, dtype=np.float64)
    x_m = np.asarray(x_m, dtype=np.float64)
    y_m = np.asarray(y_m, dtype=np.float64)
    dx = (x_m[-1] - x_m[0]) / (len(x_m) - 1) if len(x_m) > 1 else 1.0
    dy = (y_m[-1] - y_m[0]) / (len(y_m) - 1) if len(y_m) > 1 else 1.0
    col = (p[..., 0] - x_m[0]) / dx + 0.5
    row_from_first = (p[..., 1] - y_m[0]) / dy
    row = (len(y_m) - 1 - row_from_first) + 0.5 if dy > 0 else row_from_first + 0.5
    return np.stack([col, row], axis=-1)


def grid_minimum(values: np.ndarray, x_m: np.ndarray, y_m: np.ndarray) -> tuple[np.ndarray, float]:
    """(table point (2,), value) of the smallest finite grid value (first one on ties)."""
    v = np.asarray(values, dtype=np.float64)
    masked = np.where(np.isfinite(v), v, np.inf)
    i, j = np.unravel_index(int(np.argmin(masked)), v.shape)
    return np.array([float(x_m[j]), float(y_m[i])]), float(v[i, j])


def log_field(
    rec: rr.RecordingStream,
    values: np.ndarray,
    *,
    x_m: np.ndarray,
    y_m: np.ndarray,
    stage: int,
    name: str,
    minimum_table_m: np.ndarray | None = None,
    minimum_value: float | None = None,
    mark_minimum: bool = True,
) -> FieldMinimum | None:
    """Log one field grid in 3-D (table plane) and 2-D (image), with its minimum marked.

    Parameters
    ----------
    values : ndarray, (H, W) float
        ``values[i, j]`` at ``(x_m[j], y_m[i])``; NaN/inf = not evaluated (drawn dark grey).
    x_m, y_m : ndarray, (W,) and (H,) float
        Cell centres in the table frame, metres, evenly spaced.
    stage : int
        Plan stage (1-based).
    name : str
        ``resultant``, ``attractive_<id>``, ``repulsive_<id>``, ...
    minimum_table_m : ndarray, (2,), optional
        The minimum to mark (e.g. the planner's refined one); default the grid's smallest value.
    minimum_value : float, optional
        Its value (default: the grid value there).
    mark_minimum : bool
        Draw the minimum (off for repulsive fields, whose minimum is just a far corner).

    Returns
    -------
    FieldMinimum or None
        What was marked; ``None`` when the grid holds no finite value.
    """
    import rerun as rr

    v = np.asarray(values, dtype=np.float64)
    x_m = np.asarray(x_m, dtype=np.float64).reshape(-1)
    y_m = np.asarray(y_m, dtype=np.float64).reshape(-1)
    if v.shape != (len(y_m), len(x_m)):
        raise ValueError(
            f"field {name!r} has shape {v.shape} but the grid is {len(y_m)} x {len(x_m)} (y, x)"
        )
    y_increasing = len(y_m) < 2 or y_m[-1] > y_m[0]
    img = field_image(v, y_increasing=y_increasing)
    path_2d = ent.field_2d(stage, name)
    path_3d = ent.field_3d(stage, name)
    rec.log(path_2d, rr.Image(img, color_model="RGB"))

    dx = abs(x_m[-1] - x_m[0]) / (len(x_m) - 1) if len(x_m) > 1 else 0.005
    dy = abs(y_m[-1] - y_m[0]) / (len(y_m) - 1) if len(y_m) > 1 else 0.005
    x0, x1 = min(x_m[0], x_m[-1]) - dx / 2, max(x_m[0], x_m[-1]) + dx / 2
    y0, y1 = min(y_m[0], y_m[-1]) - dy / 2, max(y_m[0], y_m[-1]) + dy / 2
    z = FIELD_Z_M
    # The image's top-left pixel (UV 0, 0 in Rerun's convention) is the (xmin, ymax) corner.
    rec.log(
        path_3d,
        rr.Mesh3D(
            vertex_positions=[[x0, y1, z], [x1, y1, z], [x1, y0, z], [x0, y0, z]],
            triangle_indices=[[0, 2, 1], [0, 3, 2]],
            vertex_normals=np.tile([0.0, 0.0, 1.0], (4, 1)),
            vertex_texcoords=[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
            albedo_texture=img,
        ),
    )

    if not mark_minimum or not np.isfinite(v).any():
        return None
    if minimum_table_m is None:
        p, val = grid_minimum(v, x_m, y_m)
    else:
        p = np.asarray(minimum_table_m, dtype=np.float64).reshape(-1)[:2]
        val = float(minimum_value) if minimum_value is not None else float("nan")
    pix = table_to_pixel(p, x_m, y_m)
    text = f"min {val:.4g} at ({p[0]:+.3f}, {p[1]:+.3f}) m"
    rec.log(
        f"{path_3d}/minimum",
        rr.Points3D([[p[0], p[1], 0.002]], colors=[MINIMUM_COLOR], radii=0.006, labels=[text]),
    )
    rec.log(
        f"{path_2d}/minimum",
        rr.Points2D([pix], colors=[MINIMUM_COLOR], radii=3.0, labels=[text]),
    )
    return FieldMinimum(point_table_m=p, value=val, pixel=pix)


def field_name(kind: str, object_id: int) -> str:
    """``attractive_<id>`` / ``repulsive_<id>``: the entity name of one object's field."""
    return f"{kind}_{int(object_id)}"


def log_field_frames(rec: rr.RecordingStream, frames: Sequence[Any]) -> int:
    """Log the field-artifact records of one source frame (one record per plan stage).

    Each record (stage ``field``, see ``docs/artifacts.md``) holds the grid axes ``x_m``/``y_m``,
    ``resultant`` and ``field_<id>`` grids (ny, nx), the ``valid`` mask of placement centres,
    a ``fields`` table (``object_id``, ``kind``, ellipse columns) and meta ``plan_stage``,
    ``grasped_id`` and ``minimum`` (the planner's placement: ``center_table_m``, ``value``).
    Logged per stage: ``resultant`` (minimum marked), ``resultant_feasible`` (the resultant
    where the placement constraints hold, grey elsewhere) and every object's field, each in 3-D
    and 2-D; the objects' ellipses are drawn over the 2-D resultant.

    Returns
    -------
    int
        The number of field grids logged.
    """
    n = 0
    for fr in frames:
        arrays = fr.arrays
        if "resultant" not in arrays or "x_m" not in arrays or "y_m" not in arrays:
            continue
        stage = int(fr.meta.get("plan_stage") or 1)
        x_m, y_m = np.asarray(arrays["x_m"]), np.asarray(arrays["y_m"])
        res = np.asarray(arrays["resultant"], dtype=np.float64)
        mini = fr.meta.get("minimum") or {}
        m_pt = mini.get("center_table_m")
        m_val = mini.get("value")
        log_field(
            rec,
            res,
            x_m=x_m,
            y_m=y_m,
            stage=stage,
            name="resultant",
            minimum_table_m=m_pt,
            minimum_value=m_val,
        )
        n += 1
        if "valid" in arrays:
            feasible = np.where(np.asarray(arrays["valid"]).astype(bool), res, np.nan)
            log_field(
                rec,
                feasible,
                x_m=x_m,
                y_m=y_m,
                stage=stage,
                name="resultant_feasible",
                minimum_table_m=m_pt,
                minimum_value=m_val,
            )
            n += 1
        tab = fr.tables.get("fields", {})
        ids = np.asarray(tab.get("object_id", np.zeros(0, np.int32))).astype(np.int64)
        kinds = np.asarray(tab.get("kind", np.zeros(0, str))).astype(str)
        for oid, kind in zip(ids.tolist(), kinds.tolist(), strict=True):
            grid = arrays.get(f"field_{oid}")
            if grid is None:
                continue
            log_field(
                rec,
                grid,
                x_m=x_m,
                y_m=y_m,
                stage=stage,
                name=field_name(kind, oid),
                mark_minimum=kind == "attractive",
            )
            n += 1
        _log_ellipses_2d(rec, tab, x_m=x_m, y_m=y_m, stage=stage)
    return n


def _log_ellipses_2d(
    rec: rr.RecordingStream, tab: Any, *, x_m: np.ndarray, y_m: np.ndarray, stage: int
) -> None:
    import rerun as rr

    from ecgrasp.viz.colors import id_color
    from ecgrasp.viz.log_objects import ellipse_outline

    ids = np.asarray(tab.get("object_id", np.zeros(0, np.int32))).astype(np.int64)
    if not len(ids):
        return
    centers = np.asarray(tab["ellipse_center_m"], np.float64).reshape(-1, 2)
    axes = np.asarray(tab["ellipse_semi_axes_m"], np.float64).reshape(-1, 2)
    yaws = np.asarray(tab["ellipse_yaw_rad"], np.float64).reshape(-1)
    strips = [
        table_to_pixel(ellipse_outline(centers[k], axes[k], yaws[k])[:, :2], x_m, y_m)
        for k in range(len(ids))
    ]
    kinds = np.asarray(tab.get("kind", np.full(len(ids), ""))).astype(str)
    rec.log(
        f"{ent.field_2d(stage, 'resultant')}/ellipses",
        rr.LineStrips2D(
            strips,
            colors=id_color(ids),
            labels=[f"{k} #{i}" for k, i in zip(kinds.tolist(), ids.tolist(), strict=True)],
            radii=0.5,
            show_labels=False,
        ),
    )
