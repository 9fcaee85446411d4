"""The table's noise by depth, and the pass that drops clusters no higher than it."""

from __future__ import annotations

import numpy as np
import pytest

from ecgrasp.segment.segmenter import segment_frame
from ecgrasp.segment.table_noise import noise_at, noise_by_depth
from ecgrasp.simulate.layouts import random_layout
from ecgrasp.simulate.render import render_frame, stream_intrinsics


def test_the_noise_is_measured_where_it_is_and_interpolated_between():
    rng = np.random.default_rng(0)
    depth = np.repeat(np.linspace(0.6, 1.8, 300)[:, None], 400, axis=1)  # rows farther up
    sigma_true = 0.002 * depth**2  # a stereo camera's z^2
    heights = rng.normal(0.0, sigma_true)
    free = np.ones(depth.shape, bool)
    free[:, :50] = False  # a cluster's pixels are not the table's
    heights[:, :50] = 0.02
    mids, sigmas = noise_by_depth(depth, heights, free)
    assert len(mids) == 6 and np.all(np.diff(mids) > 0)
    np.testing.assert_allclose(sigmas, 0.002 * mids**2, rtol=0.12)
    at = noise_at(np.array([0.1, 1.2, 5.0]), mids, sigmas)
    assert at[0] == sigmas[0] and at[2] == sigmas[-1]  # the nearest bin's beyond them
    assert at[1] == pytest.approx(0.002 * 1.2**2, rel=0.12)
    # too few free readings: no estimate, no noise
    assert noise_by_depth(depth[:5, :5], heights[:5, :5], free[:5, :5])[0].size == 0
    assert noise_at(np.ones(3), np.zeros(0), np.zeros(0)).tolist() == [0.0, 0.0, 0.0]


def test_a_far_stereo_tables_own_bump_is_dropped_and_the_objects_stay():
    # a rendered D435 scene whose table rises 7-13 mm in a patch 1.7 m away (the noise there
    # is 3.1 mm): the one cluster on no object before reject_noise
    intr = stream_intrinsics("d435")
    sc = random_layout(
        8, rng=187, gap_range_m=(0.01, 0.03), camera_intrinsics=intr, camera_standoff="near"
    )
    f = render_frame(sc, rng=187, resolution="d435")
    res = segment_frame(f.depth_m, f.intrinsics, rng=187, rgb=f.color_rgb)
    inst = f.instance_mask
    majority = [np.bincount(inst[res.labels == k]).argmax() for k in res.ids]
    assert 0 not in majority  # no cluster of the table
    assert sorted(majority) == sorted(set(majority))  # one cluster each
    assert len(majority) == 7  # of the 7 objects in view
    noise = [i for i, r in enumerate(res.rejected.rules) if r == "reject_noise"]
    assert len(noise) >= 1
    for i in noise:
        sel = res.rejected.labels == i + 1
        assert np.bincount(inst[sel]).argmax() == 0  # each one of the table
        assert str(res.rejected.reasons[i]).startswith("noise: under 10 % of its points reach 5 x")
