"""The one colour conversion the passes read (``segment/hue.py``): OpenCV's 8-bit CIELAB and
its decoding, on known colours."""

import numpy as np
import pytest

from ecgrasp.segment.hue import cielab, hue_gap_deg, lab8


def test_lab8_keeps_the_shape_and_encodes_known_colours():
    rgb = np.array([[[255, 255, 255], [0, 0, 0]], [[128, 128, 128], [255, 0, 0]]], np.uint8)
    lab = lab8(rgb)
    assert lab.shape == (2, 2, 3) and lab.dtype == np.uint8
    # white: L 100 (255), no chroma (a, b at the 128 offset); black: L 0
    assert lab[0, 0].tolist() == [255, 128, 128]
    assert lab[0, 1].tolist() == [0, 128, 128]
    # grey has no chroma; red has a large positive a* (and b*)
    assert lab[1, 0, 1:].tolist() == [128, 128]
    assert lab[1, 1, 1] > 128 + 60 and lab[1, 1, 2] > 128 + 50
    # a list of pixels (M, 3) stays (M, 3)
    assert lab8(rgb.reshape(-1, 3)).shape == (4, 3)


def test_cielab_decodes_lab8():
    g = np.random.default_rng(0)
    rgb = g.integers(0, 256, (50, 3)).astype(np.uint8)
    lab, raw = cielab(rgb), lab8(rgb).astype(np.float32)
    assert lab.dtype == np.float32
    assert np.allclose(lab[:, 0], raw[:, 0] * 100.0 / 255.0)
    assert np.array_equal(lab[:, 1:], raw[:, 1:] - 128.0)
    # pure red: L* about 53, a* about 80, b* about 67 (8-bit steps)
    assert cielab(np.array([255, 0, 0], np.uint8)) == pytest.approx([53.2, 80, 67], abs=1.5)


def test_hue_gap_is_the_angle_between_hues():
    ab = np.array([[10.0, 0.0], [0.0, 10.0], [-10.0, 0.0]])
    assert hue_gap_deg(ab, np.array([[10.0, 0.0]] * 3)).tolist() == pytest.approx([0, 90, 180])
