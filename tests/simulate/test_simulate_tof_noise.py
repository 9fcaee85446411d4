"""The time-of-flight noise model: σ(z, θ), flying pixels, dropouts."""

from __future__ import annotations

import numpy as np
import pytest

from ecgrasp.simulate.tof_noise import TofNoiseModel, tof_depth

M = TofNoiseModel()


def _flat(z, *, amp=0.5, theta_deg=0.0, shape=(4, 200, 200)):
    return (
        np.full(shape, z, np.float32),
        np.full(shape, amp, np.float32),
        np.full(shape, np.radians(theta_deg), np.float32),
    )


@pytest.mark.parametrize("z", [0.7, 1.5, 3.0])
def test_noise_std_grows_with_distance_as_specified(z):
    d = tof_depth(*_flat(z), rng=0)
    assert np.isfinite(d).all()
    expected = 0.0015 + 0.0015 * z * z
    assert np.std(d - z) == pytest.approx(expected, rel=0.03)
    assert abs(np.mean(d - z)) < 3 * expected / 200


def test_noise_std_grows_with_viewing_angle():
    stds = []
    for theta in (0.0, 40.0, 60.0, 70.0):
        d = tof_depth(*_flat(1.0, theta_deg=theta), rng=1)
        stds.append(float(np.nanstd(d - 1.0)))
        expected = M.sigma_m(np.array(1.0), np.radians(theta))
        assert stds[-1] == pytest.approx(float(expected), rel=0.05)
    assert stds == sorted(stds) and stds[-1] > 1.5 * stds[0]


def test_dark_surfaces_are_noisier_then_missing():
    bright = tof_depth(*_flat(1.0, amp=0.5), rng=2)
    dim = tof_depth(*_flat(1.0, amp=0.05), rng=2)  # drop probability 0.25
    dark = tof_depth(*_flat(1.0, amp=0.015), rng=2)
    assert np.isnan(dark).all()
    assert np.isnan(dim).mean() == pytest.approx(0.25, abs=0.02)
    assert np.nanstd(dim - 1) > 1.1 * np.nanstd(bright - 1)


def test_grazing_angles_go_missing():
    assert np.isnan(tof_depth(*_flat(1.0, theta_deg=86.0), rng=3)).all()
    assert np.isnan(tof_depth(*_flat(1.0, theta_deg=60.0), rng=3)).mean() == 0.0
    half = np.isnan(tof_depth(*_flat(1.0, theta_deg=78.5), rng=3)).mean()
    assert 0.35 < half < 0.65


def test_flying_pixels_mix_fore_and_background():
    z, a, t = _flat(1.0)
    z[2:] = 1.5  # half the sub-pixel rays see the background 0.5 m behind
    d = tof_depth(z, a, t, rng=4)
    kept = d[np.isfinite(d)]
    assert np.isnan(d).mean() == pytest.approx(M.edge_drop_prob, abs=0.02)
    # equal amplitudes: the mixture lies half-way, far from either surface
    assert np.median(kept) == pytest.approx(1.25, abs=0.005)
    # weaker background: the mixture moves to the foreground
    a[2:] = 0.1
    d = tof_depth(z, a, t, rng=4)
    assert np.nanmedian(d) == pytest.approx((0.5 * 1.0 + 0.1 * 1.5) / 0.6, abs=0.005)


def test_out_of_range_and_no_return_are_missing():
    assert np.isnan(tof_depth(*_flat(0.4), rng=5)).all()
    assert np.isnan(tof_depth(*_flat(4.8), rng=5)).all()
    z, a, t = _flat(1.0)
    z[:] = np.nan
    a[:] = 0
    assert np.isnan(tof_depth(z, a, t, rng=5)).all()


def test_seeded():
    a = tof_depth(*_flat(1.0), rng=7)
    b = tof_depth(*_flat(1.0), rng=7)
    assert np.array_equal(a, b, equal_nan=True)
    assert not np.array_equal(a, tof_depth(*_flat(1.0), rng=8), equal_nan=True)
