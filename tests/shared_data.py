"""Where the data that the project may not ship lies: ``../shared`` beside the clone.

The real RGB-D frames (``realdata/``) and the reference detector (``reference/detector/``) belong
to others and are never copied into the repository (see their READMEs). Tests reach them only
through the paths below, and every test that needs them carries ``@pytest.mark.realdata``; the
top-level ``conftest.py`` skips those tests, with one line saying what is missing and where it
was expected, when the folder is not there. ``ECGRASP_SHARED_DIR`` points elsewhere (a
non-existent folder shows what a clone without the data sees). See docs/testing.md.
"""

from __future__ import annotations

import os
from pathlib import Path

ENV_VAR = "ECGRASP_SHARED_DIR"
ROOT = Path(__file__).resolve().parents[1]
DEFAULT_SHARED = ROOT.parent / "shared"


def shared_dir() -> Path:
    """The shared folder: ``$ECGRASP_SHARED_DIR`` when set, else ``<project root>/../shared``."""
    env = os.environ.get(ENV_VAR)
    # abspath, not resolve: a symlinked ../shared keeps its name in the messages
    return Path(os.path.abspath(Path(env).expanduser() if env else DEFAULT_SHARED))


SHARED = shared_dir()
REALDATA = SHARED / "realdata"
UOIS = REALDATA / "uois"  # image_0000.npy ... image_0008.npy, camera_params.json
GRASPNET_DIR = REALDATA / "6dof-graspnet"  # <object>.npy, one object per frame with its points
PCL_GRABBER = REALDATA / "pcl-grabber"  # frame_<stamp>_{rgb,depth}.tiff
ROS = REALDATA / "ros"
ROS2_LOG = ROS / "uois_rgbd_ros2"  # rosbag2 directory (MCAP storage)
ROS1_BAG = ROS / "uois_rgbd_ros1.bag"
REFERENCE_DETECTOR = SHARED / "reference" / "detector"  # the ONNX oracle's detections, coffee.png

# What a ``realdata`` marker may name (its arguments; none means "realdata").
DATASETS = {"realdata": REALDATA, "reference/detector": REFERENCE_DETECTOR}
MARKER = "realdata"


def _label(path: Path) -> str:
    """How a message names ``path``: relative to the default place unless the variable is set."""
    if os.environ.get(ENV_VAR):
        rel = path.relative_to(SHARED)
        return f"${ENV_VAR}" + ("" if rel == Path() else f"/{rel.as_posix()}")
    return "../" + path.relative_to(SHARED.parent).as_posix()


def missing(names: tuple[str, ...] = ("realdata",)) -> list[Path]:
    """The folders of ``names`` (keys of DATASETS) that are not there; the shared folder itself
    stands for all of them when it is missing."""
    unknown = [n for n in names if n not in DATASETS]
    if unknown:
        raise ValueError(f"realdata marker names {unknown}; known: {sorted(DATASETS)}")
    if not SHARED.is_dir():
        return [SHARED]
    return [DATASETS[n] for n in names if not DATASETS[n].is_dir()]


def describe(paths: list[Path]) -> str:
    """``"../shared not found at /abs/shared"`` for each path, joined by ``; ``."""
    return "; ".join(f"{_label(p)} not found at {p}" for p in paths)


def skip_reason(paths: list[Path]) -> str:
    """The one-line reason of a skipped ``realdata`` test."""
    return f"{MARKER}: {describe(paths)} (set {ENV_VAR}; see docs/testing.md)"


def require(*names: str) -> None:
    """Skip the calling test or fixture, with the marker's reason, when ``names`` are missing."""
    import pytest

    gone = missing(names or ("realdata",))
    if gone:
        pytest.skip(skip_reason(gone))


# -- the real still frames, loaded as the tests use them: (depth_m, intrinsics, rgb) -------------


def uois_frame(i: int):
    """uois frame ``i`` (0-8): depth in metres (float32), its CameraIntrinsics, RGB uint8."""
    import json

    import numpy as np

    from ecgrasp.camera import CameraIntrinsics

    cp = json.loads((UOIS / "camera_params.json").read_text())
    K = CameraIntrinsics(640, 480, cp["fx"], cp["fy"], cp["x_offset"], cp["y_offset"])
    d = np.load(UOIS / f"image_{i:04d}.npy", allow_pickle=True).item()
    return d["depth"].astype(np.float32) / 1000.0, K, d["rgb"]


def pcl_grabber_paths() -> list[str]:
    """The pcl-grabber depth TIFFs, sorted (their RGB TIFFs lie beside them)."""
    import glob

    return sorted(glob.glob(str(PCL_GRABBER / "*_depth.tiff")))


def pcl_grabber_frame(path: str):
    """A pcl-grabber frame from its depth TIFF: depth in metres (the TIFF is in mm), the
    OpenNI intrinsics (fx = fy = 525, cx = 320, cy = 240), RGB uint8."""
    import cv2
    import numpy as np

    from ecgrasp.camera import CameraIntrinsics

    depth = cv2.imread(path, cv2.IMREAD_UNCHANGED).astype(np.float32) / 1000.0
    K = CameraIntrinsics(640, 480, 525.0, 525.0, 320.0, 240.0)
    bgr = cv2.imread(path.replace("_depth.tiff", "_rgb.tiff"), cv2.IMREAD_UNCHANGED)
    return depth, K, cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def graspnet_frame(path: Path):
    """A 6dof-graspnet frame (``<object>.npy``): depth in metres, intrinsics, RGB uint8."""
    import numpy as np

    from ecgrasp.camera import CameraIntrinsics

    d = np.load(path, allow_pickle=True, encoding="latin1").item()
    Km = d["intrinsics_matrix"]
    K = CameraIntrinsics(640, 480, Km[0, 0], Km[1, 1], Km[0, 2], Km[1, 2])
    return d["depth"], K, d["image"]
