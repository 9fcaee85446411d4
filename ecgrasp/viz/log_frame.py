"""The camera of one frame: pinhole, colour image and depth image, placed in the 3-D world.

The world is the table frame when the stages found the table (``T_table_from_camera``), else the
robot base frame when the log has extrinsics, else the camera optical frame itself. Placing the
camera by that transform makes the ``DepthImage`` back-project into the 3-D view exactly where
the stages' points are.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ecgrasp.camera import CameraIntrinsics, RGBDFrame
from ecgrasp.viz import entities as ent

if TYPE_CHECKING:
    import rerun as rr

WORLD_TABLE = "table"
WORLD_BASE = "base"
WORLD_CAMERA = "camera"

# Where the image plane of the frustum is drawn, metres in front of the camera.
IMAGE_PLANE_DISTANCE_M = 0.08


def log_world(
    rec: rr.RecordingStream, *, world_frame: str, T_world_from_base: np.ndarray | None = None
) -> None:
    """Static set-up of the world: its axis convention and, when known, the base frame.

    Parameters
    ----------
    world_frame : {"table", "base", "camera"}
        What the ``world`` entity is. Table and base are Z-up; the camera optical frame is
        x right, y down, z forward (RDF).
    T_world_from_base : ndarray, (4, 4) float, optional
        Pose of the robot base in the world, metres; drawn as axes at ``world/base``.
    """
    import rerun as rr

    if world_frame not in (WORLD_TABLE, WORLD_BASE, WORLD_CAMERA):
        raise ValueError(f"world_frame must be table, base or camera, not {world_frame!r}")
    coords = (
        rr.ViewCoordinates.RDF
        if world_frame == WORLD_CAMERA
        else rr.ViewCoordinates.RIGHT_HAND_Z_UP
    )
    rec.log(ent.WORLD, coords, static=True)
    if T_world_from_base is not None:
        T = np.asarray(T_world_from_base, dtype=np.float64)
        rec.log(
            ent.BASE,
            rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]),
            rr.TransformAxes3D(0.1, show_frame=False),
            static=True,
        )


def log_camera(
    rec: rr.RecordingStream,
    *,
    intrinsics: CameraIntrinsics,
    T_world_from_camera: np.ndarray | None = None,
    color_rgb: np.ndarray | None = None,
    depth_m: np.ndarray | None = None,
) -> None:
    """Log the camera pose, its pinhole model and (optionally) its images at the current time.

    Parameters
    ----------
    intrinsics : CameraIntrinsics
        Of the (registered) colour and depth images.
    T_world_from_camera : ndarray, (4, 4) float, optional
        Camera optical frame → world, metres; ``None`` leaves the previous pose (or the
        identity when the world is the camera frame).
    color_rgb : ndarray, (H, W, 3) uint8, optional
        Colour image, RGB order.
    depth_m : ndarray, (H, W) float, optional
        Depth along the optical axis, metres, NaN/0 = no reading. Logged as millimetres
        (uint16, ``meter=1000``): half the size of float32 and exact for Kinect/RealSense data.
    """
    import rerun as rr

    if T_world_from_camera is not None:
        T = np.asarray(T_world_from_camera, dtype=np.float64)
        rec.log(ent.CAMERA, rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
    rec.log(
        ent.CAMERA,
        rr.Pinhole(
            image_from_camera=intrinsics.K,
            resolution=[intrinsics.width, intrinsics.height],
            camera_xyz=rr.ViewCoordinates.RDF,
            image_plane_distance=IMAGE_PLANE_DISTANCE_M,
        ),
    )
    if color_rgb is not None:
        rec.log(ent.COLOR, rr.Image(np.asarray(color_rgb, dtype=np.uint8), color_model="RGB"))
    if depth_m is not None:
        # Grey: the depth cloud is the backdrop; the objects carry the colours in 3-D.
        rec.log(
            ent.DEPTH,
            rr.DepthImage(depth_to_mm(depth_m), meter=1000.0, colormap="grayscale"),
        )


def log_rgbd_frame(
    rec: rr.RecordingStream, frame: RGBDFrame, *, T_world_from_camera: np.ndarray | None = None
) -> None:
    """Log an :class:`~ecgrasp.camera.RGBDFrame`'s camera, colour and depth at the current time."""
    log_camera(
        rec,
        intrinsics=frame.intrinsics,
        T_world_from_camera=T_world_from_camera,
        color_rgb=frame.color_rgb,
        depth_m=frame.depth_m,
    )


def depth_to_mm(depth_m: np.ndarray) -> np.ndarray:
    """(H, W) uint16 millimetres of a depth image in metres; NaN, ≤ 0 and > 65.535 m → 0."""
    d = np.asarray(depth_m, dtype=np.float64)
    ok = np.isfinite(d) & (d > 0) & (d < 65.535)
    return np.where(ok, np.round(np.where(ok, d, 0.0) * 1000.0), 0).astype(np.uint16)
