"""The cheap screen in front of the sphere fit never rejects what the exact fit would accept.

``_sphere_surely_rejected`` answers from the normal equations with an error margin; whenever
it answers True, the exact least-squares fit (``_sphere_fit``) must fail the same tests.
"""

import numpy as np
import pytest

from ecgrasp.fit.sphere import _sphere_fit, _sphere_surely_rejected, sphere_footprint

LIMITS = {"max_center_offset": 0.35, "max_height_diff": 0.25, "max_radius_m": 0.15}


def _exact_fails(p, top):
    c3, rs = _sphere_fit(p)
    return not (
        0 < rs <= LIMITS["max_radius_m"]
        and abs(c3[2] - rs) <= LIMITS["max_center_offset"] * rs
        and abs(2 * rs - top) <= LIMITS["max_height_diff"] * top
    )


def _shape(kind, rng):
    n = int(rng.integers(40, 2000))
    r = rng.uniform(0.01, 0.25)
    if kind == "cap":  # a sphere seen from above, resting on the table or not
        v = rng.normal(size=(n, 3))
        v /= np.linalg.norm(v, axis=1)[:, None]
        v = v[v[:, 2] > rng.uniform(-1, 0.5)]
        c = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), r * rng.uniform(0.5, 1.5)])
        return c + r * v + rng.normal(scale=rng.choice([0, 1e-4, 1e-3, 5e-3]), size=v.shape)
    if kind == "box":  # points on a box's faces
        s = rng.uniform(0.02, 0.2, size=3)
        u = rng.uniform(-1, 1, size=(n, 3))
        f = rng.integers(0, 3, n)
        u[np.arange(n), f] = np.sign(u[np.arange(n), f])
        p = u * s / 2 + [rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), s[2] / 2]
        return p + rng.normal(scale=1e-3, size=p.shape)
    if kind == "plane":  # a flat top: the sphere fit is ill-conditioned
        z = rng.normal(0.05, rng.choice([0, 1e-6, 1e-3]), n)
        return np.c_[rng.uniform(0, 0.1, n), rng.uniform(0, 0.1, n), z]
    a = rng.uniform(0, np.pi, n)  # the visible half of a cylinder's wall
    p = np.c_[r * np.cos(a), r * np.sin(a), rng.uniform(0, 0.2, n)]
    return p + rng.normal(scale=1e-3, size=(n, 3))


@pytest.mark.parametrize("kind", ["cap", "box", "plane", "wall"])
def test_a_rejection_by_the_screen_is_a_rejection_by_the_exact_fit(kind):
    rng = np.random.default_rng(["cap", "box", "plane", "wall"].index(kind))
    screened = 0
    for _ in range(300):
        p = _shape(kind, rng)
        if len(p) < 10:
            continue
        top = float(p[:, 2].max()) * rng.uniform(0.8, 1.2)
        if top <= 0:
            continue
        cols = (p[:, 0].copy(), p[:, 1].copy(), p[:, 2].copy())
        if _sphere_surely_rejected(cols, top, **LIMITS):
            screened += 1
            assert _exact_fails(p, top)
    # the screen does its job on the shapes it can decide (not on flat, ill-conditioned tops)
    assert screened >= (30 if kind == "plane" else 100)


def test_a_ball_on_the_table_passes_the_screen_and_is_fitted():
    rng = np.random.default_rng(3)
    v = rng.normal(size=(3000, 3))
    v /= np.linalg.norm(v, axis=1)[:, None]
    v = v[v[:, 2] > -0.2]
    p = np.array([0.1, -0.05, 0.04]) + 0.04 * v
    cols = (p[:, 0].copy(), p[:, 1].copy(), p[:, 2].copy())
    assert not _sphere_surely_rejected(cols, 0.08, **LIMITS)
    c_xy, r = sphere_footprint(p, 0.08)
    assert np.allclose(c_xy, [0.1, -0.05], atol=1e-6) and r == pytest.approx(0.04, abs=1e-6)
