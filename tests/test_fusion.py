"""Depth fusion: the median of noisy frames is closer to the truth; minority readings drop."""

import numpy as np
import pytest

from ecgrasp.fusion import (
    SCENE_CHANGE_SHARE,
    fuse_depth,
    same_scene,
    scene_change_share,
    scene_ranges,
    valid_fraction,
)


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


# -- scenes ---------------------------------------------------------------------------------


def _table_with_box(*, box_at: int, rng: int, noise_m: float = 0.004) -> np.ndarray:
    """(120, 160) depth: a table sloping from 0.8 to 1.6 m, a 10 cm box at column ``box_at``,
    time-of-flight-like noise and a few flying pixels along the box's edges."""
    g = np.random.default_rng(rng)
    d = np.repeat(np.linspace(1.6, 0.8, 120, dtype=np.float32)[:, None], 160, axis=1)
    d[40:80, box_at : box_at + 30] -= 0.10
    d += g.normal(0, noise_m, d.shape).astype(np.float32)
    edge = np.zeros(d.shape, bool)
    edge[40:80, [box_at - 1, box_at + 30]] = True
    flying = edge & (g.random(d.shape) < 0.5)
    d[flying] = d[flying] - g.uniform(0.02, 0.08, np.count_nonzero(flying))
    d[g.random(d.shape) < 0.05] = np.nan  # dropouts
    return d


def test_noisy_frames_of_one_scene_agree():
    frames = [_table_with_box(box_at=60, rng=k) for k in range(5)]
    shares = [scene_change_share(frames[0], f) for f in frames[1:]]
    assert max(shares) < 0.1 * SCENE_CHANGE_SHARE
    assert scene_ranges(frames) == [(0, 4)]


def test_a_moved_box_is_another_scene():
    a = _table_with_box(box_at=60, rng=0)
    b = _table_with_box(box_at=100, rng=1)
    assert scene_change_share(a, b) > 5 * SCENE_CHANGE_SHARE
    assert not same_scene(a, b)
    assert scene_ranges([a, a, b, b, a]) == [(0, 1), (2, 3), (4, 4)]


def test_a_frame_without_depth_joins_the_current_scene():
    a = _table_with_box(box_at=60, rng=0)
    empty = np.full(a.shape, np.nan, np.float32)
    assert scene_ranges([empty, a, empty, a]) == [(0, 3)]
    assert scene_ranges([]) == []


def test_frames_sharing_almost_no_readings_are_not_one_scene():
    a = _table_with_box(box_at=60, rng=0)
    b = a.copy()
    a[:, 80:] = np.nan
    b[:, :80] = np.nan
    assert scene_change_share(a, b) == 1.0


def test_comparing_frames_of_two_sizes_names_both():
    with pytest.raises(ValueError, match=r"\(4, 4\) and \(4, 5\)"):
        scene_change_share(np.ones((4, 4)), np.ones((4, 5)))
