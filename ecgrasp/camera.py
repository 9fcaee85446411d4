"""Camera model and the RGB-D frame record that flows from the log readers to the stages."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of a (registered) RGB-D camera.

    Attributes
    ----------
    width, height : int
        Image size in pixels.
    fx, fy, cx, cy : float
        Focal lengths and principal point in pixels (ROS ``CameraInfo.k``).
    distortion_model : str
        ROS distortion model name (``plumb_bob``, ...); informative only: ecgrasp expects
        rectified images.
    distortion : tuple of float
        Distortion coefficients (ROS ``CameraInfo.d``).
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion_model: str = ""
    distortion: tuple[float, ...] = ()

    @property
    def K(self) -> np.ndarray:
        """(3, 3) float64 camera matrix."""
        return np.array(
            [[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]], dtype=np.float64
        )

    def scaled(self, width: int, height: int) -> CameraIntrinsics:
        """The same camera at another resolution (pixel-centre convention, ROS style)."""
        sx = width / self.width
        sy = height / self.height
        return CameraIntrinsics(
            width=width,
            height=height,
            fx=self.fx * sx,
            fy=self.fy * sy,
            cx=(self.cx + 0.5) * sx - 0.5,
            cy=(self.cy + 0.5) * sy - 0.5,
            distortion_model=self.distortion_model,
            distortion=self.distortion,
        )

    def to_dict(self) -> dict:
        return {
            "width": self.width,
            "height": self.height,
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
            "distortion_model": self.distortion_model,
            "distortion": list(self.distortion),
        }

    @classmethod
    def from_dict(cls, d: dict) -> CameraIntrinsics:
        return cls(
            width=int(d["width"]),
            height=int(d["height"]),
            fx=float(d["fx"]),
            fy=float(d["fy"]),
            cx=float(d["cx"]),
            cy=float(d["cy"]),
            distortion_model=str(d.get("distortion_model", "")),
            distortion=tuple(float(x) for x in d.get("distortion", ())),
        )


#: Largest image side ecgrasp accepts, pixels (the largest supported depth sensors are
#: 1024 x 1024; colour up to 4096 x 3072; this leaves a margin for others)
MAX_IMAGE_SIDE_PX = 8192
#: How far outside the image the principal point may lie, as a fraction of the image's size
#: (an off-centre crop keeps its principal point; beyond half an image it is no camera)
PRINCIPAL_POINT_MARGIN = 0.5


def intrinsics_problem(K: CameraIntrinsics) -> str | None:
    """What is wrong with ``K`` as a pinhole camera, naming the field and its value; None when
    nothing is: the size 1..MAX_IMAGE_SIDE_PX pixels, fx and fy finite and > 0, cx and cy
    finite and within PRINCIPAL_POINT_MARGIN of the image on each side, distortion finite."""
    import math

    for name in ("width", "height"):
        v = getattr(K, name)
        if not 1 <= v <= MAX_IMAGE_SIDE_PX:
            return f"{name} = {v} (expected 1 to {MAX_IMAGE_SIDE_PX} pixels)"
    for name in ("fx", "fy"):
        v = float(getattr(K, name))
        if not (math.isfinite(v) and v > 0):
            return f"{name} = {v:g} (expected a focal length > 0, in pixels)"
    for name, size in (("cx", K.width), ("cy", K.height)):
        v = float(getattr(K, name))
        lo, hi = -PRINCIPAL_POINT_MARGIN * size, (1 + PRINCIPAL_POINT_MARGIN) * size
        if not (math.isfinite(v) and lo <= v <= hi):
            return f"{name} = {v:g} (expected a principal point near the {size}-pixel image)"
    bad = [v for v in K.distortion if not math.isfinite(float(v))]
    if bad:
        return f"distortion has the non-finite value {bad[0]}"
    return None


@dataclass(frozen=True, eq=False)
class RGBDFrame:
    """One registered colour + depth frame from a log.

    Attributes
    ----------
    index : int
        0-based index of the frame in the log (after colour/depth pairing).
    log_time_ns : int
        Timestamp of the depth image (header stamp, else log time), integer nanoseconds.
    color_rgb : ndarray, (H, W, 3) uint8
        Colour image in RGB order, registered to the depth image (same pixel grid).
    depth_m : ndarray, (H, W) float32
        Depth along the optical axis in metres; NaN where the camera has no reading.
    intrinsics : CameraIntrinsics
        Of the depth (= registered colour) image.
    camera_frame_id : str
        The optical frame the images are in (``header.frame_id``).
    T_base_from_camera : ndarray, (4, 4) float64, or None
        Robot base from camera optical frame, metres; ``None`` when the log has no extrinsics.
    """

    index: int
    log_time_ns: int
    color_rgb: np.ndarray
    depth_m: np.ndarray
    intrinsics: CameraIntrinsics
    camera_frame_id: str = ""
    T_base_from_camera: np.ndarray | None = None
    extras: dict = field(default_factory=dict)


def back_project(depth_m: np.ndarray, intrinsics: CameraIntrinsics) -> np.ndarray:
    """Organized back-projection of a depth image into the camera frame.

    Parameters
    ----------
    depth_m : ndarray, (H, W) float
        Depth along the optical axis in metres; NaN or 0 = no reading.
    intrinsics : CameraIntrinsics
        Of that depth image.

    Returns
    -------
    ndarray, (H, W, 3) float32
        Points in the camera optical frame (x right, y down, z forward), metres; NaN where the
        depth has no reading. ``x = (u - cx) z / fx``, ``y = (v - cy) z / fy``.
    """
    h, w = depth_m.shape
    if (w, h) != (intrinsics.width, intrinsics.height):
        raise ValueError(
            f"depth image is {w}x{h} but the intrinsics are for "
            f"{intrinsics.width}x{intrinsics.height}"
        )
    z = np.asarray(depth_m, dtype=np.float32)
    z = np.where(z > 0, z, np.nan).astype(np.float32)
    u = (np.arange(w, dtype=np.float32) - np.float32(intrinsics.cx)) / np.float32(intrinsics.fx)
    v = (np.arange(h, dtype=np.float32) - np.float32(intrinsics.cy)) / np.float32(intrinsics.fy)
    out = np.empty((h, w, 3), dtype=np.float32)
    out[..., 0] = u[None, :] * z
    out[..., 1] = v[:, None] * z
    out[..., 2] = z
    return out


def seen_area_m2(depth_m, fx: float, fy: float):
    """The area (m^2) of a surface facing the camera that a pixel at depth ``depth_m``
    (metres; a float or an array of any shape, whose dtype the result keeps) sees:
    ``(z / fx)(z / fy)``. A region's seen area is the sum over its pixels, a cell of k x k
    pixels sees k^2 times its depth's, and ``seen_area_m2(1.0, fx, fy)`` is the factor on a
    sum of squared depths. The one definition every pass that weighs pixels by the surface
    they see reads.
    """
    z = np.asarray(depth_m)
    return z * z / (fx * fy)


def depth_mm_of(depth_m: np.ndarray) -> np.ndarray:
    """(H, W) uint16: a depth image (metres, NaN or 0 = no reading) in whole millimetres, 0 =
    no reading (as ROS ``16UC1`` depth images; readings beyond 65.535 m are none)."""
    import cv2

    mm = np.multiply(depth_m, np.float32(1000.0), dtype=np.float32)
    cv2.patchNaNs(mm, 0.0)
    # beyond 65535 mm (and +inf) none, then at or below 0 none; to the nearest millimetre
    cv2.threshold(mm, 65535.49, 0.0, cv2.THRESH_TOZERO_INV, dst=mm)
    cv2.threshold(mm, 0.0, 0.0, cv2.THRESH_TOZERO, dst=mm)
    np.rint(mm, out=mm)
    return mm.astype(np.uint16)
