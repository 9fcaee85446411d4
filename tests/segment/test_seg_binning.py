"""A large frame is segmented on bins of the size the thresholds were set at
(``segment/binning.py``), and its objects come back at its own size."""

from dataclasses import replace

import cv2
import numpy as np
import pytest
from test_seg_realdata import uois

from ecgrasp.camera import CameraIntrinsics
from ecgrasp.segment.binning import (
    bin_depth,
    bin_factor,
    bin_intrinsics,
    unbin_labels,
)
from ecgrasp.segment.params import SegmentParams
from ecgrasp.segment.segmenter import segment_frame


@pytest.mark.parametrize(
    ("shape", "b"),
    [
        ((480, 640), 1),
        ((424, 512), 1),
        ((480, 848), 1),
        ((540, 960), 1),
        ((720, 960), 1),
        ((720, 1280), 2),
        ((960, 1280), 2),
        ((1080, 1920), 3),
        ((2160, 3840), 6),
    ],
)
def test_the_bin_factor_brings_a_frame_nearest_the_tuned_size(shape, b):
    assert bin_factor(shape, 640 * 480) == b
    assert bin_factor(shape, 0) == 1  # (0: never binned)


def test_bins_hold_the_mean_reading_and_project_where_their_pixels_do():
    z = np.array(
        [
            [1.000, 1.006, np.nan, np.nan, 0.90, 1.30],
            [np.nan, 1.003, 0.0, np.nan, 1.30, 1.30],
            [5.0, 5.0, 7.0, 9.0, 1.0, 1.0],
        ],
        np.float32,
    )
    binned = bin_depth(z, 2)
    assert binned.shape == (1, 3)  # (the last row fills no bin)
    assert binned[0, 0] == pytest.approx(1.003) and np.isnan(binned[0, 1])  # (0 = no reading)
    # a block across a depth edge reads its nearer surface, no depth between the two
    assert binned[0, 2] == pytest.approx(0.90)
    K = CameraIntrinsics(1280, 720, 900.0, 910.0, 641.3, 359.2)
    Kb = bin_intrinsics(K, 2)
    assert (Kb.width, Kb.height, Kb.fx, Kb.fy) == (640, 360, 450.0, 455.0)
    # a point seen at pixel (u, v) lies in bin ((u - 0.5) / 2, (v - 0.5) / 2): bin i spans
    # pixels 2i and 2i + 1, its centre at 2i + 0.5
    p = np.array([0.12, -0.05, 0.9])
    u, v = K.fx * p[0] / p[2] + K.cx, K.fy * p[1] / p[2] + K.cy
    ub, vb = Kb.fx * p[0] / p[2] + Kb.cx, Kb.fy * p[1] / p[2] + Kb.cy
    assert (ub, vb) == pytest.approx(((u - 0.5) / 2, (v - 0.5) / 2))
    valid = np.ones((3, 5), bool)
    valid[0, 2] = False
    labels = unbin_labels(np.array([[1, 2]]), 2, (3, 5), valid)
    assert labels.shape == (3, 5)
    assert labels[:, 4].tolist() == [0] * 3 and labels[2].tolist() == [0] * 5  # (no bin)
    assert labels[0, :4].tolist() == [1, 1, 0, 2]  # (only the pixels with a reading)


def _twice(depth, K, rgb):
    """The frame at twice its size: each reading on 2 x 2 pixels, the colour interpolated."""
    h, w = depth.shape
    d2 = cv2.resize(depth, (2 * w, 2 * h), interpolation=cv2.INTER_NEAREST)
    c2 = cv2.resize(rgb, (2 * w, 2 * h), interpolation=cv2.INTER_LINEAR)
    K2 = CameraIntrinsics(2 * w, 2 * h, 2 * K.fx, 2 * K.fy, 2 * K.cx + 0.5, 2 * K.cy + 0.5)
    return d2, K2, c2


@pytest.mark.realdata
@pytest.mark.parametrize("i", range(9))
def test_a_uois_frame_at_twice_its_size_gives_its_objects(i):
    """At 1280x960 each `uois` frame gives as many objects as at 640x480, each on the pixels
    of one (IoU >= 0.9; 0.94-1.0 measured). Before the bins, 5 of the 9 frames gave another
    count at that size."""
    depth, K, rgb = uois(i, rgb=True)
    res = segment_frame(depth, K, rng=0, rgb=rgb)
    d2, K2, c2 = _twice(depth, K, rgb)
    big = segment_frame(d2, K2, rng=0, rgb=c2)
    assert big.labels.shape == (960, 1280) and "bin" in big.timings_ms
    assert len(big.ids) == len(res.ids)
    back = big.labels[::2, ::2]
    for k in res.ids:
        mine = res.labels == k
        ks, n = np.unique(back[mine], return_counts=True)
        j = ks[np.argmax(n)]
        assert j > 0
        assert (mine & (back == j)).sum() / (mine | (back == j)).sum() >= 0.9
    # the objects' points are the frame's own readings, four for each of the small frame's
    assert big.point_counts.sum() == pytest.approx(4 * res.point_counts.sum(), rel=0.02)


@pytest.mark.realdata
def test_work_pixels_0_segments_a_large_frame_at_its_own_size():
    depth, K, rgb = uois(0, rgb=True)
    d2, K2, c2 = _twice(depth, K, rgb)
    res = segment_frame(d2, K2, rng=0, rgb=c2, params=replace(SegmentParams(), work_pixels=0))
    assert "bin" not in res.timings_ms and res.labels.shape == (960, 1280)


def test_a_large_frame_with_too_few_readings_fails_at_its_own_size():
    depth = np.full((960, 1280), np.nan, np.float32)
    depth[400:410, 600:610] = 0.8  # 100 readings: 25 bins
    K = CameraIntrinsics(1280, 960, 1230.0, 1230.0, 640.0, 480.0)
    res = segment_frame(depth, K, rng=0)
    assert res.status == "failed" and res.labels.shape == (960, 1280)
    assert res.reason == "only 25 pixels have a depth reading (counted on its 2x2 bins)"
