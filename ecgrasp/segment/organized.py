"""The organized cloud of one depth image, stored component-major: a (3, H, W) array viewed as
(H, W, 3), so that every ``[..., k]`` is contiguous (3-10x faster arithmetic than interleaved
storage)."""

from __future__ import annotations

import numpy as np

from ecgrasp.camera import CameraIntrinsics


def back_project_planar(depth_m: np.ndarray, intrinsics: CameraIntrinsics) -> np.ndarray:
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


def transform_planar(T: np.ndarray, pts: np.ndarray) -> np.ndarray:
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
