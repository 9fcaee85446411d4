"""split_stacked: an object standing on another one's top face, of another colour, is split off
at that face; one object, one colour, or a top covering the face is not."""

import numpy as np
import pytest
from synth_scene import camera_pose
from test_seg_touching import BLUE, RED, VGA, Thing, _purity, _scene

from ecgrasp.segment.params import SegmentParams
from ecgrasp.segment.segmenter import segment_frame
from ecgrasp.segment.stacked import split_stacked

P = SegmentParams()  # the defaults users run

BOX = Thing("box", (0.0, 0.0), (0.12, 0.08, 0.07))
CAN_ON_BOX = Thing("cylinder", (0.0, 0.01), (0.06, 0.06, 0.17))  # stands on the box's top


def _split(things, colours, *, rng=0, **kw):
    noisy, rgb, pts, lab, which = _scene(things, colours, rng=rng)
    assert lab.max() == 1  # one Euclidean cluster
    kw.setdefault("min_face_area_m2", P.split_stacked_face_m2)
    out, n = split_stacked(lab, pts, noisy, rgb, fx=VGA.fx, fy=VGA.fy, **kw)
    return out, n, which


@pytest.mark.parametrize("rng", [0, 1])
def test_a_can_standing_on_a_box_of_another_colour_is_split_off(rng):
    out, n, which = _split([BOX, CAN_ON_BOX], [BLUE, RED], rng=rng)
    assert n == 2
    got = {}
    for k in (1, 2):
        share, thing = _purity(out, which, k)
        assert share > 0.98, share
        got[thing] = k
    assert got == {1: 1, 2: 2}  # the box keeps the label, the can takes the new one


def test_a_can_on_a_box_of_the_same_colour_stays_one_cluster():
    _, n, _ = _split([BOX, CAN_ON_BOX], [RED, RED])
    assert n == 1


def test_a_top_covering_the_whole_face_is_no_object_on_it():
    # a lid-like top as wide as the box: the face does not show around it
    square = Thing("box", (0.0, 0.0), (0.08, 0.08, 0.07))
    top = Thing("cylinder", (0.0, 0.0), (0.085, 0.085, 0.10))
    out, n, _ = _split([square, top], [BLUE, RED])
    assert n == 1
    assert out.max() == 1


def test_a_plain_box_has_no_face_below_its_top():
    out, n, _ = _split([Thing("box", (0.0, 0.0), (0.12, 0.08, 0.16))], [RED])
    assert n == 1
    assert out.max() == 1


def test_segment_frame_splits_stacked_objects_only_with_colour_and_the_option_on():
    noisy, rgb, _, _, _ = _scene([BOX, CAN_ON_BOX], [BLUE, RED])
    T_bc = camera_pose(height_m=0.45, back_m=0.45)  # the table frame as the base frame
    depth = np.nan_to_num(noisy)

    def count(params, colour=True):
        res = segment_frame(
            depth, VGA, T_base_from_camera=T_bc, rng=0, rgb=rgb if colour else None, params=params
        )
        return len(res.ids), res.timings_ms

    # split_touching off, so that this step alone decides
    n_on, timings = count(SegmentParams(split_touching_area_m2=0))
    assert n_on == 2 and "stacked" in timings
    assert count(SegmentParams(split_touching_area_m2=0), colour=False)[0] == 1
    assert count(SegmentParams(split_touching_area_m2=0, split_stacked_face_m2=0))[0] == 1


def test_a_tin_and_an_eraser_side_by_side_on_a_box_are_two_objects():
    # touching each other on the box's top: one piece above the box's face, parted again at
    # the eraser's own top, which the tin rises above
    base = Thing("box", (0.0, 0.0), (0.20, 0.12, 0.06))
    tin = Thing("cylinder", (-0.04, 0.02), (0.06, 0.06, 0.20))
    eraser = Thing("box", (0.03, 0.0), (0.08, 0.05, 0.09))
    out, n, which = _split([base, tin, eraser], [BLUE, RED, (40, 170, 60)])
    assert n == 3
    seen = set()
    for k in (1, 2, 3):
        share, thing = _purity(out, which, k)
        assert share > 0.9, share
        seen.add(thing)
    assert seen == {1, 2, 3}
