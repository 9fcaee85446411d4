"""Footprints: the box of a visible surface, Rs, El and the yaw convention."""

import numpy as np
import pytest

from ecgrasp.fit.footprint import (
    SQRT2,
    canonical_yaw,
    fit_footprint,
    polygon_moments,
    rectangle_corners,
)


def box_surface(center, yaw, size, *, n=4000, noise=0.0, view=(0.0, -1.0), rng=0):
    """Points on a box's top and the two side faces that face the ``view`` direction."""
    g = np.random.default_rng(rng)
    l, w, h = size
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s], [s, c]])
    parts = [np.c_[g.uniform(-l / 2, l / 2, n), g.uniform(-w / 2, w / 2, n), np.full(n, h)]]
    v_local = R.T @ np.asarray(view)  # towards the camera, in the box frame
    m = n // 2
    su = -np.sign(v_local[0]) or 1.0
    sv = -np.sign(v_local[1]) or 1.0
    parts.append(np.c_[np.full(m, su * l / 2), g.uniform(-w / 2, w / 2, m), g.uniform(0, h, m)])
    parts.append(np.c_[g.uniform(-l / 2, l / 2, m), np.full(m, sv * w / 2), g.uniform(0, h, m)])
    p = np.vstack(parts)
    p[:, :2] = p[:, :2] @ R.T + np.asarray(center)
    return p + g.normal(0, noise, p.shape)


def _yaw_err_deg(a, b):
    d = (a - b + np.pi / 2) % np.pi - np.pi / 2
    return abs(np.degrees(d))


@pytest.mark.parametrize("method", ["pca", "min-area"])
@pytest.mark.parametrize("yaw", [0.0, 0.4, -1.2, np.pi / 2])
def test_recovers_a_box_far_from_the_origin(method, yaw):
    center = (12.3, -7.1)
    pts = box_surface(center, yaw, (0.12, 0.06, 0.09), noise=0.001, rng=1)
    f = fit_footprint(pts, method=method)
    np.testing.assert_allclose(f.center_m[:2], center, atol=0.0025)
    assert f.center_m[2] == pytest.approx(f.size_m[2] / 2)
    assert _yaw_err_deg(f.yaw_rad, yaw) < 1.0
    np.testing.assert_allclose(f.size_m, [0.12, 0.06, 0.09], atol=0.003)
    assert -np.pi / 2 < f.yaw_rad <= np.pi / 2


def test_ellipse_is_the_circumscribed_ellipse_of_the_rectangle():
    f = fit_footprint(box_surface((0.3, 0.2), 0.7, (0.10, 0.04, 0.05), rng=2))
    l, w = f.size_m[:2]
    np.testing.assert_allclose(f.ellipse_semi_axes_m, [SQRT2 * l / 2, SQRT2 * w / 2])
    # every corner of Rs lies on El: (u/a)^2 + (v/b)^2 = 1
    c, s = np.cos(f.yaw_rad), np.sin(f.yaw_rad)
    d = f.corners_m - f.center_m[:2]
    u, v = d @ [c, s], d @ [-s, c]
    a, b = f.ellipse_semi_axes_m
    np.testing.assert_allclose((u / a) ** 2 + (v / b) ** 2, 1.0)
    # area pi/2 times the rectangle's
    assert np.pi * a * b == pytest.approx(np.pi / 2 * l * w)


def test_corners_are_counter_clockwise_and_contain_the_points():
    pts = box_surface((0.0, 0.0), -0.3, (0.09, 0.05, 0.03), rng=3)
    f = fit_footprint(pts, trim=0.0)
    area, _, _ = polygon_moments(f.corners_m)
    x, y = f.corners_m[:, 0], f.corners_m[:, 1]
    signed = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    assert signed > 0 and area == pytest.approx(f.size_m[0] * f.size_m[1])
    c, s = np.cos(f.yaw_rad), np.sin(f.yaw_rad)
    d = pts[:, :2] - f.center_m[:2]
    assert (np.abs(d @ [c, s]) <= f.size_m[0] / 2 + 5e-4).all()  # sampling gaps only
    assert (np.abs(d @ [-s, c]) <= f.size_m[1] / 2 + 5e-4).all()


def test_yaw_is_stable_over_noisy_frames_of_one_object():
    yaws = [
        fit_footprint(box_surface((0.5, 0.5), 1.5, (0.10, 0.07, 0.06), noise=0.002, rng=k)).yaw_rad
        for k in range(20)
    ]
    # near +-pi/2 the canonical range folds, but the axis never swaps (length/width = 1.43)
    assert max(_yaw_err_deg(y, 1.5) for y in yaws) < 3.0


def test_near_square_footprint_picks_the_side_nearest_table_x():
    for k in range(10):
        pts = box_surface((0.0, 0.0), np.radians(30 + 90 * k), (0.08, 0.079, 0.05), rng=k)
        f = fit_footprint(pts)
        assert _yaw_err_deg(f.yaw_rad, np.radians(30)) < 1.5
        assert abs(f.yaw_rad) <= np.pi / 4 + 1e-9
        assert f.size_m[0] == f.size_m[1] == pytest.approx(0.08, abs=0.003)


def test_min_area_is_smaller_than_pca_for_an_l_shape():
    g = np.random.default_rng(4)
    a = np.c_[g.uniform(0, 0.20, 3000), g.uniform(0, 0.04, 3000)]
    b = np.c_[g.uniform(0, 0.04, 3000), g.uniform(0, 0.20, 3000)]
    pts = np.c_[np.vstack([a, b]), np.full(6000, 0.02)]
    pca = fit_footprint(pts, method="pca", trim=0.0)
    mar = fit_footprint(pts, method="min-area", trim=0.0)
    assert mar.size_m[0] * mar.size_m[1] <= pca.size_m[0] * pca.size_m[1] + 1e-9


def test_a_few_flying_pixels_do_not_grow_the_footprint():
    pts = box_surface((1.0, 2.0), 0.2, (0.12, 0.06, 0.09), rng=5)
    g = np.random.default_rng(6)
    fly = pts[:10] + np.c_[g.uniform(-0.1, 0.1, (10, 2)), np.zeros(10)]
    f = fit_footprint(np.vstack([pts, fly]))
    np.testing.assert_allclose(f.size_m, [0.12, 0.06, 0.09], atol=0.003)


def test_canonical_yaw_range():
    assert canonical_yaw(-np.pi / 2) == pytest.approx(np.pi / 2)
    assert canonical_yaw(np.pi) == pytest.approx(0.0)
    assert canonical_yaw(3 * np.pi / 4) == pytest.approx(-np.pi / 4)
    for y in np.linspace(-10, 10, 101):
        c = canonical_yaw(y)
        assert -np.pi / 2 < c <= np.pi / 2
        assert np.isclose(np.sin(2 * c), np.sin(2 * y)) and np.isclose(np.cos(2 * c), np.cos(2 * y))


def test_polygon_moments_of_a_rectangle():
    corners = rectangle_corners(np.array([1.0, 2.0]), 0.0, 0.4, 0.2)
    area, c, (cxx, cyy, cxy) = polygon_moments(corners)
    assert area == pytest.approx(0.08)
    np.testing.assert_allclose(c, [1.0, 2.0])
    assert cxx == pytest.approx(0.4**2 / 12) and cyy == pytest.approx(0.2**2 / 12)
    assert cxy == pytest.approx(0.0, abs=1e-12)


def test_bad_input_names_the_problem():
    with pytest.raises(ValueError, match=r"need \(N>=3, 3\) points, got shape \(2, 3\)"):
        fit_footprint(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="method must be 'pca' or 'min-area', got 'obb'"):
        fit_footprint(np.zeros((5, 3)), method="obb")


def sphere_front(center_xy, radius, *, view=(0.0, -1.0), elev_deg=45.0, n=3000, noise=0.0, rng=0):
    """Points on the half of a ball resting on the table that a camera sees from ``view``
    (horizontal direction towards the camera) at ``elev_deg`` above the horizon."""
    g = np.random.default_rng(rng)
    d = g.normal(size=(n * 3, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    e = np.radians(elev_deg)
    to_cam = np.array([view[0] * np.cos(e), view[1] * np.cos(e), np.sin(e)])
    d = d[d @ to_cam > 0.05][:n]
    p = d * radius + np.array([*center_xy, radius])
    return p + g.normal(0, noise, p.shape)


def test_a_ball_seen_from_one_side_is_centred_on_its_fitted_sphere():
    pts = sphere_front((0.4, -0.2), 0.04, noise=0.001, rng=3)
    f = fit_footprint(pts, noise_sigma_m=0.001)
    np.testing.assert_allclose(f.center_m[:2], (0.4, -0.2), atol=0.002)
    np.testing.assert_allclose(f.size_m[:2], (0.08, 0.08), atol=0.004)
    assert f.yaw_rad == 0.0
    # the visible points' own rectangle is off towards the camera (-y) by about a centimetre
    g = fit_footprint(pts, noise_sigma_m=0.001, complete_round=False)
    assert g.center_m[1] - (-0.2) < -0.005


def test_a_box_is_not_taken_for_a_sphere():
    from ecgrasp.fit.sphere import sphere_footprint

    for k, size in enumerate([(0.08, 0.08, 0.08), (0.12, 0.06, 0.09), (0.07, 0.07, 0.07)]):
        pts = box_surface((0.0, 0.5), 0.3 * k, size, noise=0.002, rng=k)
        assert sphere_footprint(pts, size[2]) is None
