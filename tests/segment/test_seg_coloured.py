"""coloured_objects: a small object seen past a nearer one, its depth readings too few and too
scattered for the clustering, is a free image region of a hue of its own with readings well
above the table; its two sides past the occluder are one object. The unread part of an object
of its hue, its fringe, and regions of the table's colour or no hue are not objects; on the
real frames it finds the yellow block behind the bottle of uois frame 8 and nothing else."""

import numpy as np
import pytest
from test_seg_realdata import _label_at, uois, with_and_without

from ecgrasp.segment.coloured import coloured_objects
from ecgrasp.segment.params import SegmentParams
from ecgrasp.segment.segmenter import segment_frame

P = SegmentParams()  # the defaults users run

H, W = 120, 160
TABLE_RGB = (150, 120, 90)
YELLOW = (210, 180, 40)
BLUE = (40, 70, 200)
OFF = SegmentParams(coloured_min_hue_deg=0)


class _Scene:
    """A flat table (table frame: z = 0, 1 mm per pixel; camera depth 1 m) onto which
    :meth:`paint` puts boxes of colour, height and camera depth, read at a random share of
    their pixels (NaN elsewhere), either free or as an object already found."""

    def __init__(self, rng=0):
        self.gen = np.random.default_rng(rng)
        v, u = np.mgrid[0:H, 0:W]
        self.pts = np.stack([u * 0.001, v * 0.001, np.zeros((H, W))], -1).astype(np.float32)
        self.depth = np.ones((H, W), np.float32)
        self.rgb = np.empty((H, W, 3), np.uint8)
        self.rgb[:] = TABLE_RGB
        self.labels = np.zeros((H, W), np.int32)

    def paint(self, box, colour, *, height_m=0.04, depth_m=1.0, read_share=0.3, label=0):
        r0, r1, c0, c1 = box
        inside = np.zeros((H, W), bool)
        inside[r0:r1, c0:c1] = True
        self.rgb[inside] = colour
        self.pts[..., 2][inside] = height_m + self.gen.normal(0, 0.003, inside.sum())
        self.depth[inside] = depth_m
        self.labels[inside] = label
        unread = inside & (self.gen.random((H, W)) >= (1.0 if label else read_share))
        self.pts[unread] = np.nan
        self.depth[unread] = np.nan
        return inside

    def run(self, **kw):
        with np.errstate(invalid="ignore"):
            leftover = (self.pts[..., 2] >= 0.005) & (self.labels == 0)
        table = np.abs(np.nan_to_num(self.pts[..., 2], nan=1.0)) < 0.005
        out, k = coloured_objects(
            self.labels,
            self.pts,
            self.depth,
            leftover,
            self.rgb,
            table,
            **kw,
            min_hue_deg=P.coloured_min_hue_deg,
        )
        return out, k, leftover


def test_a_region_of_its_own_hue_with_readings_above_the_table_is_one_object():
    s = _Scene()
    s.paint((50, 70, 60, 75), YELLOW)  # 300 px, ~90 readings
    out, k, left = s.run()
    assert k == 1
    assert np.array_equal(out > 0, left)  # its readings, all of them, nothing else


def test_too_few_readings_a_small_region_or_low_readings_are_not_an_object():
    s = _Scene()
    s.paint((50, 70, 60, 75), YELLOW, read_share=0.03)  # ~9 readings
    assert s.run()[1] == 0
    s = _Scene()
    s.paint((50, 56, 60, 66), YELLOW, read_share=1.0)  # 36 px, under min_region_px
    assert s.run()[1] == 0
    s = _Scene()
    s.paint((50, 70, 60, 75), YELLOW, height_m=0.01)  # 1 cm: not well above the table
    assert s.run()[1] == 0


def test_the_table_colour_or_a_grey_region_is_not_an_object():
    s = _Scene()
    s.paint((50, 70, 60, 75), (160, 128, 95))  # the table's colour, a little lighter
    assert s.run()[1] == 0
    s = _Scene()
    s.paint((50, 70, 60, 75), (120, 120, 122))  # grey: no hue (black and grey: dark.py)
    assert s.run()[1] == 0


def test_a_region_beside_an_object_of_its_hue_is_that_objects_unread_part():
    # the shaded side of a yellow object found: darker, the same hue
    s = _Scene()
    s.paint((50, 70, 75, 100), (240, 215, 60), height_m=0.1, label=1)
    s.paint((50, 70, 60, 75), (120, 100, 20))
    assert s.run()[1] == 0
    # beside a blue object, or a grey one (no hue to share), it is an object of its own
    for colour in (BLUE, (200, 200, 200)):
        s = _Scene()
        s.paint((50, 70, 75, 100), colour, height_m=0.1, label=1)
        s.paint((50, 70, 60, 75), YELLOW)
        assert s.run()[1] == 1


def test_readings_level_with_a_neighbour_are_its_fringe():
    s = _Scene()
    s.paint((50, 70, 75, 100), BLUE, height_m=0.04, label=1)  # level with the region
    region = s.paint((50, 70, 60, 75), YELLOW, read_share=0.6)
    out, k, left = s.run()
    assert k == 1
    cols = np.nonzero(left & region)[1]
    taken = np.nonzero(out)[1]
    # readings within 5 px of the object (and 2 cm of its points) are left out, the rest taken
    assert taken.max() < 70
    assert len(taken) == (cols < 70).sum()


def test_the_two_sides_of_an_object_past_a_nearer_one_are_one_object():
    s = _Scene()
    s.paint((30, 90, 70, 90), BLUE, height_m=0.2, depth_m=0.8, label=1)  # the occluder
    left_side = s.paint((55, 75, 55, 70), YELLOW)
    right_side = s.paint((55, 75, 90, 105), YELLOW)
    out, k, left = s.run()
    assert k == 1
    assert (out[left & left_side] == 1).all() and (out[left & right_side] == 1).all()
    # the occluder at the regions' depth: it hides nothing, the two are two objects
    s.depth[s.labels == 1] = 1.0
    out, k, _ = s.run()
    assert k == 2
    assert set(np.unique(out[left & left_side])) != set(np.unique(out[left & right_side]))


def test_the_other_side_of_an_object_found_past_the_occluder_is_not_a_new_object():
    s = _Scene()
    s.paint((30, 90, 70, 90), BLUE, height_m=0.2, depth_m=0.8, label=1)
    s.paint((55, 75, 90, 105), YELLOW, label=2)  # the right side, found
    s.paint((55, 75, 55, 70), YELLOW)
    assert s.run()[1] == 0
    # an object of another hue behind the occluder takes nothing
    s.rgb[s.labels == 2] = (200, 40, 40)
    assert s.run()[1] == 1


def test_no_readings_or_no_table_gives_nothing():
    s = _Scene()
    s.paint((50, 70, 60, 75), YELLOW)
    _, k, left = s.run()
    assert k == 1
    with np.errstate(invalid="ignore"):
        table = np.abs(np.nan_to_num(s.pts[..., 2], nan=1.0)) < 0.005
    empty = np.zeros_like(left)
    assert (
        coloured_objects(
            s.labels,
            s.pts,
            s.depth,
            empty,
            s.rgb,
            table,
            min_hue_deg=P.coloured_min_hue_deg,
        )[1]
        == 0
    )
    assert (
        coloured_objects(
            s.labels,
            s.pts,
            s.depth,
            left,
            s.rgb,
            empty,
            min_hue_deg=P.coloured_min_hue_deg,
        )[1]
        == 0
    )


@pytest.mark.realdata
def test_the_yellow_block_behind_the_bottle_in_uois_frame_8_is_one_object():
    """A brick about 13 cm long lies behind the bottle: about 140 pixels show on each side,
    with 24 and 116 readings that scatter over 1-10 cm and link into no cluster."""
    d, K, rgb = uois(8, rgb=True)
    a = segment_frame(d, K, rng=0, rgb=rgb)
    b = segment_frame(d, K, rng=0, rgb=rgb, params=OFF)
    bottle = _label_at(a.labels, 355, 130)
    left, right = _label_at(a.labels, 320, 180), _label_at(a.labels, 387, 178)
    assert left > 0 and left == right and left != bottle
    assert _label_at(b.labels, 320, 180) == 0 and _label_at(b.labels, 387, 178) == 0
    assert len(a.ids) == len(b.ids) + 1
    ys, xs = np.nonzero(a.labels == left)
    assert xs.min() <= 321 and xs.max() >= 390  # both sides
    assert ((ys >= 165) & (ys <= 195) & (xs >= 310) & (xs <= 400)).all()
    assert a.point_counts[a.ids == left][0] >= 100


@pytest.mark.realdata
@pytest.mark.parametrize("frame", [("uois", i) for i in range(8)] + [("pcl", i) for i in range(3)])
def test_the_other_real_frames_are_unchanged(frame):
    a, b = with_and_without(frame, OFF)
    assert np.array_equal(a.labels, b.labels)
    assert "coloured" in a.timings_ms and "coloured" not in b.timings_ms


def test_a_small_simulated_box_past_nearer_objects_is_found_only_with_the_pass():
    """Simulated scene 309: a box shows 42 readings past the objects in front of it; the
    clustering leaves them in groups under 40 points."""
    from ecgrasp.simulate import random_layout, render_frame

    scene = random_layout(8, rng=309, gap_range_m=(0.01, 0.03))
    f = render_frame(scene, rng=309)
    box = f.instance_mask == 3
    kw = {"T_base_from_camera": f.T_base_from_camera, "rng": 309, "rgb": f.color_rgb}
    with_pass = segment_frame(f.depth_m, f.intrinsics, **kw)
    without = segment_frame(f.depth_m, f.intrinsics, params=OFF, **kw)
    assert (without.labels[box] > 0).sum() == 0
    ks, counts = np.unique(with_pass.labels[box & (with_pass.labels > 0)], return_counts=True)
    assert len(ks) == 1 and counts[0] >= 20
    assert (f.instance_mask[with_pass.labels == ks[0]] == 3).mean() > 0.8
    assert len(with_pass.ids) == len(without.ids) + 1


def test_a_region_reaching_far_past_its_readings_is_judged_on_the_part_near_them():
    # readings only in the region's top rows: the region is searched within 12 px of them,
    # and its neighbours on a ring that reaches past that window
    s = _Scene()
    region = s.paint((30, 100, 60, 75), YELLOW, read_share=0.5)
    s.pts[50:][region[50:]] = np.nan
    s.depth[50:][region[50:]] = np.nan
    s.paint((30, 100, 75, 95), BLUE, height_m=0.1, label=1)
    out, k, left = s.run()
    assert k == 1
    assert np.array_equal(out > 0, left & region & (np.arange(H)[:, None] < 50))
    s.rgb[s.labels == 1] = (240, 215, 60)  # the neighbour yellow too: its unread part
    assert s.run()[1] == 0
