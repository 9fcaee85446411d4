"""Fitted objects: oriented 3-D boxes, envelope rectangles Rs and ellipses El on the table.

Everything is in the table frame (the world of a recording that has a fit stage): boxes stand on
z = 0 with their centre at half height; rectangles and ellipses lie in the table plane, lifted
1 mm so they are not hidden by the plane.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from ecgrasp.viz import entities as ent
from ecgrasp.viz.colors import id_color
from ecgrasp.viz.log_segment import object_class_name

if TYPE_CHECKING:
    import rerun as rr

# Points per ellipse outline (closed: the first point is repeated at the end).
ELLIPSE_SEGMENTS = 72
LIFT_M = 0.001


def yaw_quaternion_xyzw(yaw_rad: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions (x, y, z, w) of rotations about +Z by ``yaw_rad`` (N,)."""
    half = 0.5 * np.asarray(yaw_rad, dtype=np.float64).reshape(-1)
    q = np.zeros((len(half), 4))
    q[:, 2] = np.sin(half)
    q[:, 3] = np.cos(half)
    return q


def ellipse_outline(
    center_m: np.ndarray, semi_axes_m: np.ndarray, yaw_rad: float, *, z_m: float = LIFT_M
) -> np.ndarray:
    """(ELLIPSE_SEGMENTS + 1, 3) closed outline of an ellipse in the plane z = ``z_m``.

    ``center_m`` (2,), ``semi_axes_m`` (a, b) along the ellipse's own x (at ``yaw_rad`` from the
    table X axis) and y.
    """
    t = np.linspace(0.0, 2.0 * np.pi, ELLIPSE_SEGMENTS + 1)
    a, b = (float(v) for v in semi_axes_m)
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    u, v = a * np.cos(t), b * np.sin(t)
    out = np.empty((len(t), 3))
    out[:, 0] = center_m[0] + c * u - s * v
    out[:, 1] = center_m[1] + s * u + c * v
    out[:, 2] = z_m
    out[-1] = out[0]
    return out


def rectangle_outline(corners_m: np.ndarray, *, z_m: float = LIFT_M) -> np.ndarray:
    """(5, 3) closed outline of a (4, 2) corner list in the plane z = ``z_m``."""
    c = np.asarray(corners_m, dtype=np.float64).reshape(4, 2)
    out = np.empty((5, 3))
    out[:4, :2] = c
    out[4, :2] = c[0]
    out[:, 2] = z_m
    return out


def object_label(label: str, object_id: int, height_m: float) -> str:
    """The text on an object's box: class, id and height, e.g. ``"cup #2, h 9.6 cm"``."""
    return f"{object_class_name(object_id, label)}, h {100.0 * float(height_m):.1f} cm"


def log_objects(rec: rr.RecordingStream, objects: Mapping[str, np.ndarray]) -> int:
    """Log one frame's objects table (contract item 4) at the current time.

    Parameters
    ----------
    objects : mapping
        Columns ``id`` (N,), ``label`` (N,), ``center_table_m`` (N, 3), ``yaw_rad`` (N,),
        ``size_m`` (N, 3) (length, width, height), ``corners_table_m`` (N, 4, 2),
        ``ellipse_center_m`` (N, 2), ``ellipse_semi_axes_m`` (N, 2), ``ellipse_yaw_rad`` (N,);
        metres and radians in the table frame.

    Returns
    -------
    int
        The number of objects logged (zero rows clears the previous frame's).
    """
    import rerun as rr

    ids = np.asarray(objects.get("id", np.zeros(0, np.int32))).astype(np.int64).reshape(-1)
    n = len(ids)
    labels = np.asarray(objects.get("label", np.full(n, "unknown"))).astype(str).reshape(-1)
    centers = np.asarray(objects.get("center_table_m", np.zeros((n, 3))), np.float64).reshape(n, 3)
    yaws = np.asarray(objects.get("yaw_rad", np.zeros(n)), np.float64).reshape(n)
    sizes = np.asarray(objects.get("size_m", np.zeros((n, 3))), np.float64).reshape(n, 3)
    corners = np.asarray(objects.get("corners_table_m", np.zeros((n, 4, 2))), np.float64)
    e_centers = np.asarray(objects.get("ellipse_center_m", centers[:, :2]), np.float64)
    e_axes = np.asarray(objects.get("ellipse_semi_axes_m", np.zeros((n, 2))), np.float64)
    e_yaws = np.asarray(objects.get("ellipse_yaw_rad", yaws), np.float64).reshape(n)

    colors = id_color(ids) if n else np.zeros((0, 3), np.uint8)
    texts = [
        object_label(lab, i, h) for lab, i, h in zip(labels, ids.tolist(), sizes[:, 2], strict=True)
    ]
    rec.log(
        ent.OBJECT_BOXES,
        rr.Boxes3D(
            centers=centers,
            half_sizes=0.5 * sizes,
            quaternions=yaw_quaternion_xyzw(yaws),
            colors=colors,
            labels=texts,
            show_labels=True,
            class_ids=ids.astype(np.uint16),
        ),
    )
    rec.log(
        ent.OBJECT_ENVELOPES,
        rr.LineStrips3D(
            [rectangle_outline(corners[k]) for k in range(n)],
            colors=colors,
            radii=0.0015,
        ),
    )
    rec.log(
        ent.OBJECT_ELLIPSES,
        rr.LineStrips3D(
            [ellipse_outline(e_centers[k], e_axes[k], e_yaws[k]) for k in range(n)],
            colors=colors,
            radii=0.0015,
        ),
    )
    return n
