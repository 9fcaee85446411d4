"""Active-stereo depth noise (RealSense D4xx): what turns a ray-cast depth into a measured one.

A stereo camera matches small windows of the left and right infrared images along the image
rows; depth is ``z = f b / d`` (f = the imagers' focal length in px, b = the baseline, d = the
disparity in px). The model (all parameters in :class:`StereoNoiseModel`), in the colour
camera's registered grid:

1. **Occlusion shadows.** A surface point that one of the two imagers cannot see has no match:
   no reading. With the right imager to the right, this is a band on the left of every nearer
   object, ``b f (1/z_near - 1/z_far)`` pixels wide (the renderer tests each pixel's point
   against both imagers with a ray).
2. **Edge fattening.** A matching window that straddles a depth edge is dominated by the
   nearer, textured surface: background pixels within one pixel of a surface nearer by more
   than ``edge_jump_m`` take its depth with probability ``fatten_prob_1px``, those two pixels
   away (beside a fattened one) with ``fatten_prob_2px``. They keep a reading even inside the
   occlusion band. The remaining pixels at a depth edge fail the left-right check with
   ``edge_drop_prob``. Unlike a time-of-flight camera, no pixel gets a depth *between* the two
   surfaces.
3. **Disparity noise**, Gaussian, correlated over the matching window and more along the rows
   (the matching direction): a white field smoothed with a Gaussian of ``correlation_px``
   along the rows and ``correlation_rows_px`` across them, mixed with white noise (share
   ``white_share`` of the variance), σ_d = ``sigma_disparity_px`` (0.08 px: a D435's sub-pixel
   accuracy), times
   ``clip(√(A_ref / A), 1, 3)`` on weak infrared returns and up to 3x towards grazing angles.
   In depth this is ``σ_z = z² σ_d / (f b)`` (f = 640 px, the 1280x720 depth mode Intel
   recommends for accuracy): 1.2 mm at 0.7 m, 2.5 mm at 1 m, 5.6 mm at 1.5 m. The disparity is
   quantised to ``1 / subpixel_steps`` px and the depth to 1 mm (the 16UC1 image).
4. **Missing pixels**: weak returns (dark surfaces; the projector's dots are lost on them) with
   probability ramping from 0 at ``amplitude_high`` to 1 at ``amplitude_low``, grazing angles
   (``grazing_start_deg`` → ``grazing_full_deg``), a speckle of ``speckle_prob`` failed matches,
   and outside [``min_range_m``, ``max_range_m``].

Missing pixels are NaN here (0 in the 16UC1 image).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ecgrasp.simulate import realsense


@dataclass(frozen=True)
class StereoNoiseModel:
    """Parameters of the active-stereo noise model (see the module docstring)."""

    focal_px: float = realsense.DEPTH_FOCAL_PX
    baseline_m: float = realsense.BASELINE_M
    sigma_disparity_px: float = 0.08
    # calibrated on the real ``uois`` RealSense frames: there 63-76 % of horizontally adjacent
    # readings within 1 m (differing by < 1 cm) are equal on the 1 mm grid, and their
    # differences have a std of 0.8-1.6 mm, 1.5-2.6 mm vertically; rendered here: 61-64 %,
    # 0.75-0.84 mm and 1.0-1.7 mm (docs/simulation.md)
    correlation_px: float = 4.0
    correlation_rows_px: float = 2.0
    white_share: float = 0.02
    subpixel_steps: int = 32
    amplitude_ref: float = 0.05
    amplitude_low: float = 0.008
    amplitude_high: float = 0.03
    grazing_start_deg: float = 70.0
    grazing_full_deg: float = 84.0
    edge_jump_m: float = 0.02
    fatten_prob_1px: float = 0.8
    fatten_prob_2px: float = 0.35
    edge_drop_prob: float = 0.3
    speckle_prob: float = 0.002
    min_range_m: float = 0.28
    max_range_m: float = 4.0

    def sigma_depth_m(self, depth_m: np.ndarray) -> np.ndarray:
        """Axial σ (m) of a bright surface seen head-on at ``depth_m``: ``z² σ_d / (f b)``."""
        z = np.asarray(depth_m, dtype=np.float64)
        return z * z * self.sigma_disparity_px / (self.focal_px * self.baseline_m)


def _ramp(x: np.ndarray, x0: float, x1: float) -> np.ndarray:
    """0 at x0, 1 at x1, linear between (x0 > x1 allowed)."""
    return np.clip((x - x0) / (x1 - x0), 0.0, 1.0)


def _nearest_within(depth_m: np.ndarray, radius_px: int) -> np.ndarray:
    """(H, W) float32: the smallest depth in each pixel's (2r+1)² window (NaN = no surface)."""
    z = np.where(np.isfinite(depth_m), depth_m, np.float32(np.inf)).astype(np.float32)
    kernel = np.ones((2 * radius_px + 1, 2 * radius_px + 1), np.uint8)
    return cv2.erode(z, kernel, borderType=cv2.BORDER_REPLICATE)


def _correlated_normal(
    shape: tuple[int, int], sigma_x_px: float, sigma_y_px: float, gen: np.random.Generator
):
    """(H, W) float64 unit-variance Gaussian field correlated over about ``sigma_x_px`` along
    the rows and ``sigma_y_px`` across them (both > 0)."""
    white = gen.standard_normal(shape).astype(np.float32)
    smooth = cv2.GaussianBlur(
        white, (0, 0), sigmaX=sigma_x_px, sigmaY=sigma_y_px, borderType=cv2.BORDER_REFLECT
    )
    # the variance of white noise blurred by a normalised 2-D Gaussian: 1 / (4 π σx σy)
    return smooth.astype(np.float64) * np.sqrt(4.0 * np.pi * sigma_x_px * sigma_y_px)


def stereo_depth(
    depth_m: np.ndarray,
    seen_by_both: np.ndarray,
    amplitude: np.ndarray,
    incidence_rad: np.ndarray,
    *,
    rng: int | np.random.Generator | None,
    model: StereoNoiseModel | None = None,
) -> np.ndarray:
    """Measured depth of an active-stereo camera, registered to its colour camera.

    Parameters
    ----------
    depth_m : ndarray, (H, W) float32
        True depth of each pixel centre along the colour camera's optical axis, metres;
        NaN = no surface.
    seen_by_both : ndarray, (H, W) bool
        The pixel's surface point is in view of both infrared imagers.
    amplitude : ndarray, (H, W) float32
        Infrared return ``ρ cos θ / r²`` of the pixel's surface (0 = none).
    incidence_rad : ndarray, (H, W) float32
        Angle between the ray and the surface normal, radians.
    rng : seed or Generator
    model : StereoNoiseModel, optional

    Returns
    -------
    ndarray, (H, W) float32
        Measured depth in metres on a 1 mm grid, NaN where the camera has no reading.
    """
    m = model or StereoNoiseModel()
    gen = np.random.default_rng(rng)
    z_true = np.asarray(depth_m, dtype=np.float32)
    hit = np.isfinite(z_true)
    u = gen.random((5, *z_true.shape))
    # 2. edge fattening: a background pixel beside a nearer surface takes that surface's depth
    z = np.where(hit, z_true, np.float32(np.inf))
    near1 = _nearest_within(z_true, 1)
    near2 = _nearest_within(z_true, 2)
    fat1 = (near1 < z - m.edge_jump_m) & (u[0] < m.fatten_prob_1px)
    # two pixels out only beside a fattened pixel: the fattened band is one piece
    beside = cv2.dilate(fat1.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    fat2 = ~fat1 & beside & (near2 < z - m.edge_jump_m) & (u[0] < m.fatten_prob_2px)
    z = np.where(fat1, near1, np.where(fat2, near2, z)).astype(np.float64)
    fattened = fat1 | fat2
    at_edge = hit & ~fattened & (near1 < z_true - m.edge_jump_m)
    # the farther side of an edge is at_edge; the nearer side is beside a farther neighbour
    far1 = cv2.dilate(np.where(hit, z_true, 0).astype(np.float32), np.ones((3, 3), np.uint8))
    at_edge |= hit & ~fattened & (far1 > z_true + m.edge_jump_m)
    valid = (hit & seen_by_both) | fattened
    # 3. disparity noise, correlated over the matching window
    theta = np.clip(np.asarray(incidence_rad, np.float64), 0.0, np.pi / 2)
    a = np.maximum(np.asarray(amplitude, np.float64), 1e-6)
    k = np.clip(np.sqrt(m.amplitude_ref / a), 1.0, 3.0)
    k = k * (1.0 + 2.0 * _ramp(np.degrees(theta), m.grazing_start_deg, m.grazing_full_deg))
    field = np.sqrt(1.0 - m.white_share) * _correlated_normal(
        z.shape, m.correlation_px, m.correlation_rows_px, gen
    )
    field += np.sqrt(m.white_share) * gen.standard_normal(z.shape)
    fb = m.focal_px * m.baseline_m
    with np.errstate(divide="ignore", invalid="ignore"):
        disparity = fb / z + m.sigma_disparity_px * k * field
        disparity = np.round(disparity * m.subpixel_steps) / m.subpixel_steps
        measured = np.round(fb / disparity * 1000.0) / 1000.0
    # 4. missing pixels
    drop = ~valid | ~np.isfinite(measured) | (disparity <= 0)
    drop |= at_edge & (u[1] < m.edge_drop_prob)
    drop |= u[2] < _ramp(a, m.amplitude_high, m.amplitude_low)
    drop |= u[3] < _ramp(np.degrees(theta), m.grazing_start_deg, m.grazing_full_deg)
    drop |= u[4] < m.speckle_prob
    with np.errstate(invalid="ignore"):
        drop |= (measured < m.min_range_m) | (measured > m.max_range_m)
    return np.where(drop, np.nan, measured).astype(np.float32)
