"""The table's own far edge: a low strip at the border of the table's extent, of the table's
colour, is no object; a low object of its own colour there, or a strip of the table's colour
away from the border, is kept. On the real frames the strips along the far edges of uois
frames 1, 2, 7 and 8 go, and nothing else."""

import numpy as np
import pytest
from test_seg_realdata import uois, with_and_without

from ecgrasp.segment.params import SegmentParams
from ecgrasp.segment.segmenter import segment_frame
from ecgrasp.segment.table_edge import is_table_edge

H, W = 60, 80
TABLE_RGB = (150, 120, 90)
HULL = np.array([[0.0, 0.0], [0.079, 0.0], [0.079, 0.059], [0.0, 0.059]])  # 1 mm per pixel


def _strip(rows=slice(0, 6), cols=slice(20, 60), colour=TABLE_RGB):
    """Labels with one cluster (id 1) on a strip of the image, the table plane 1 mm per
    pixel (x = column, y = row), and the colour image: the table, the strip in ``colour``."""
    labels = np.zeros((H, W), np.int32)
    labels[rows, cols] = 1
    rgb = np.empty((H, W, 3), np.uint8)
    rgb[:] = TABLE_RGB
    rgb[labels == 1] = colour
    rr, cc = np.nonzero(labels == 1)
    xy = np.stack([cc * 0.001, rr * 0.001], axis=1)
    return rr, cc, xy, labels, rgb


def test_a_strip_of_the_tables_colour_at_its_border_is_the_table():
    rr, cc, xy, labels, rgb = _strip()  # rows 0-5: along the border y = 0
    assert is_table_edge(rr, cc, xy, labels, 1, rgb, HULL)
    rgb[labels == 1] = (160, 128, 95)  # a little lighter: still the table's colour
    assert is_table_edge(rr, cc, xy, labels, 1, rgb, HULL)


def test_an_object_of_its_own_colour_or_a_strip_inside_the_table_is_kept():
    rr, cc, xy, labels, rgb = _strip(colour=(60, 90, 200))  # a blue strip at the border
    assert not is_table_edge(rr, cc, xy, labels, 1, rgb, HULL)
    rr, cc, xy, labels, rgb = _strip(rows=slice(25, 31))  # table-coloured, 25 mm inside
    assert not is_table_edge(rr, cc, xy, labels, 1, rgb, HULL)
    rr, cc, xy, labels, rgb = _strip()
    assert not is_table_edge(rr, cc, xy, labels, 1, rgb, np.zeros((0, 2)))  # no extent
    assert not is_table_edge(rr[:0], cc[:0], xy[:0], labels, 1, rgb, HULL)  # no pixels


# (frame, the strip's image box x0, y0, x1, y1), checked on the overlays
# (8: the table's far part on the right, 3-4 mm above the plane fitted on the table's patch)
STRIPS = [
    (1, (37, 2, 111, 16)),
    (2, (392, 8, 519, 25)),
    (7, (433, 67, 613, 108)),
    (8, (439, 120, 604, 148)),
]


@pytest.mark.realdata
@pytest.mark.parametrize("frame, box", STRIPS)
def test_the_strips_along_the_uois_tables_far_edges_are_dropped(frame, box):
    d, K, rgb = uois(frame, rgb=True)
    # the rule alone (the board's rim rule drops some of these strips too: standing.py; and
    # the noise rule frame 8's, a strip no higher than the table's noise there: reject_noise)
    off = (("reject_noise", "noise_sigmas", 0.0),)
    alone = SegmentParams(board_reject=False, tuning=off)
    a = segment_frame(d, K, rng=0, rgb=rgb, params=alone)
    b = segment_frame(
        d,
        K,
        rng=0,
        rgb=rgb,
        params=SegmentParams(drop_table_edges=False, board_reject=False, tuning=off),
    )
    assert len(a.ids) == len(b.ids) - 1
    x0, y0, x1, y1 = box
    inside = b.labels[y0 : y1 + 1, x0 : x1 + 1]
    k = np.bincount(inside[inside > 0]).argmax()
    ys, xs = np.nonzero(b.labels == k)
    assert xs.min() >= x0 and xs.max() <= x1 and ys.min() >= y0 and ys.max() <= y1
    assert not (a.labels[b.labels == k] > 0).any()
    both = segment_frame(d, K, rng=0, rgb=rgb)  # both rules on: dropped too
    assert not (both.labels[b.labels == k] > 0).any()


@pytest.mark.realdata
@pytest.mark.parametrize(
    "frame", [("uois", i) for i in (0, 3, 4, 5, 6)] + [("pcl", i) for i in range(3)]
)
def test_the_other_real_frames_are_unchanged(frame):
    a, b = with_and_without(frame, SegmentParams(drop_table_edges=False))
    assert np.array_equal(a.labels, b.labels)
