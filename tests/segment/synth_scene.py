"""Tiny forward model for the segmentation tests: ray-cast boxes and cylinders standing on a
table plane into an organized depth image, with seeded depth noise.

The scene is given in a table frame (z up); the camera looks at it from ``camera_height_m``
above the table, ``camera_back_m`` behind the origin, pitched down at the origin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ecgrasp.camera import CameraIntrinsics
from ecgrasp.transforms import invert_transform, make_transform

KINECT_SD = CameraIntrinsics(width=512, height=424, fx=365.0, fy=365.0, cx=255.5, cy=211.5)


@dataclass(frozen=True)
class Thing:
    kind: str  # "box" | "cylinder"
    center_xy: tuple[float, float]
    size: tuple[float, float, float]  # box: length, width, height; cylinder: d, d, height
    yaw: float = 0.0
    base_z: float = 0.0  # height of its bottom above the table (> 0: hanging over it)


def camera_pose(
    *, height_m: float = 0.9, back_m: float = 0.6, target=(0.0, 0.0, 0.0)
) -> np.ndarray:
    """T_table_from_camera for a camera above/behind the table looking at ``target``."""
    eye = np.array([0.0, -back_m, height_m])
    tgt = np.asarray(target, dtype=float)
    z = tgt - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return make_transform(np.column_stack([x, y, z]), eye)


def render_depth(
    things: list[Thing],
    T_table_from_camera: np.ndarray,
    *,
    intrinsics: CameraIntrinsics = KINECT_SD,
    noise_m: float = 0.0,
    table_half_m: float | None = 0.8,
    floor_z_m: float | None = None,
    extra_tables_m: tuple[tuple[float, float, float, float], ...] = (),
    table_yaw_rad: float = 0.0,
    rng=None,
) -> np.ndarray:
    """(H, W) float32 depth in metres (NaN = nothing hit).

    ``floor_z_m``: an unbounded floor plane at that height (< 0: the table is a board raised
    on it), seen beyond the table's ``table_half_m`` square; ``extra_tables_m``: more rectangles
    ``(xmin, ymin, xmax, ymax)`` of the table plane (another table beside it);
    ``table_yaw_rad``: the table's square turned by that angle about the origin.
    """
    rng = np.random.default_rng(rng)
    w, h = intrinsics.width, intrinsics.height
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    dirs_cam = np.stack(
        [(u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy, np.ones_like(u)],
        axis=-1,
    ).reshape(-1, 3)
    R, o = T_table_from_camera[:3, :3], T_table_from_camera[:3, 3]
    d = dirs_cam @ R.T  # table-frame directions, scaled so that camera z = 1 per unit t
    t_best = np.full(len(d), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -o[2] / d[:, 2]
        hit = np.isfinite(t) & (t > 0)
        if table_half_m is not None:
            p = o + t[:, None] * d
            cy, sy = np.cos(table_yaw_rad), np.sin(table_yaw_rad)
            qx, qy = cy * p[:, 0] + sy * p[:, 1], -sy * p[:, 0] + cy * p[:, 1]
            on = (np.abs(qx) < table_half_m) & (np.abs(qy) < table_half_m)
            for x0, y0, x1, y1 in extra_tables_m:
                on |= (p[:, 0] > x0) & (p[:, 0] < x1) & (p[:, 1] > y0) & (p[:, 1] < y1)
            hit &= on
        t_best = np.where(hit, t, t_best)
        if floor_z_m is not None:
            tf_ = (floor_z_m - o[2]) / d[:, 2]
            t_best = np.where(np.isfinite(tf_) & (tf_ > 0), np.minimum(t_best, tf_), t_best)
        for th in things:
            c, s = np.cos(th.yaw), np.sin(th.yaw)
            Rz = np.array([[c, s, 0], [-s, c, 0], [0, 0, 1.0]])  # table -> object
            oo = Rz @ (o - np.array([*th.center_xy, 0.0]))
            dd = d @ Rz.T
            if th.kind == "box":
                lo = np.array([-th.size[0] / 2, -th.size[1] / 2, th.base_z])
                hi = np.array([th.size[0] / 2, th.size[1] / 2, th.base_z + th.size[2]])
                t1 = (lo - oo) / dd
                t2 = (hi - oo) / dd
                tn = np.nanmax(np.minimum(t1, t2), axis=1)
                tf = np.nanmin(np.maximum(t1, t2), axis=1)
                ok = (tn <= tf) & (tn > 0)
                tt = np.where(ok, tn, np.inf)
            else:
                r = th.size[0] / 2
                a = dd[:, 0] ** 2 + dd[:, 1] ** 2
                b = 2 * (oo[0] * dd[:, 0] + oo[1] * dd[:, 1])
                cc = oo[0] ** 2 + oo[1] ** 2 - r * r
                disc = b * b - 4 * a * cc
                ts = (-b - np.sqrt(disc)) / (2 * a)
                zs = oo[2] + ts * dd[:, 2]
                side = (disc >= 0) & (ts > 0) & (zs >= th.base_z) & (zs <= th.base_z + th.size[2])
                tc = (th.base_z + th.size[2] - oo[2]) / dd[:, 2]
                pc = oo[None, :2] + tc[:, None] * dd[:, :2]
                cap = (tc > 0) & ((pc**2).sum(axis=1) <= r * r)
                tt = np.minimum(np.where(side, ts, np.inf), np.where(cap, tc, np.inf))
            t_best = np.minimum(t_best, tt)
    depth = np.where(np.isfinite(t_best), t_best, np.nan).reshape(h, w)  # camera z = t
    if noise_m > 0:
        depth = depth + rng.normal(0.0, noise_m, size=depth.shape) * (depth / 1.0) ** 2
    return depth.astype(np.float32)


def T_camera_from_table(T_table_from_camera: np.ndarray) -> np.ndarray:
    return invert_transform(T_table_from_camera)
