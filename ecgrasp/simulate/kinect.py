"""Kinect v2 sensor geometry as recorded by iai_kinect2: intrinsics, frames and topic names.

The numbers are those of a typical Kinect v2 (``kinect2_bridge`` defaults / factory
calibration); the ``sd`` stream is the depth camera's 512x424 grid with the colour image
registered to it, the ``qhd`` stream is the colour camera's 1920x1080 grid halved, with the depth
registered to it.
"""

from __future__ import annotations

import numpy as np

from ecgrasp.camera import CameraIntrinsics
from ecgrasp.transforms import make_transform

#: Depth (IR) camera, 512x424: what ``/kinect2/sd/camera_info`` reports.
SD_INTRINSICS = CameraIntrinsics(
    width=512,
    height=424,
    fx=365.5,
    fy=365.5,
    cx=254.9,
    cy=205.4,
    distortion_model="plumb_bob",
    distortion=(0.0, 0.0, 0.0, 0.0, 0.0),
)

#: Colour camera at quarter HD, 960x540: the HD calibration (fx = fy = 1081.37, cx = 959.5,
#: cy = 539.5) halved with the pixel-centre convention, as ``/kinect2/qhd/camera_info`` reports.
QHD_INTRINSICS = CameraIntrinsics(
    width=960,
    height=540,
    fx=540.686,
    fy=540.686,
    cx=479.75,
    cy=269.75,
    distortion_model="plumb_bob",
    distortion=(0.0, 0.0, 0.0, 0.0, 0.0),
)

RESOLUTIONS = ("sd", "qhd")

BASE_FRAME = "base_link"
LINK_FRAME = "kinect2_link"
RGB_OPTICAL_FRAME = "kinect2_rgb_optical_frame"
IR_OPTICAL_FRAME = "kinect2_ir_optical_frame"

#: kinect2_link (x forward, y left, z up) from the colour optical frame (x right, y down,
#: z forward): a pure rotation, as kinect2_bridge publishes it.
T_LINK_FROM_RGB = make_transform(
    np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]), np.zeros(3)
)

#: Colour optical frame from the IR (depth) optical frame: the IR camera sits 5.2 cm to the
#: right of the colour camera (x of the optical frame); rotation taken as identity.
T_RGB_FROM_IR = make_transform(np.eye(3), np.array([0.052, 0.0, 0.0]))

#: Valid range of the Kinect v2 depth camera, metres (readings outside are 0 = no reading).
MIN_RANGE_M = 0.5
MAX_RANGE_M = 4.5


def intrinsics_for(resolution: str) -> CameraIntrinsics:
    """Intrinsics of the ``sd`` or ``qhd`` stream."""
    if resolution == "sd":
        return SD_INTRINSICS
    if resolution == "qhd":
        return QHD_INTRINSICS
    raise ValueError(f"resolution must be one of {RESOLUTIONS}, got {resolution!r}")


def optical_frame_for(resolution: str) -> str:
    """The frame id of the registered images of a stream (``sd`` = IR, ``qhd`` = colour)."""
    intrinsics_for(resolution)
    return IR_OPTICAL_FRAME if resolution == "sd" else RGB_OPTICAL_FRAME


def topics_for(resolution: str) -> dict[str, str]:
    """iai_kinect2 topic names of a stream: keys ``color``, ``depth``, ``info``."""
    intrinsics_for(resolution)
    return {
        "color": f"/kinect2/{resolution}/image_color_rect",
        "depth": f"/kinect2/{resolution}/image_depth_rect",
        "info": f"/kinect2/{resolution}/camera_info",
    }
