"""The design principles of the fields (BRIEF.md stage 4), as properties on random ellipses."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ecgrasp.field.ellipse import Ellipse
from ecgrasp.field.potential import (
    FieldParams,
    Grid,
    ObjectField,
    attractive_coefficient,
    build_fields,
    field_at,
    field_on_grid,
    repulsive_coefficient,
    resultant_at,
    resultant_on_grid,
)

ellipses = st.builds(
    lambda x, y, a, ratio, yaw: Ellipse((x, y), (a, a * ratio), yaw),
    st.floats(-3, 3),
    st.floats(-3, 3),
    st.floats(0.02, 0.3),
    st.floats(0.15, 1.0),
    st.floats(-np.pi, np.pi),
)


def _fields(e: Ellipse):
    return [
        ObjectField(1, "attractive", e, attractive_coefficient(e, 0.1, FieldParams())),
        ObjectField(2, "repulsive", e, repulsive_coefficient(0.12, FieldParams()), 1.0),
    ]


def _dir(t):
    return np.array([np.cos(t), np.sin(t)])


@settings(max_examples=60, deadline=None)
@given(ellipses, st.floats(0, 2 * np.pi))
def test_continuous_across_the_boundary(e, t):
    d = _dir(t)
    edge = e.center + d / e.rho(e.center + d)  # the boundary point in direction t
    assert e.rho(edge) == pytest.approx(1.0)
    for f in _fields(e):
        v_in = field_at(f, e.center + (1 - 1e-7) * (edge - e.center))
        v_out = field_at(f, e.center + (1 + 1e-7) * (edge - e.center))
        assert abs(v_in - v_out) < 1e-5 * (1 + abs(v_in))


@settings(max_examples=60, deadline=None)
@given(ellipses, st.floats(0.05, 0.95))
def test_constant_inside_the_ellipse(e, s):
    rng = np.random.default_rng(0)
    inside = e.boundary(200, scale=1.0)
    inside = e.center + rng.uniform(0, 1, (200, 1)) * (inside - e.center)
    for f in _fields(e):
        v = field_at(f, inside)
        np.testing.assert_allclose(v, v[0], rtol=0, atol=1e-12)
    assert np.all(field_at(_fields(e)[0], inside) == 0.0)
    np.testing.assert_allclose(field_at(_fields(e)[1], inside), 1.2)  # k_rep·h/h_ref


@settings(max_examples=60, deadline=None)
@given(ellipses, st.floats(1.01, 6.0))
def test_same_eccentricity_equivalence(e, s):
    """Equal values all around a level ellipse (same centre and eccentricity as El)."""
    ring = e.boundary(97, scale=s)
    for f in _fields(e):
        v = field_at(f, ring)
        np.testing.assert_allclose(v, v[0], rtol=1e-9)


@settings(max_examples=60, deadline=None)
@given(ellipses, st.floats(0, 2 * np.pi))
def test_monotone_along_rays(e, t):
    """Attractive strictly increasing, repulsive strictly decreasing, outside El along any ray."""
    d = _dir(t)
    # distances from the centre beyond the boundary along d
    r_edge = 1.0 / e.rho(e.center + d)
    r = r_edge * np.linspace(1.0, 8.0, 200)
    pts = e.center + r[:, None] * d
    att, rep = (field_at(f, pts) for f in _fields(e))
    assert np.all(np.diff(att) > 0)
    assert np.all(np.diff(rep) < 0)
    assert att[0] == pytest.approx(0.0, abs=1e-9)


@settings(max_examples=60, deadline=None)
@given(ellipses, st.floats(0.05, 1.0))
def test_axis_asymmetry(e, dist):
    """At the same physical distance the fields change more along the minor axis than along
    the major one (ρ grows a/b times faster there), unless the ellipse is a circle."""
    if e.b > 0.95 * e.a:
        return
    major = _dir(e.yaw_rad)
    minor = _dir(e.yaw_rad + np.pi / 2)
    x = e.a + dist  # outside El along both axes
    att, rep = _fields(e)
    assert field_at(att, e.center + x * minor) > field_at(att, e.center + x * major)
    assert field_at(rep, e.center + x * minor) < field_at(rep, e.center + x * major)
    # ρ-rates: d ρ / d s along each axis are 1/b and 1/a
    h = 1e-6
    r_minor = (e.rho(e.center + (x + h) * minor) - e.rho(e.center + x * minor)) / h
    r_major = (e.rho(e.center + (x + h) * major) - e.rho(e.center + x * major)) / h
    assert r_minor / r_major == pytest.approx(e.a / e.b, rel=1e-4)


def test_taller_objects_repel_more_everywhere():
    e = Ellipse((0.0, 0.0), (0.1, 0.04), 0.3)
    pts = np.random.default_rng(3).uniform(-0.5, 0.5, (500, 2))
    low = ObjectField(1, "repulsive", e, repulsive_coefficient(0.05, FieldParams()), 1.0)
    high = ObjectField(1, "repulsive", e, repulsive_coefficient(0.20, FieldParams()), 1.0)
    assert np.all(field_at(high, pts) > field_at(low, pts))
    np.testing.assert_allclose(field_at(high, pts) / field_at(low, pts), 4.0)


def test_attraction_scales_with_mu_and_inverse_square_of_d_cg():
    e = Ellipse((0.0, 0.0), (0.1, 0.04), 0.3)
    p = FieldParams(mu=2.0)
    assert attractive_coefficient(e, 0.1, p) == pytest.approx(2.0 * (0.1 / 0.1) ** 2)
    assert attractive_coefficient(e, 0.05, p) == pytest.approx(
        4 * attractive_coefficient(e, 0.1, p)
    )
    # d_cg floored so touching objects do not make it infinite
    assert attractive_coefficient(e, 0.0, p) == attractive_coefficient(e, p.d_cg_min_m, p)


def test_far_field_of_the_attraction_is_quadratic_in_displacement_over_d_cg():
    e = Ellipse((0.0, 0.0), (0.1, 0.04), 0.0)
    f = ObjectField(1, "attractive", e, attractive_coefficient(e, 0.1, FieldParams(mu=1.0)))
    # along the major axis, x ≫ a: F ≈ μ (x/d_cg)²; along the minor one (a/b)² times more
    assert field_at(f, np.array([10.0, 0.0])) == pytest.approx((10.0 / 0.1) ** 2, rel=1e-3)
    assert field_at(f, np.array([0.0, 10.0])) == pytest.approx(
        (10.0 * 0.1 / (0.04 * 0.1)) ** 2, rel=1e-3
    )


def test_grid_evaluation_equals_the_closed_form_at_the_cell_centres():
    rng = np.random.default_rng(4)
    es = [
        Ellipse(tuple(rng.uniform(-0.4, 0.4, 2)), (0.08, 0.03), rng.uniform(0, 3)) for _ in range(5)
    ]
    fields = build_fields(1, es[0], 0.12, [2, 3, 4, 5], es[1:], [0.05, 0.1, 0.2, 0.15])
    grid = Grid.over((-0.5, -0.5, 0.5, 0.4), 0.01)
    X, Y = np.meshgrid(grid.xs, grid.ys)
    exact = resultant_at(fields, np.stack([X, Y], -1))
    np.testing.assert_allclose(resultant_on_grid(fields, grid), exact, rtol=2e-5, atol=1e-6)
    one = field_on_grid(fields[2], grid, dtype=np.float64)
    np.testing.assert_allclose(one, field_at(fields[2], np.stack([X, Y], -1)), rtol=1e-12)


def test_grid_covers_the_workspace_with_centred_cells():
    g = Grid.over((-0.45, -0.7, 0.15, -0.3), 0.005)
    assert (g.nx, g.ny) == (120, 80)
    assert g.xs[0] == pytest.approx(-0.4475) and g.xs[-1] == pytest.approx(0.1475)
    assert g.to_dict()["resolution_m"] == 0.005


def test_bad_grid_and_params_are_refused():
    with pytest.raises(ValueError, match="workspace must have xmax > xmin"):
        Grid.over((0.0, 0.0, -1.0, 1.0), 0.01)
    with pytest.raises(ValueError, match="resolution must be > 0"):
        Grid.over((0.0, 0.0, 1.0, 1.0), 0.0)
    with pytest.raises(ValueError, match="field parameter mu must be finite and > 0"):
        FieldParams(mu=-1.0)
