"""A ball's footprint is the sphere resting on the table that fits its points
(``fit/sphere.py: resting_sphere``): its diameter is the ball's to a millimetre where the free
fit's runs short by the silhouette's mixed pixels, and a sphere that does not rest on the
table keeps the free fit. A ball whose free fit fails the tests gets a second look by the
resting sphere (``_resting_accept``); an upright cup does not pass it.

Rendered with the simulator's Kinect v2 model (``viewed_objects.py``: time-of-flight noise and
flying pixels at the silhouette), balls of 6-12 cm from the camera poses of the roundness tests.
"""

import numpy as np
import pytest
from rendered_scene import rendered_d435
from viewed_objects import object_points

from ecgrasp.fit.footprint import fit_footprint
from ecgrasp.fit.sphere import (
    _flat_topped,
    _sphere_accept,
    _sphere_fit,
    resting_sphere,
    sphere_footprint,
)
from ecgrasp.simulate.scene import SceneObject
from ecgrasp.stats import upper_quantile

EYES = [(-0.15, 0.0, 0.70), (-0.15, 0.1, 0.45), (0.2, 0.1, 0.9), (-0.5, -0.05, 0.6)]
PLACES = [(-0.2, -0.5), (-0.35, -0.6), (0.0, -0.4)]


def _ball(diameter_m, xy=(-0.2, -0.5)):
    return SceneObject(1, "apple", "sphere", xy, 0.0, (diameter_m,) * 3, (0.7, 0.1, 0.1))


def test_the_resting_fit_gives_the_balls_diameter_and_centre():
    # 3 sizes x 4 camera poses x 3 places; on this grid the resting fit's diameter lies within
    # +0.02..+1.46 mm of the ball's, its centre within 1.63 mm; the free fit's diameter within
    # -5.1..+24.5 mm (a camera low over the table sees a thin cap of the ball)
    err_rest, err_free, seen = [], [], 0
    for diameter_m in (0.06, 0.08, 0.12):
        for eye in EYES:
            for xy in PLACES:
                pts = object_points(_ball(diameter_m, xy), eye_table_m=eye, rng=3)
                top = upper_quantile(pts[:, 2], 0.005)
                found = sphere_footprint(pts, top)
                if found is None:  # (seen from low down at the far corner: not a ball)
                    continue
                seen += 1
                centre, r = found
                assert abs(2 * r - diameter_m) < 0.002, (diameter_m, eye, xy, 2 * r)
                assert np.hypot(*(np.asarray(centre) - xy)) < 0.002, (diameter_m, eye, xy)
                _, r_free = _sphere_fit(pts[pts[:, 2] >= 0.25 * top])
                err_rest.append(abs(2 * r - diameter_m))
                err_free.append(abs(2 * r_free - diameter_m))
                # the footprint a gripper is planned on is the ball's
                f = fit_footprint(pts)
                assert f.round_ and abs(f.size_m[1] - diameter_m) < 0.002
    assert seen >= 30
    assert np.mean(err_rest) < np.mean(err_free) / 5


def test_a_sphere_off_the_table_keeps_the_free_fit():
    # half a sphere of radius 4 cm whose centre is 10 cm up (held above the table): no sphere
    # resting on the table fits it within a quarter of its radius
    rng = np.random.default_rng(0)
    d = rng.normal(size=(3000, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    d = d[d[:, 0] < 0]  # the half towards a camera on -x
    pts = np.array([0.1, -0.3, 0.10]) + 0.04 * d
    c3, r = _sphere_fit(pts)
    centre, r_out = resting_sphere(pts, c3[:2], r)
    assert r_out == r and np.array_equal(centre, c3[:2])


def test_an_exact_resting_sphere_is_recovered_from_a_poor_start():
    rng = np.random.default_rng(1)
    d = rng.normal(size=(2000, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    d = d[(d[:, 0] < 0.2) & (d[:, 2] > -0.5)]  # the front and top, as a camera sees them
    pts = np.array([0.05, 0.02, 0.035]) + 0.035 * d
    centre, r = resting_sphere(pts, np.array([0.06, 0.01]), 0.03)
    assert abs(r - 0.035) < 1e-6 and np.allclose(centre, [0.05, 0.02], atol=1e-6)


LIMITS = dict(
    max_residual=0.07,
    max_center_offset=0.35,
    max_height_diff=0.25,
    min_span_rad=np.radians(100.0),
    max_radius_m=0.15,
)


@pytest.mark.parametrize("eye,rng", [((-1.0, 0.3, 1.0), 0), ((0.4, -1.5, 0.9), 1)])
def test_a_far_ball_the_free_fits_tests_miss_gets_the_second_look(eye, rng):
    # a 7 cm ball 1.6-1.8 m from the camera: ~200 noisy points of its cap, whose free sphere
    # fails the tests; the resting sphere explains them, and better than an upright cylinder
    pts = object_points(_ball(0.07), eye_table_m=eye, rng=rng)
    top = upper_quantile(pts[:, 2], 0.005)
    upper = np.ascontiguousarray(pts[pts[:, 2] >= 0.25 * top])
    assert _sphere_accept(upper, top, **LIMITS) is None
    f = fit_footprint(pts)
    assert f.round_ and abs(f.size_m[1] - 0.07) < 0.002
    assert np.hypot(*(f.center_m[:2] - (-0.2, -0.5))) < 0.003


@pytest.mark.parametrize("eye", [*EYES, (-1.2, 0.0, 0.9), (-1.0, 0.3, 1.0)])
def test_an_upright_cup_is_no_ball_near_or_far(eye):
    cup = SceneObject(1, "cup", "cylinder", (-0.2, -0.5), 0.0, (0.075, 0.075, 0.09), (0.9,) * 3)
    assert not fit_footprint(object_points(cup, eye_table_m=eye, rng=0)).round_


@pytest.mark.parametrize(("seed", "cup_id"), [(216, 3), (254, 1), (264, 3)])
def test_an_upright_cup_whose_top_and_side_fit_a_wider_ball_is_no_ball(seed, cup_id):
    # rendered D435 scenes where a cup's flat top and side passed every test of a sphere
    # 20-30 mm wider (97-111 mm balls for 78-85 mm cups) until the flat top was checked
    scene, frame, res, tab = rendered_d435(seed)
    cup = scene.objects[cup_id - 1]
    assert cup.label == "cup"
    mask = frame.instance_mask
    (k,) = [k for k in res.ids if np.bincount(mask[res.labels == k]).argmax() == cup_id]
    i = list(tab["id"]).index(k)
    assert not tab["round"][i]
    assert tab["size_m"][i][0] < cup.size_m[0] + 0.005


def test_a_flat_top_is_told_from_a_balls_crown():
    rng = np.random.default_rng(2)
    d = rng.normal(size=(4000, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    ball = np.array([0.0, -0.5, 0.04]) + 0.04 * d[d[:, 2] > -0.3]
    ball += rng.normal(scale=0.001, size=ball.shape)
    assert not _flat_topped(ball, np.array([0.0, -0.5]), 0.04)
    # a cup of 4 cm radius, 9 cm tall (its top and the side facing the camera), against the
    # wider sphere a fit would put through it (5 cm radius, centre 5 cm up)
    t = rng.uniform(0, 2 * np.pi, 3000)
    rr = 0.04 * np.sqrt(rng.uniform(0, 1, 3000))
    top = np.c_[rr * np.cos(t), -0.5 + rr * np.sin(t), np.full(3000, 0.09)]
    a = rng.uniform(0, np.pi, 2000)
    side = np.c_[0.04 * np.cos(a), -0.5 - 0.04 * np.sin(a), rng.uniform(0.02, 0.09, 2000)]
    cup = np.concatenate([top, side]) + rng.normal(scale=0.001, size=(5000, 3))
    assert _flat_topped(cup, np.array([0.0, -0.5]), 0.05)
