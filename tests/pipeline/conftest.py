"""Small logs for the end-to-end tests: simulated scenes and hand-made degenerate frames."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ecgrasp.camera import CameraIntrinsics
from ecgrasp.io.ros2_writer import Ros2McapWriter

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "sample_data" / "experiment3.mcap"
K_SD = CameraIntrinsics(width=512, height=424, fx=365.5, fy=365.5, cx=254.9, cy=205.4)


def write_depth_log(path: Path, depths_m: list[np.ndarray], *, intrinsics=K_SD) -> Path:
    """A RealSense-style ROS 2 MCAP with the given depth frames and a grey colour image."""
    with open(path, "wb") as f, Ros2McapWriter(f) as w:
        for k, d in enumerate(depths_m):
            t = 1_000_000_000 + k * 33_333_333
            mm = np.nan_to_num(np.asarray(d) * 1000.0, nan=0.0).clip(0, 65535).astype(np.uint16)
            color = np.full((*mm.shape, 3), 128, np.uint8)
            w.write_image("/camera/color/image_raw", color, encoding="rgb8", t_ns=t, frame_id="cam")
            w.write_image(
                "/camera/aligned_depth_to_color/image_raw",
                mm,
                encoding="16UC1",
                t_ns=t,
                frame_id="cam",
            )
            w.write_camera_info("/camera/color/camera_info", intrinsics, t_ns=t, frame_id="cam")
    return path


def plane_depth(intrinsics=K_SD, *, height_m=0.8, tilt_deg=50.0) -> np.ndarray:
    """Depth of an infinite table seen by a camera ``height_m`` above it, tilted down."""
    u, v = np.meshgrid(np.arange(intrinsics.width), np.arange(intrinsics.height))
    x = (u - intrinsics.cx) / intrinsics.fx
    y = (v - intrinsics.cy) / intrinsics.fy
    t = np.deg2rad(tilt_deg)
    # table normal in the camera frame (camera y down, z forward, pitched down by t)
    n = np.array([0.0, -np.cos(t), -np.sin(t)])
    denom = x * n[0] + y * n[1] + n[2]
    with np.errstate(divide="ignore", invalid="ignore"):
        z = -height_m / denom
    z[(z <= 0) | (z > 4.0)] = np.nan
    return z.astype(np.float32)


@pytest.fixture(scope="session")
def simulated_logs(tmp_path_factory) -> list[Path]:
    """Five one-frame simulated random scenes (rendered once per session)."""
    from ecgrasp.simulate import random_layout
    from ecgrasp.simulate.recorder import record_scene

    d = tmp_path_factory.mktemp("sim")
    out = []
    for seed in range(5):
        scene = random_layout(5, rng=seed)
        p = d / f"scene_{seed:02d}.mcap"
        record_scene(scene, p, frames=2, seed=seed)
        out.append(p)
    return out


@pytest.fixture
def depth_log():
    """``depth_log(path, depths_m)`` writes a log (see :func:`write_depth_log`)."""
    return write_depth_log


@pytest.fixture
def table_depth():
    """A (424, 512) depth image of a bare table (see :func:`plane_depth`)."""
    return plane_depth()
