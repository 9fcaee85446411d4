"""SSD anchors: count, layout and TF-OD values."""

from __future__ import annotations

import numpy as np
import pytest

from ecgrasp.detect.anchors import box_specs, ssd_anchors


def test_1917_anchors_in_layer_order():
    a = ssd_anchors()
    assert a.shape == (1917, 4) and a.dtype == np.float32
    assert 19 * 19 * 3 + 10 * 10 * 6 + 25 * 6 + 9 * 6 + 4 * 6 + 6 == 1917


def test_first_anchor_is_the_reduced_0_1_box_of_the_19x19_grid():
    a = ssd_anchors()
    c = 0.5 / 19
    np.testing.assert_allclose(a[0], [c - 0.05, c - 0.05, c + 0.05, c + 0.05], atol=1e-7)
    # second: scale 0.2, aspect 2 (wide): h = 0.2/sqrt2, w = 0.2*sqrt2
    h, w = 0.2 / np.sqrt(2), 0.2 * np.sqrt(2)
    np.testing.assert_allclose(a[1], [c - h / 2, c - w / 2, c + h / 2, c + w / 2], atol=1e-6)


def test_scales_and_interpolated_box():
    specs = box_specs()
    assert [len(s) for s in specs] == [3, 6, 6, 6, 6, 6]
    scales = [s[0][0] for s in specs[1:]]
    np.testing.assert_allclose(scales, [0.35, 0.5, 0.65, 0.8, 0.95], atol=1e-9)
    # last box of the last layer: sqrt(0.95 * 1.0), ratio 1
    assert specs[-1][-1] == (pytest.approx(np.sqrt(0.95)), 1.0)


def test_last_anchor_is_centred_1x1_box():
    a = ssd_anchors()
    s = np.sqrt(0.95)
    np.testing.assert_allclose(
        a[-1], [0.5 - s / 2, 0.5 - s / 2, 0.5 + s / 2, 0.5 + s / 2], atol=1e-6
    )


def test_anchor_centres_lie_on_grid_cell_centres():
    a = ssd_anchors()
    cy = (a[1083:1683, 0] + a[1083:1683, 2]) / 2  # the 10x10x6 layer
    np.testing.assert_allclose(np.unique(np.round(cy, 5)), (np.arange(10) + 0.5) / 10, atol=1e-5)
