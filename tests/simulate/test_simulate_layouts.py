"""Scene generation: named layouts, random layouts, footprints, camera poses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ecgrasp.errors import ConfigError
from ecgrasp.simulate import (
    CATALOGUE,
    DT_M,
    LAYOUT_NAMES,
    Footprint,
    SceneObject,
    footprint_distance,
    footprint_inside,
    named_layout,
    random_layout,
)
from ecgrasp.simulate.scene import wrap_half_pi
from ecgrasp.transforms import invert_transform


def _min_gap(scene) -> float:
    fps = scene.footprints()
    return min(
        (footprint_distance(a, b) for i, a in enumerate(fps) for b in fps[i + 1 :]),
        default=math.inf,
    )


def _dist_to_target(scene, label):
    t = scene.target.center_xy_table_m
    return [math.dist(o.center_xy_table_m, t) for o in scene.objects if o.label == label]


def test_footprint_distance_exact_values():
    a = Footprint("circle", (0.0, 0.0), 0.0, 0.08, 0.08)
    b = Footprint("circle", (0.10, 0.0), 0.0, 0.06, 0.06)
    assert footprint_distance(a, b) == pytest.approx(0.10 - 0.04 - 0.03)
    r = Footprint("rect", (0.0, 0.2), 0.0, 0.2, 0.1)  # y from 0.15 to 0.25
    assert footprint_distance(a, r) == pytest.approx(0.15 - 0.04)
    r2 = Footprint("rect", (0.3, 0.2), math.pi / 2, 0.2, 0.1)  # x from 0.25 to 0.35
    assert footprint_distance(r, r2) == pytest.approx(0.25 - 0.10)
    # 45° square corner towards a circle: distance from the centre to the corner.
    sq = Footprint("rect", (0.0, 0.0), math.pi / 4, 0.1, 0.1)
    c = Footprint("circle", (0.2, 0.0), 0.0, 0.02, 0.02)
    assert footprint_distance(sq, c) == pytest.approx(0.2 - 0.05 * math.sqrt(2) - 0.01)
    assert footprint_distance(r, Footprint("rect", (0.05, 0.2), 0.3, 0.1, 0.1)) < 0


def test_object_record_normalises_axes():
    o = SceneObject(1, "box", "box", (0.0, 0.0), 1.2, (0.05, 0.15, 0.06), (0.5, 0.5, 0.5))
    assert o.size_m == (0.15, 0.05, 0.06)
    assert o.yaw_rad == pytest.approx(wrap_half_pi(1.2 + math.pi / 2))
    assert -math.pi / 2 < o.yaw_rad <= math.pi / 2
    s = SceneObject(2, "apple", "sphere", (0.1, 0.2), 0.7, (0.08, 0.08, 0.5), (1, 0, 0))
    assert s.size_m == (0.08, 0.08, 0.08) and s.yaw_rad == 0.0
    np.testing.assert_allclose(s.center_table_m, [0.1, 0.2, 0.04])
    corners = o.footprint().corners_m()
    # counter-clockwise: positive shoelace area equal to l * w
    x, y = corners[:, 0], corners[:, 1]
    area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    assert area == pytest.approx(0.15 * 0.05)


@pytest.mark.parametrize("name", LAYOUT_NAMES)
def test_named_layouts_are_valid(name):
    scene = named_layout(name)
    assert scene.target_label == "apple"
    assert _min_gap(scene) >= -1e-9
    for fp in scene.footprints():
        assert footprint_inside(fp, scene.workspace_table_m)
    T = scene.T_base_from_table
    assert not np.allclose(T, np.eye(4)) and np.allclose(T[:3, :3], np.eye(3))
    # the camera is realistic: 0.5-1.2 m above the table, 30-70° below the horizontal
    T_tc = scene.T_table_from_camera
    height = T_tc[2, 3]
    forward = T_tc[:3, 2]
    elevation = math.degrees(math.asin(-forward[2]))
    assert 0.55 <= height <= 1.2
    assert 30 <= elevation <= 70


def test_experiment_layouts_follow_the_paper():
    e1, e2, e3 = (named_layout(f"experiment{k}") for k in (1, 2, 3))
    assert _dist_to_target(e1, "cup")[0] < DT_M
    assert min(_dist_to_target(e1, "box") + _dist_to_target(e1, "beverage")) > DT_M + 0.05
    assert _dist_to_target(e2, "box")[0] < DT_M and _dist_to_target(e2, "beverage")[0] > DT_M
    cup, box = _dist_to_target(e3, "cup")[0], _dist_to_target(e3, "box")[0]
    assert cup < box < DT_M - 0.01
    assert _dist_to_target(e3, "beverage")[0] > DT_M + 0.05
    # experiment 3's beverage stands near the workspace border
    bev = next(o for o in e3.objects if o.label == "beverage").footprint()
    assert not footprint_inside(bev, e3.workspace_table_m, margin_m=0.02)


def test_touching_layout_has_zero_gaps():
    fps = named_layout("touching").footprints()
    gaps = [footprint_distance(a, b) for i, a in enumerate(fps) for b in fps[i + 1 :]]
    assert sum(abs(g) < 1e-9 for g in gaps) >= 4


def test_ring_surrounds_the_target():
    scene = named_layout("ring")
    d = [math.dist(o.center_xy_table_m, scene.target.center_xy_table_m) for o in scene.objects]
    assert sum(x < DT_M for x in d[1:]) == 7


def test_unknown_layout_message():
    with pytest.raises(ConfigError, match="unknown layout 'nope'; choose one of experiment1"):
        named_layout("nope")


@pytest.mark.parametrize("seed", range(40))
def test_random_layouts_never_interpenetrate(seed):
    scene = random_layout(8, rng=seed)
    assert len(scene.objects) == 8
    assert [o.id for o in scene.objects] == list(range(1, 9))
    assert scene.target_label == "apple" and scene.seed == seed
    assert _min_gap(scene) >= 0.0
    for fp in scene.footprints():
        assert footprint_inside(fp, scene.workspace_table_m)
        assert fp.length_m >= fp.width_m and -math.pi / 2 < fp.yaw_rad <= math.pi / 2


def test_random_layouts_have_tight_clutter():
    tight = 0
    for seed in range(10):
        fps = random_layout(8, rng=seed).footprints()
        for i, a in enumerate(fps):
            nearest = min(footprint_distance(a, b) for j, b in enumerate(fps) if j != i)
            tight += nearest <= 0.03 + 1e-9
    assert tight >= 0.7 * 80  # most objects have a neighbour within 0-3 cm


def test_random_layout_is_seeded_and_cameras_see_the_workspace():
    a, b = random_layout(6, rng=3), random_layout(6, rng=3)
    assert a.objects == b.objects and np.array_equal(a.T_base_from_camera, b.T_base_from_camera)
    assert random_layout(6, rng=4).objects != a.objects
    from ecgrasp.simulate.kinect import SD_INTRINSICS
    from ecgrasp.simulate.layouts import project_table_points

    for seed in range(10):
        s = random_layout(3, rng=seed)
        x0, y0, x1, y1 = s.workspace_table_m
        corners = np.array([[x, y, 0.0] for x in (x0, x1) for y in (y0, y1)])
        uv, z = project_table_points(s.T_table_from_camera, corners, SD_INTRINSICS)
        assert np.all((uv >= 0) & (uv < [512, 424])) and np.all(z > 0.5)
        h = (invert_transform(s.T_base_from_table) @ s.T_base_from_camera)[2, 3]
        assert 0.6 <= h <= 1.2


def test_random_layout_other_classes_and_gap_range():
    s = random_layout(
        5, rng=0, target_label="orange", labels=["cup", "can"], gap_range_m=(0.01, 0.02)
    )
    assert s.target_label == "orange"
    assert {o.label for o in s.objects} - {"orange"} <= {"cup", "can"}
    assert _min_gap(s) >= 0.01 - 1e-9
    assert set(CATALOGUE) >= {"apple", "cup", "can", "bottle", "cereal_box", "bowl", "orange"}


def test_random_layout_error_messages():
    with pytest.raises(ConfigError, match="n_objects must be at least 1, got 0"):
        random_layout(0, rng=0)
    with pytest.raises(ConfigError, match="could not place 60 objects without overlap"):
        random_layout(60, rng=0, max_tries=30)
    with pytest.raises(ConfigError, match="unknown object class 'sofa'"):
        random_layout(3, rng=0, labels=["sofa"])
    with pytest.raises(ConfigError, match="gap_range_m must be"):
        random_layout(3, rng=0, gap_range_m=(0.03, 0.01))


def test_centres_in_both_frames():
    scene = named_layout("experiment3")
    np.testing.assert_allclose(scene.centers_table_m[0], [-0.12, -0.50, 0.038])  # a 76 mm apple
    np.testing.assert_allclose(scene.centers_base_m - scene.centers_table_m, [[0, 0, -0.04]] * 4)
    assert scene.workspace_base_m == scene.workspace_table_m


def _boundary(fp: Footprint, n: int = 800) -> np.ndarray:
    if fp.kind == "circle":
        a = np.linspace(0, 2 * np.pi, n, endpoint=False)
        return np.asarray(fp.center_xy_m) + fp.radius_m * np.c_[np.cos(a), np.sin(a)]
    c = fp.corners_m()
    t = np.linspace(0, 1, n // 4, endpoint=False)[:, None]
    return np.concatenate([c[k] + t * (c[(k + 1) % 4] - c[k]) for k in range(4)])


def test_footprint_distance_matches_brute_force():
    rng = np.random.default_rng(0)
    for _ in range(80):
        fps = []
        for _ in range(2):
            kind = "rect" if rng.uniform() < 0.6 else "circle"
            length, width = sorted(rng.uniform(0.03, 0.2, 2), reverse=True)
            if kind == "circle":
                width = length
            fps.append(
                Footprint(
                    kind, tuple(rng.uniform(-0.15, 0.15, 2)), rng.uniform(-1.5, 1.5), length, width
                )
            )
        d = footprint_distance(*fps)
        pa, pb = _boundary(fps[0]), _boundary(fps[1])
        brute = np.min(np.linalg.norm(pa[:, None] - pb[None], axis=2))
        if d > 1e-3:
            # boundary sampling over-estimates the true gap by at most the sample spacing
            assert brute - 0.002 <= d <= brute + 1e-9
        elif d < -1e-3:
            # overlapping: the boundaries cross, or one footprint contains the other's centre
            dot = [Footprint("circle", f.center_xy_m, 0.0, 1e-9, 1e-9) for f in fps]
            contains = (
                footprint_distance(dot[0], fps[1]) < 0 or footprint_distance(dot[1], fps[0]) < 0
            )
            assert brute < 0.002 or contains
