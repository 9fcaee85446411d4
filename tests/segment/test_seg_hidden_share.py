"""hidden_outline_share: how much of an object's outline a nearer surface hides."""

import numpy as np

from ecgrasp.segment.hidden_share import hidden_outline_share


def _scene(occluder_cols):
    """A 60 x 80 image: a table at 1.2 m, an object (label 1) at 1.0 m on rows 20-39, columns
    30-49, and a nearer surface at 0.8 m on ``occluder_cols`` of rows 10-49 (label 2)."""
    depth = np.full((60, 80), 1.2)
    labels = np.zeros((60, 80), np.int32)
    depth[20:40, 30:50] = 1.0
    labels[20:40, 30:50] = 1
    if occluder_cols is not None:
        depth[10:50, occluder_cols] = 0.8
        labels[10:50, occluder_cols] = 2
    return labels, depth


def test_an_object_in_the_open_has_nothing_hidden():
    labels, depth = _scene(None)
    assert hidden_outline_share(labels, depth, 1) == 0.0


def test_an_object_behind_a_nearer_one_on_one_side():
    # the nearer surface right against its left side: that side of the ring (2 px wide, its
    # 24 rows) of the whole ring (24 x 24 less 20 x 20 = 176 px) reads nearer
    labels, depth = _scene(slice(25, 30))
    share = hidden_outline_share(labels, depth, 1)
    assert share == 48 / 176
    # on both sides: twice that
    labels, depth = _scene(slice(25, 30))
    depth[10:50, 50:55] = 0.8
    assert hidden_outline_share(labels, depth, 1) == 96 / 176


def test_a_farther_neighbour_hides_nothing_and_no_readings_tell_nothing():
    labels, depth = _scene(slice(25, 30))
    depth[10:50, 25:30] = 1.1  # behind the object: it is in front of that one
    assert hidden_outline_share(labels, depth, 1) == 0.0
    ring_unread = depth.copy()
    ring_unread[labels == 0] = np.nan
    ring_unread[10:50, 25:30] = np.nan
    assert np.isnan(hidden_outline_share(labels, ring_unread, 1))
    assert np.isnan(hidden_outline_share(labels, depth, 7))  # no such object
