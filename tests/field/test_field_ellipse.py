"""The Ellipse record: ρ, support function, bounding box, circumscribed ellipse of a rectangle."""

import numpy as np
import pytest

from ecgrasp.field.ellipse import Ellipse


def _random_ellipses(n, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        a = rng.uniform(0.02, 0.3)
        b = rng.uniform(0.2, 1.0) * a
        # far from the origin too
        yield Ellipse(tuple(rng.uniform(-5, 5, 2)), (a, b), rng.uniform(-np.pi, np.pi))


def test_rho_is_one_on_the_boundary_and_scales_with_the_level():
    for e in _random_ellipses(50):
        for s in (0.3, 1.0, 2.5):
            np.testing.assert_allclose(e.rho(e.boundary(37, scale=s)), s, rtol=1e-12)
        assert e.rho(e.center) == 0.0


def test_rho_at_the_axis_ends():
    e = Ellipse((1.0, 2.0), (0.2, 0.1), np.pi / 6)
    major = np.array([np.cos(np.pi / 6), np.sin(np.pi / 6)])
    minor = np.array([-np.sin(np.pi / 6), np.cos(np.pi / 6)])
    assert e.rho(e.center + 0.2 * major) == pytest.approx(1.0)
    assert e.rho(e.center + 0.1 * minor) == pytest.approx(1.0)
    # the same physical distance is twice as far in ρ along the minor axis (a/b = 2)
    assert e.rho(e.center + 0.3 * minor) == pytest.approx(2 * e.rho(e.center + 0.3 * major))


def test_support_function_matches_boundary_maximum():
    dirs = np.stack([np.cos(np.linspace(0, 6, 11)), np.sin(np.linspace(0, 6, 11))], -1)
    for e in _random_ellipses(20, seed=1):
        pts = e.boundary(20000) - e.center
        brute = (pts @ dirs.T).max(axis=0)
        np.testing.assert_allclose(e.support(dirs), brute, rtol=1e-6)


def test_half_extents_are_the_bounding_box():
    for e in _random_ellipses(20, seed=2):
        pts = e.boundary(20000)
        ex, ey = e.half_extents()
        assert ex == pytest.approx(np.ptp(pts[:, 0]) / 2, rel=1e-6)
        assert ey == pytest.approx(np.ptp(pts[:, 1]) / 2, rel=1e-6)


def test_circumscribed_ellipse_of_a_rectangle_passes_through_its_corners():
    e = Ellipse.from_rectangle((0.5, -0.2), (0.03, 0.08), 0.4)  # w > l: axes swap, yaw turns
    assert e.semi_axes_m == pytest.approx((np.sqrt(2) * 0.08, np.sqrt(2) * 0.03))
    c, s = np.cos(0.4), np.sin(0.4)
    for su, sv in ((1, 1), (-1, 1), (-1, -1), (1, -1)):
        u, v = su * 0.03, sv * 0.08
        corner = np.array([0.5 + c * u - s * v, -0.2 + s * u + c * v])
        assert e.rho(corner) == pytest.approx(1.0)
    # area π/2 times the rectangle's
    assert np.pi * e.a * e.b == pytest.approx(np.pi / 2 * (0.06 * 0.16))


@pytest.mark.parametrize("axes", [(0.0, 0.1), (0.1, -0.1), (np.nan, 0.1)])
def test_invalid_semi_axes_are_refused(axes):
    with pytest.raises(ValueError, match="semi-axes must be finite and > 0"):
        Ellipse((0.0, 0.0), axes, 0.0)


def test_non_finite_centre_is_refused():
    with pytest.raises(ValueError, match="centre/yaw must be finite"):
        Ellipse((np.inf, 0.0), (0.1, 0.05), 0.0)
