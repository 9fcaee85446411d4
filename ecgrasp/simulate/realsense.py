"""RealSense D435-style stereo camera geometry: the colour camera, its two infrared imagers.

The ``d435`` stream is what ``realsense2_camera`` publishes with ``align_depth`` on: the colour
camera's 640x480 grid, with the depth (computed by the two infrared imagers) registered to it.
The numbers are those of a typical D435: colour intrinsics at 640x480 (fx = fy ≈ 615), the
imagers 50 mm apart, the left imager (the depth origin) 15 mm left of the colour camera, and
the depth module's focal length in its 1280x720 mode (fx ≈ 640 px, the mode Intel recommends
for accuracy), which sets the disparity.

Frame: the scene's camera pose is the colour optical frame (x right, y down, z forward); the
imagers lie on its x axis.
"""

from __future__ import annotations

import numpy as np

from ecgrasp.camera import CameraIntrinsics

#: The stream names accepted by the renderer beside the Kinect's ``sd`` and ``qhd``: the
#: colour camera at 640x480 and at 1280x720 (its HD mode, a wider view).
STREAM = "d435"
STREAM_HD = "d435_hd"

#: Colour camera, 640x480: what ``/camera/color/camera_info`` reports (distortion rectified).
COLOR_INTRINSICS = CameraIntrinsics(
    width=640,
    height=480,
    fx=615.0,
    fy=615.0,
    cx=319.5,
    cy=239.5,
    distortion_model="plumb_bob",
    distortion=(0.0, 0.0, 0.0, 0.0, 0.0),
)

#: Colour camera, 1280x720 (a 69 x 42 degree view).
COLOR_INTRINSICS_HD = CameraIntrinsics(
    width=1280,
    height=720,
    fx=920.0,
    fy=920.0,
    cx=639.5,
    cy=359.5,
    distortion_model="plumb_bob",
    distortion=(0.0, 0.0, 0.0, 0.0, 0.0),
)

#: Positions of the left (depth origin) and right infrared imagers in the colour optical
#: frame, metres: 15 mm to the left and 35 mm to the right of the colour camera.
LEFT_IMAGER_IN_COLOR_M = np.array([-0.015, 0.0, 0.0])
RIGHT_IMAGER_IN_COLOR_M = np.array([0.035, 0.0, 0.0])

#: Stereo baseline (m) and the depth imagers' focal length (px) of the 1280x720 depth mode.
BASELINE_M = 0.050
DEPTH_FOCAL_PX = 640.0

COLOR_OPTICAL_FRAME = "camera_color_optical_frame"

#: ``realsense2_camera`` topic names with ``align_depth`` on.
TOPICS = {
    "color": "/camera/color/image_raw",
    "depth": "/camera/aligned_depth_to_color/image_raw",
    "info": "/camera/color/camera_info",
}
