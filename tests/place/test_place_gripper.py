"""The gripper model: grasps of an object, the hand's sweep, and what stands in its way."""

import dataclasses
import math

import numpy as np
import pytest

from ecgrasp.place.gripper import (
    Boxes,
    GripperParams,
    grasp_yaws,
    grasps_of,
    in_the_way,
    rect_gaps_m,
    width_across,
)
from ecgrasp.place.opening import opened_wide
from ecgrasp.simulate.footprint import footprint_distance
from ecgrasp.simulate.scene import Footprint

GP = GripperParams()


def _grasps(size, *, yaw=0.0, round_=False, xy=(0.0, 0.0), gripper=GP):
    return grasps_of(
        0,
        center_xy_m=np.array(xy),
        yaw_rad=yaw,
        size_m=np.array(size),
        round_=round_,
        gripper=gripper,
    )


def _boxes(rows):
    """rows: (x, y, yaw, length, width, height)."""
    a = np.array(rows, dtype=np.float64).reshape(-1, 6)
    return Boxes(a[:, :2], a[:, 2], a[:, 3:5] / 2, a[:, 5])


def test_the_yaws_tried_include_the_objects_length_and_width_axes():
    yaws = grasp_yaws(0.3, 15.0)
    assert len(yaws) == 12
    for axis in (0.3, 0.3 + math.pi / 2):
        assert np.min(np.abs(np.sin(yaws - axis))) < 1e-12


def test_a_long_box_is_grasped_only_across_it():
    # 12 x 4 cm: across its width (4 cm) it fits, along its length not, nor at 45°
    gs, narrow = _grasps((0.12, 0.04, 0.05))
    assert narrow == pytest.approx(0.04)
    assert gs and all(g.width_m <= GP.widest_object_m for g in gs)
    assert all(abs(math.cos(g.yaw_rad)) < math.cos(math.radians(60)) for g in gs)
    across = min(gs, key=lambda g: g.width_m)
    assert abs(math.sin(across.yaw_rad)) == pytest.approx(1.0)
    assert across.opening_m == pytest.approx(0.04 + 2 * GP.opening_margin_m)


def test_a_round_object_fits_at_every_yaw_a_square_one_only_square_on():
    round_gs, _ = _grasps((0.08, 0.08, 0.1), round_=True)
    square_gs, _ = _grasps((0.08, 0.08, 0.1))
    assert len(round_gs) == 12
    assert len(square_gs) == 2  # 0° and 90°: at 15° its extent is 0.08·(cos + sin) = 9.8 cm
    np.testing.assert_allclose(
        width_across(np.radians(45.0), yaw_rad=0.0, size_m=np.array([0.08, 0.08]), round_=False),
        0.08 * math.sqrt(2),
    )


def test_too_wide_at_every_yaw_has_no_grasp():
    gs, narrow = _grasps((0.21, 0.15, 0.03))
    assert gs == [] and narrow == pytest.approx(0.15)


def test_the_fingertips_go_down_half_the_height_at_most_the_finger_length():
    (g, *_), _ = _grasps((0.06, 0.06, 0.08), round_=True)
    assert g.z_tip_m == pytest.approx(0.04)
    (g, *_), _ = _grasps((0.06, 0.06, 0.22), round_=True)
    assert g.z_tip_m == pytest.approx(0.22 - GP.finger_length_m)


def test_the_prisms_sit_outside_the_opening_and_the_palm_above_the_fingers():
    (g, *_), _ = _grasps((0.06, 0.06, 0.1), round_=True)
    c, h, z = g.prisms()
    u = np.array([math.cos(g.yaw_rad), math.sin(g.yaw_rad)])
    # finger 1 from o/2 to o/2 + t along u, finger 2 mirrored, palm over both
    assert (c[0] @ u - h[0, 0]) == pytest.approx(g.opening_m / 2)
    assert (c[1] @ u + h[1, 0]) == pytest.approx(-g.opening_m / 2)
    assert h[2, 0] == pytest.approx(g.opening_m / 2 + GP.finger_thickness_m)
    assert z[0] == z[1] == g.z_tip_m and z[2] == pytest.approx(g.z_tip_m + GP.finger_length_m)
    rec = g.to_dict()
    assert [b["name"] for b in rec["finger_boxes"]] == ["finger 1", "finger 2", "palm"]


@pytest.mark.parametrize("seed", range(4))
def test_rectangle_gaps_agree_with_the_exact_footprint_distance(seed):
    rng = np.random.default_rng(seed)
    n = 300
    c2 = rng.uniform(-0.15, 0.15, (n, 2))
    h2 = rng.uniform(0.005, 0.06, (n, 2))
    yaw2 = rng.uniform(-np.pi, np.pi, n)
    c1, h1, yaw1 = np.array([0.01, -0.02]), np.array([0.05, 0.01]), 0.4
    gaps = rect_gaps_m(c1, h1, yaw1, c2, h2, yaw2)
    a = Footprint("rect", tuple(c1), yaw1, 2 * h1[0], 2 * h1[1])
    for k in range(n):
        L, W, y = 2 * h2[k, 0], 2 * h2[k, 1], yaw2[k]
        if W > L:
            L, W, y = W, L, y + np.pi / 2
        d = footprint_distance(a, Footprint("rect", tuple(c2[k]), y, L, W))
        assert (gaps[k] > 0) == (d > 0)  # the same verdict
        if d > 0:
            assert gaps[k] <= d + 1e-12  # a lower bound of the distance


def test_a_tall_neighbour_beside_the_fingers_is_in_the_way_a_low_one_is_not():
    # the target (8 cm round, 10 cm tall) at the origin, jaws along x, open 8.5 cm: finger 1
    # spans x 4.25-5.25 cm
    (g, *_), _ = _grasps((0.08, 0.08, 0.10), round_=True)
    assert g.yaw_rad == 0.0
    boxes = _boxes(
        [
            (0.0, 0.0, 0.0, 0.08, 0.08, 0.10),  # the target itself
            (0.085, 0.0, 0.0, 0.05, 0.05, 0.12),  # tall, 7.5 mm beyond finger 1's outer side
            (-0.085, 0.0, 0.0, 0.05, 0.05, 0.03),  # beyond finger 2, below the fingertips (5 cm)
            (0.0, 0.09, 0.0, 0.05, 0.05, 0.12),  # beside the jaws, 5.5 cm from the palm's side
        ]
    )
    assert in_the_way(g, boxes, clearance_m=0.01) == [(1, "finger 1")]
    assert in_the_way(g, boxes, clearance_m=0.007) == []  # 7.5 mm gap > 7 mm clearance


def test_the_palm_meets_what_stands_higher_than_the_fingers_between_them():
    # a 3 cm target, 3 cm tall: fingertips at 1.5 cm, the palm's bottom at 6.5 cm. A box
    # beside it across the jaws reaches 5 mm into the hand's 2 cm wide footprint between the
    # fingers (which start 1.75 cm out along the jaws): only the palm can meet it
    (g, *_), _ = _grasps((0.03, 0.03, 0.03), round_=True)
    for height, hit in ((0.10, [(1, "palm")]), (0.05, [])):
        boxes = _boxes([(0.0, 0.0, 0.0, 0.03, 0.03, 0.03), (0.0, 0.02, 0.0, 0.03, 0.03, height)])
        assert in_the_way(g, boxes, clearance_m=0.0) == hit


def test_gripper_parameters_are_checked():
    with pytest.raises(ValueError, match="yaw_step_deg"):
        GripperParams(yaw_step_deg=30)
    with pytest.raises(ValueError, match="max_opening_m"):
        GripperParams(max_opening_m=0)
    with pytest.raises(ValueError, match="approach"):
        GripperParams(approach="side")


def test_a_grasp_opens_as_wide_as_the_neighbours_let_it():
    # a 6 cm cup at the origin, grasped along x (opening 6.5 cm: fingers 3.25-4.25 cm out)
    (g, *_), _ = _grasps((0.06, 0.06, 0.1), round_=True)
    assert g.yaw_rad == pytest.approx(0.0) and g.opening_m == pytest.approx(0.065)
    # alone it opens fully
    alone = _boxes([(0.0, 0.0, 0.0, 0.06, 0.06, 0.1)])
    assert opened_wide(g, alone, clearance_m=0.01, max_opening_m=0.085).opening_m == (
        pytest.approx(0.085)
    )
    # a box whose near face is 6.0 cm out along +x: finger 1's outer face (o/2 + 1 cm) must
    # keep 1 cm from it, o/2 <= 6.0 - 1 - 1 = 4.0 cm
    boxes = _boxes([(0.0, 0.0, 0.0, 0.06, 0.06, 0.1), (0.08, 0.0, 0.0, 0.04, 0.04, 0.1)])
    wide = opened_wide(g, boxes, clearance_m=0.01, max_opening_m=0.085)
    assert wide.opening_m == pytest.approx(0.080) and wide.yaw_rad == g.yaw_rad
    assert in_the_way(wide, boxes, clearance_m=0.01) == []
    wider = dataclasses.replace(wide, opening_m=wide.opening_m + 0.002)
    assert in_the_way(wider, boxes, clearance_m=0.01) != []
    # one already in the way at the least opening: the grasp stays as it is
    tight = _boxes([(0.0, 0.0, 0.0, 0.06, 0.06, 0.1), (0.065, 0.0, 0.0, 0.04, 0.04, 0.1)])
    assert opened_wide(g, tight, clearance_m=0.01, max_opening_m=0.085) is g
