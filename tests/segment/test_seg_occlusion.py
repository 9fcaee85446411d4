"""merge_occluded: the parts of one object seen apart are joined; neighbours are not.

Scenes from the simulator (Kinect v2 SD, its ToF noise) with the default camera at
(-0.15, 0, 0.70) m in the table frame looking at (-0.15, -0.5, 0): "behind" is more negative y.
"""

import numpy as np
import pytest

from ecgrasp import simulate
from ecgrasp.segment.params import SegmentParams
from ecgrasp.segment.segmenter import segment_frame
from ecgrasp.simulate import layouts

OFF = SegmentParams(merge_occluded_max_seen=0.0)


def _frame(objects, seed=3):
    scene = layouts._scene("occlusion-test", [layouts._obj(*o) for o in objects])
    frame = simulate.render_frame(scene, rng=seed)
    return frame


def _segment(frame, params=None, *, rgb=None):
    return segment_frame(
        frame.depth_m,
        frame.intrinsics,
        T_base_from_camera=frame.T_base_from_camera,
        params=params,
        rng=0,
        rgb=rgb,
    )


def _owners(frame, res, object_id):
    """Clusters holding at least 10 % of the object's labelled pixels."""
    mine = frame.instance_mask == object_id
    ks, n = np.unique(res.labels[mine & (res.labels > 0)], return_counts=True)
    return [int(k) for k, c in zip(ks, n, strict=True) if c >= 0.1 * mine.sum()]


def _purity(frame, res, k, object_id):
    return float((frame.instance_mask[res.labels == k] == object_id).mean())


# a bottle (22 cm) in front of a book (3 cm): the bottle hides a strip across the book
BOOK_BEHIND_BOTTLE = [(1, "bottle", (-0.15, -0.50)), (2, "book", (-0.15, -0.64))]


def test_a_book_split_by_the_bottle_in_front_is_one_object():
    frame = _frame(BOOK_BEHIND_BOTTLE)
    off = _segment(frame, OFF)
    assert len(_owners(frame, off, 2)) == 2  # without the step: left and right of the bottle
    res = _segment(frame)
    (k,) = _owners(frame, res, 2)
    assert _purity(frame, res, k, 2) > 0.95
    (kb,) = _owners(frame, res, 1)
    assert kb != k
    assert len(res.ids) == 2


def test_two_books_side_by_side_with_a_visible_gap_stay_two():
    # same height, 1.5 cm apart, nothing in front: the camera sees the table in the gap
    frame = _frame(
        [(1, "book", (-0.26, -0.50), np.pi / 2), (2, "book", (-0.095, -0.50), np.pi / 2)]
    )
    res = _segment(frame)
    (k1,) = _owners(frame, res, 1)
    (k2,) = _owners(frame, res, 2)
    assert k1 != k2
    assert min(_purity(frame, res, k1, 1), _purity(frame, res, k2, 2)) > 0.95


def test_two_boxes_either_side_of_a_taller_can_stay_two():
    # box | beverage | box in a row across the view, 1.5 cm gaps: the two boxes have one
    # height and their joint hull is free of neither the gaps nor the can
    frame = _frame(
        [
            (1, "box", (-0.2775, -0.50), np.pi / 2),
            (2, "beverage", (-0.15, -0.50)),
            (3, "box", (-0.0225, -0.50), np.pi / 2),
        ]
    )
    res = _segment(frame)
    owners = [_owners(frame, res, i) for i in (1, 2, 3)]
    assert all(len(o) == 1 for o in owners)
    assert len({o[0] for o in owners}) == 3


@pytest.mark.parametrize(("seed", "pair"), [(1015, (7, 8)), (1138, (4, 8)), (1156, (5, 8))])
def test_two_objects_of_one_height_and_two_colours_behind_a_nearer_one_stay_two(seed, pair):
    # random 8-object scenes where two objects of one height stand either side of a nearer
    # one and the camera sees nothing between them: from the depth alone they are one object
    # (the free-space test cannot tell), with the colour image two (their hues differ)
    scene = simulate.random_layout(8, rng=seed, gap_range_m=(0.01, 0.03))
    frame = simulate.render_frame(scene, rng=seed)
    depth_only = _segment(frame)
    a, b = pair
    assert set(_owners(frame, depth_only, a)) & set(_owners(frame, depth_only, b))
    res = _segment(frame, rgb=frame.color_rgb)
    (ka,) = _owners(frame, res, a)
    (kb,) = _owners(frame, res, b)
    assert ka != kb
    assert min(_purity(frame, res, ka, a), _purity(frame, res, kb, b)) > 0.9


def test_a_book_split_by_the_bottle_in_front_is_one_object_with_colour_too():
    frame = _frame(BOOK_BEHIND_BOTTLE)
    res = _segment(frame, rgb=frame.color_rgb)
    (k,) = _owners(frame, res, 2)
    assert _purity(frame, res, k, 2) > 0.95 and len(res.ids) == 2
