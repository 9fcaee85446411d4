"""The table frame O_d X_d Y_d Z_d from the fitted plane (BRIEF.md, "Frames").

Z_d is the plane normal pointing to the camera side. With extrinsics, X_d is the base X axis
projected onto the plane and O_d the base origin projected onto the plane (so the table frame's
XY is the base XY when the table is level in the base frame). Without extrinsics, X_d is the
camera's x axis (image right) projected onto the plane and O_d the foot of the camera on it, so
that Y_d points away from the camera.
"""

from __future__ import annotations

import numpy as np

from ecgrasp.transforms import invert_transform, make_transform


def _frame_from_axis(z: np.ndarray, x_hint: np.ndarray, origin: np.ndarray) -> np.ndarray:
    x = x_hint - (x_hint @ z) * z
    nx = np.linalg.norm(x)
    if nx < 1e-6:  # hint along the normal: take any perpendicular axis, deterministically
        alt = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
        x = alt - (alt @ z) * z
        nx = np.linalg.norm(x)
    x = x / nx
    y = np.cross(z, x)
    return make_transform(np.column_stack([x, y, z]), origin)


def table_frame(
    plane_cam: np.ndarray, *, T_base_from_camera: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray | None]:
    """The table frame of a plane.

    Parameters
    ----------
    plane_cam : ndarray, (4,) float
        ``[nx, ny, nz, d]`` in the camera frame, unit normal towards the camera (``d > 0``).
    T_base_from_camera : ndarray, (4, 4), optional
        Extrinsics; without them the frame hangs under the camera.

    Returns
    -------
    T_table_from_camera : ndarray, (4, 4) float64
    T_base_from_table : ndarray, (4, 4) float64 or None
        ``None`` without extrinsics.
    """
    plane = np.asarray(plane_cam, dtype=np.float64)
    n = plane[:3] / np.linalg.norm(plane[:3])
    d = plane[3] / np.linalg.norm(plane[:3])
    if d < 0:
        n, d = -n, -d
    if T_base_from_camera is None:
        # foot of the camera centre (origin) on the plane: p = -d n
        T_camera_from_table = _frame_from_axis(n, np.array([1.0, 0.0, 0.0]), -d * n)
        return invert_transform(T_camera_from_table), None
    T_bc = np.asarray(T_base_from_camera, dtype=np.float64)
    R_bc, t_bc = T_bc[:3, :3], T_bc[:3, 3]
    n_b = R_bc @ n
    # plane in the base frame: n_b·p + d_b = 0 with p_cam = R^T (p_b - t)
    d_b = d - n_b @ t_bc
    origin_b = -d_b * n_b  # base origin projected onto the plane
    T_base_from_table = _frame_from_axis(n_b, np.array([1.0, 0.0, 0.0]), origin_b)
    T_table_from_camera = invert_transform(T_base_from_table) @ T_bc
    return T_table_from_camera, T_base_from_table
