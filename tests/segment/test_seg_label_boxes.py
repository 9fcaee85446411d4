"""Label bounding boxes in numpy: exactly scipy.ndimage.find_objects."""

import numpy as np
import pytest
from scipy import ndimage

from ecgrasp.segment.label_boxes import find_objects


@pytest.mark.parametrize("seed", range(20))
def test_the_boxes_are_scipys(seed):
    rng = np.random.default_rng(seed)
    h, w = rng.integers(1, 60, 2)
    lab = np.zeros((h, w), np.int32)
    n = int(rng.integers(1, 12))
    for _ in range(int(rng.integers(0, 20))):  # overlapping blobs, some labels absent
        y, x = rng.integers(0, h), rng.integers(0, w)
        lab[y : y + rng.integers(1, 15), x : x + rng.integers(1, 15)] = rng.integers(0, n + 3)
    if seed % 5 == 0:
        lab[rng.random((h, w)) < 0.1] = -1  # negative values are ignored
    for max_label in (None, 0, 1, n, n + 5):
        want = (
            ndimage.find_objects(np.maximum(lab, 0), max_label=max_label or 0)
            if max_label is not None
            else ndimage.find_objects(np.maximum(lab, 0))
        )
        assert find_objects(lab, max_label) == want, (seed, max_label)


def test_an_empty_image_has_no_boxes():
    assert find_objects(np.zeros((0, 0), np.int32)) == []
    assert find_objects(np.zeros((4, 5), np.int32)) == []
    assert find_objects(np.zeros((4, 5), np.int32), max_label=2) == [None, None]
