"""Depth fusion: the median of noisy frames is closer to the truth; minority readings drop."""

import numpy as np
import pytest

from ecgrasp.fusion import fuse_depth, valid_fraction


def test_median_of_k_frames_cuts_the_noise():
    rng = np.random.default_rng(0)
    truth = np.full((60, 80), 1.2, dtype=np.float32)
    frames = [truth + rng.normal(0, 0.004, truth.shape).astype(np.float32) for _ in range(5)]
    fused = fuse_depth(frames)
    err1 = np.std(frames[0] - truth)
    err5 = np.std(fused - truth)
    assert err5 < 0.6 * err1


def test_matches_numpy_nanmedian_where_enough_frames_read():
    rng = np.random.default_rng(1)
    frames = [rng.uniform(0.5, 2.0, (20, 30)).astype(np.float32) for _ in range(6)]
    for f in frames:
        f[rng.random(f.shape) < 0.2] = np.nan
    fused = fuse_depth(frames, min_valid_share=0.5)
    stack = np.stack(frames)
    n = np.isfinite(stack).sum(axis=0)
    ref = np.nanmedian(stack, axis=0)
    ok = n >= 3
    np.testing.assert_allclose(fused[ok], ref[ok], rtol=1e-6)
    assert np.isnan(fused[~ok]).all()


def test_a_flying_pixel_in_one_frame_of_five_is_dropped():
    frames = [np.full((4, 4), np.nan, dtype=np.float32) for _ in range(5)]
    frames[2][1, 1] = 0.8
    frames[0][0, 0] = 0.0  # zero = no reading
    fused = fuse_depth(frames)
    assert np.isnan(fused).all()
    assert valid_fraction(frames[2]) == pytest.approx(1 / 16)


def test_shape_mismatch_is_refused():
    with pytest.raises(ValueError, match="differ in shape"):
        fuse_depth([np.ones((2, 2)), np.ones((3, 2))])
    with pytest.raises(ValueError, match="at least one"):
        fuse_depth([])
