"""Kinect v2 time-of-flight depth noise: what turns a ray-cast depth into a measured one.

The model (all parameters in :class:`TofNoiseModel`):

1. **Mixed pixels.** A pixel integrates several sub-pixel returns; a phase-measuring ToF camera
   reports the amplitude-weighted mean of their depths, ``z = Σ A_i z_i / Σ A_i``, so a pixel
   that straddles a depth edge gets a depth between fore- and background (a *flying pixel*).
   Where the sub-pixel depths differ by more than ``edge_jump_m``, the driver's edge-aware filter
   (libfreenect2) drops the pixel with probability ``edge_drop_prob``; the rest fly.
2. **Amplitude.** ``A = ρ cos θ / r²`` (ρ = infrared albedo, θ = incidence angle between the ray
   and the surface normal, r = range in metres).
3. **Axial noise**, Gaussian, per pixel::

       σ(z, θ) = (σ0 + σ2 z²) + σθ θ² / (π/2 − θ)²,   times  k_dark = clip(√(A_ref / A), 1, 3)

   with σ0 = 1.5 mm, σ2 = 1.5 mm/m², σθ = 0.2 mm (the distance term follows Kinect v2
   measurements, ~1.5–3 mm at 1 m, e.g. Fankhauser et al. 2015; the angle term has the form of
   Nguyen et al. 2012 and grows sharply towards grazing angles); dark or far surfaces (A below
   ``amplitude_ref``) are noisier.
4. **Missing pixels**: at grazing angles (probability ramping from 0 at ``grazing_start_deg`` to 1
   at ``grazing_full_deg``), on weak returns (probability ramping from 0 at ``amplitude_high`` to
   1 at ``amplitude_low``: dark surfaces), and outside the range [0.5, 4.5] m.

Missing pixels are NaN here (0 in the 16UC1 image).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TofNoiseModel:
    """Parameters of the time-of-flight noise model (see the module docstring)."""

    sigma0_m: float = 0.0015
    sigma2_m_per_m2: float = 0.0015
    sigma_theta_m: float = 0.0002
    amplitude_ref: float = 0.10
    amplitude_low: float = 0.02
    amplitude_high: float = 0.06
    grazing_start_deg: float = 72.0
    grazing_full_deg: float = 85.0
    edge_jump_m: float = 0.02
    edge_drop_prob: float = 0.5
    min_range_m: float = 0.5
    max_range_m: float = 4.5

    def sigma_m(self, depth_m: np.ndarray, incidence_rad: np.ndarray, amplitude=None) -> np.ndarray:
        """Axial noise σ (metres) at depth ``depth_m`` and incidence angle ``incidence_rad``.

        Parameters
        ----------
        depth_m, incidence_rad : ndarray, same shape
            Depth along the optical axis (m); angle between ray and surface normal (rad).
        amplitude : ndarray, optional
            Return amplitude ``ρ cos θ / r²``; omitted = bright surface (k_dark = 1).
        """
        z = np.asarray(depth_m, dtype=np.float64)
        th = np.clip(np.asarray(incidence_rad, dtype=np.float64), 0.0, np.pi / 2 - 1e-3)
        sigma = self.sigma0_m + self.sigma2_m_per_m2 * z * z
        sigma = sigma + self.sigma_theta_m * th * th / (np.pi / 2 - th) ** 2
        if amplitude is not None:
            a = np.maximum(np.asarray(amplitude, dtype=np.float64), 1e-6)
            sigma = sigma * np.clip(np.sqrt(self.amplitude_ref / a), 1.0, 3.0)
        return sigma


def _ramp(x: np.ndarray, x0: float, x1: float) -> np.ndarray:
    """0 at x0, 1 at x1, linear between (x0 > x1 allowed)."""
    return np.clip((x - x0) / (x1 - x0), 0.0, 1.0)


def tof_depth(
    sub_depth_m: np.ndarray,
    sub_amplitude: np.ndarray,
    sub_incidence_rad: np.ndarray,
    *,
    rng: int | np.random.Generator | None,
    model: TofNoiseModel | None = None,
) -> np.ndarray:
    """Measured depth of a ToF camera from sub-pixel ray-cast returns.

    Parameters
    ----------
    sub_depth_m : ndarray, (S, H, W) float32
        Depth along the optical axis of S sub-pixel rays per pixel, metres; NaN = no return.
    sub_amplitude : ndarray, (S, H, W) float32
        Return amplitude ``ρ cos θ / r²`` of each sub-pixel ray (0 = no return).
    sub_incidence_rad : ndarray, (S, H, W) float32
        Incidence angle of each sub-pixel ray on its surface, radians.
    rng : seed or Generator
    model : TofNoiseModel, optional

    Returns
    -------
    ndarray, (H, W) float32
        Measured depth in metres, NaN where the camera has no reading.
    """
    m = model or TofNoiseModel()
    gen = np.random.default_rng(rng)
    z = np.asarray(sub_depth_m, dtype=np.float64)
    valid = np.isfinite(z)
    amp = np.where(valid, np.asarray(sub_amplitude, dtype=np.float64), 0.0)
    amp_sum = amp.sum(axis=0)
    hit = amp_sum > 0
    with np.errstate(invalid="ignore", divide="ignore"):
        depth = np.where(hit, (amp * np.where(valid, z, 0.0)).sum(axis=0) / amp_sum, np.nan)
    n_sub = z.shape[0]
    amp_mean = amp_sum / n_sub
    # incidence of the strongest return stands for the pixel
    strongest = np.argmax(amp, axis=0)
    theta = np.take_along_axis(np.asarray(sub_incidence_rad, np.float64), strongest[None], 0)[0]
    z_min = np.nanmin(np.where(valid, z, np.inf), axis=0)
    z_max = np.nanmax(np.where(valid, z, -np.inf), axis=0)
    mixed = hit & ((z_max - z_min > m.edge_jump_m) | (valid.sum(axis=0) < n_sub))
    u = gen.random((4, *depth.shape))
    sigma = m.sigma_m(np.where(hit, depth, 1.0), theta, amp_mean)
    depth = depth + sigma * gen.standard_normal(depth.shape)
    drop = mixed & (u[0] < m.edge_drop_prob)
    drop |= u[1] < _ramp(np.degrees(theta), m.grazing_start_deg, m.grazing_full_deg)
    drop |= u[2] < _ramp(amp_mean, m.amplitude_high, m.amplitude_low)
    drop |= ~hit | (depth < m.min_range_m) | (depth > m.max_range_m)
    return np.where(drop, np.nan, depth).astype(np.float32)
