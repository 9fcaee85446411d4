"""The shared placement checker: ellipse separation, masks, the three constraints."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from ecgrasp.field.ellipse import Ellipse
from ecgrasp.place.constraints import (
    PlacementConstraints,
    check_placement,
    feasible_mask,
    feasible_points,
    inside_workspace,
    separation_m,
)


def _rand_ellipse(rng, spread=0.4):
    a = rng.uniform(0.02, 0.15)
    return Ellipse(
        tuple(rng.uniform(-spread, spread, 2)), (a, a * rng.uniform(0.2, 1)), rng.uniform(-3, 3)
    )


def _overlap(e1, e2):
    """Brute force: does any point of e1's filled disc lie inside e2?"""
    pts = np.concatenate([e1.boundary(720, scale=s) for s in (1.0, 0.6, 0.2)])
    return bool(np.any(e2.rho(pts) <= 1.0)) or bool(np.any(e1.rho(e2.boundary(720)) <= 1.0))


def test_separation_matches_brute_force_distance_for_disjoint_ellipses():
    rng = np.random.default_rng(0)
    n = 0
    while n < 40:
        e1, e2 = _rand_ellipse(rng), _rand_ellipse(rng)
        if _overlap(e1, e2):
            continue
        brute = cKDTree(e2.boundary(6000)).query(e1.boundary(6000))[0].min()
        sep = separation_m(e1, e2)
        # a lower bound, and within the boundary sampling error (< 0.2 mm at 6000 points)
        assert sep <= brute + 1e-9
        assert sep == pytest.approx(brute, abs=2e-4)
        n += 1


def test_separation_sign_agrees_with_overlap():
    rng = np.random.default_rng(1)
    for _ in range(300):
        e1, e2 = _rand_ellipse(rng, 0.15), _rand_ellipse(rng, 0.15)
        sep = separation_m(e1, e2)
        if abs(sep) < 1e-4:
            continue
        assert (sep <= 0) == _overlap(e1, e2)


def test_separation_of_circles_is_exact():
    e1 = Ellipse((0.0, 0.0), (0.05, 0.05), 0.0)
    e2 = Ellipse((0.3, 0.4), (0.1, 0.1), 1.0)
    assert separation_m(e1, e2) == pytest.approx(0.5 - 0.15, abs=1e-9)


def test_inside_workspace_is_exact_at_the_border():
    e = Ellipse((0.0, 0.0), (0.1, 0.05), 0.0)
    assert inside_workspace(e.moved((0.4, 0.0)), (-0.5, -0.5, 0.5, 0.5))
    assert not inside_workspace(e.moved((0.41, 0.0)), (-0.5, -0.5, 0.5, 0.5))
    # turned by 90°, the half-extent along x is b
    assert inside_workspace(e.moved((0.45, 0.0), np.pi / 2), (-0.5, -0.5, 0.5, 0.5))


C = PlacementConstraints((-0.5, -0.5, 0.5, 0.5), (0.0, 0.0), 0.15, 0.01)


def test_check_placement_names_each_violated_constraint():
    others = [Ellipse((0.0, 0.0), (0.05, 0.05), 0.0), Ellipse((0.3, 0.0), (0.1, 0.04), 0.0)]
    moved = Ellipse((0.0, 0.3), (0.06, 0.03), 0.0)
    ok = check_placement(moved, others, C)
    assert ok.ok and ok.reason is None and ok.clearance_m > 0.01
    near = check_placement(moved.moved((0.3, 0.06)), others, C)
    assert not near.ok and "less than the clearance" in near.reason
    out = check_placement(moved.moved((0.46, 0.3)), others, C)
    assert not out.ok and out.reason == "footprint is not inside the workspace"
    close = check_placement(moved.moved((0.0, -0.14)), others[1:], C)
    assert not close.ok and "less than Dt" in close.reason


def test_mask_is_conservative_and_agrees_with_the_checker():
    rng = np.random.default_rng(2)
    others = [_rand_ellipse(rng) for _ in range(6)]
    xs = np.linspace(-0.5, 0.5, 81)
    ys = np.linspace(-0.5, 0.5, 77)
    mask = feasible_mask(
        xs, ys, semi_axes_m=(0.07, 0.03), yaw_rad=0.4, others=others, constraints=C
    )
    assert 0.05 < mask.mean() < 0.95
    X, Y = np.meshgrid(xs, ys)
    P = np.stack([X, Y], -1).reshape(-1, 2)
    ok, clearance = feasible_points(
        P, semi_axes_m=(0.07, 0.03), yaw_rad=0.4, others=others, constraints=C
    )
    np.testing.assert_array_equal(ok.reshape(mask.shape), mask)
    moved = Ellipse((0, 0), (0.07, 0.03), 0.4)
    for k in rng.choice(len(P), 300, replace=False):
        chk = check_placement(moved.moved(tuple(P[k])), others, C)
        if mask.ravel()[k]:
            assert chk.ok  # never accepts what the checker refuses
        else:
            # refused cells are really invalid or within 0.1 mm of valid
            assert not chk.ok or chk.clearance_m < C.clearance_m + 1e-4
        assert clearance[k] <= chk.clearance_m + 1e-12


def test_small_and_large_grids_give_the_same_mask():
    rng = np.random.default_rng(3)
    others = [_rand_ellipse(rng) for _ in range(5)]
    xs = np.linspace(-0.2, 0.2, 60)  # 60x60 ≤ 4096: vectorised path
    ys = np.linspace(-0.25, 0.15, 60)
    small = feasible_mask(
        xs, ys, semi_axes_m=(0.05, 0.05), yaw_rad=0.0, others=others, constraints=C
    )
    xb = np.linspace(-0.2, 0.2, 60)
    yb = np.linspace(-0.25, 0.15, 60)
    xb2 = np.concatenate([xb, xb[-1] + 0.01 * np.arange(1, 41)])  # > 4096 cells: per-row path
    big = feasible_mask(
        xb2, yb, semi_axes_m=(0.05, 0.05), yaw_rad=0.0, others=others, constraints=C
    )
    np.testing.assert_array_equal(big[:, :60], small)


def test_mask_needs_shape_or_prepared_obstacles():
    with pytest.raises(ValueError, match="feasible_mask needs"):
        feasible_mask(np.zeros(3), np.zeros(3))
