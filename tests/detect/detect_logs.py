"""A tiny ROS 2 MCAP log for the detect stage tests: coffee.png over a synthetic table depth.

coffee.png lies in ../shared/reference/detector and the uois frames in ../shared/realdata: a
test that loads them is marked ``realdata("reference/detector")``, ``realdata`` or both.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from shared_data import REALDATA as REALDATA_DIR
from shared_data import REFERENCE_DETECTOR as REFERENCE_DIR

from ecgrasp.camera import CameraIntrinsics

SEC = 1_000_000_000
T0 = 1_700_000_000 * SEC
TABLE_BOX = (60, 150, 540, 400)  # x0, y0, x1, y1 of the table pixels (end exclusive)


def table_depth_m(width: int, height: int, intr: CameraIntrinsics, *, rng: int = 0) -> np.ndarray:
    """Depth of a table plane 0.8 m below a camera pitched 50° down, only inside TABLE_BOX.

    Outside the box there is no reading (NaN); the plane is ``n·p + d = 0`` with
    ``n = (0, -cos 50°, -sin 50°)`` (towards the camera) and ``d = 0.8``.
    """
    g = np.random.default_rng(rng)
    a = np.radians(50.0)
    n = np.array([0.0, -np.cos(a), -np.sin(a)])
    u, v = np.meshgrid(np.arange(width), np.arange(height))
    ray = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u, float)], -1)
    z = 0.8 / -(ray @ n)  # n·(z ray) + d = 0
    depth = np.full((height, width), np.nan, np.float32)
    x0, y0, x1, y1 = TABLE_BOX
    depth[y0:y1, x0:x1] = z[y0:y1, x0:x1] + g.normal(0, 0.002, (y1 - y0, x1 - x0))
    return depth


def intrinsics(width: int, height: int) -> CameraIntrinsics:
    return CameraIntrinsics(
        width=width, height=height, fx=500.0, fy=500.0, cx=width / 2, cy=height / 2
    )


def write_log(path: Path, images_rgb: list[np.ndarray], *, with_table: bool = True) -> Path:
    """A ROS 2 MCAP with one rgb8 colour + 16UC1 depth + camera info per image.

    ``with_table=False``: a depth image without any reading (no table to find).
    """
    from ecgrasp.io.ros2_writer import Ros2McapWriter

    h, w = images_rgb[0].shape[:2]
    intr = intrinsics(w, h)
    depth = table_depth_m(w, h, intr) if with_table else np.full((h, w), np.nan, np.float32)
    depth_mm = np.where(np.isfinite(depth), np.round(depth * 1000), 0).astype(np.uint16)
    with Ros2McapWriter(str(path)) as wr:
        for k, im in enumerate(images_rgb):
            t = T0 + k * SEC
            wr.write_image("/camera/color/image_raw", im, encoding="rgb8", t_ns=t, frame_id="cam")
            wr.write_image(
                "/camera/aligned_depth_to_color/image_raw",
                depth_mm,
                encoding="16UC1",
                t_ns=t,
                frame_id="cam",
            )
            wr.write_camera_info(
                "/camera/aligned_depth_to_color/camera_info", intr, t_ns=t, frame_id="cam"
            )
    return path


def load_reference_image(key: str) -> np.ndarray:
    """RGB uint8 image of a ``reference_detections.json`` key: ``coffee.png`` (in
    reference/detector) or ``uois/image_000k.npy`` (in realdata)."""
    import cv2

    if key.endswith(".png"):
        return cv2.cvtColor(cv2.imread(str(REFERENCE_DIR / key)), cv2.COLOR_BGR2RGB)
    return np.load(REALDATA_DIR / key, allow_pickle=True).item()["rgb"]
