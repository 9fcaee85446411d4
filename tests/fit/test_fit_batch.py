"""``fit_footprints`` (all objects of a frame at once) gives exactly ``fit_footprint``'s numbers,
and the screens in front of the exact sphere test never reject what it would accept."""

import numpy as np
import pytest
import shared_data

from ecgrasp.fit.footprint import _batch_pca_yaws, fit_footprint, fit_footprints, pca_yaw
from ecgrasp.fit.sphere import (
    _sphere_accept,
    _sphere_normal_equations,
    _sphere_screen,
    _sphere_shape_surely_rejected,
)
from ecgrasp.stages.fit import fit_objects
from ecgrasp.stats import kth_smallest

LIMITS = {"max_center_offset": 0.35, "max_height_diff": 0.25, "max_radius_m": 0.15}
SHAPE = {"max_residual": 0.07, "min_span_rad": np.radians(100.0)}


def _object(kind, g):
    """One object's points, table frame: boxes, balls, cylinders, flat and tiny ones."""
    n = int(g.integers(60, 6000))
    c = g.uniform(-0.5, 0.5, 2)
    if kind == "box":
        l, w, h = g.uniform(0.02, 0.2), g.uniform(0.02, 0.2), g.uniform(0.01, 0.15)
        u = g.uniform(-1, 1, (n, 3))
        f = g.integers(0, 3, n)
        u[np.arange(n), f] = np.sign(u[np.arange(n), f])
        p = u * [l / 2, w / 2, h / 2] + [0, 0, h / 2]
        a = g.uniform(0, np.pi)
        R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        p[:, :2] = p[:, :2] @ R.T
    elif kind == "square":  # near-square: the minimum-area rectangle decides the sides
        s, h = g.uniform(0.04, 0.1), g.uniform(0.02, 0.1)
        p = np.c_[g.uniform(-s / 2, s / 2, (n, 2)) * [1, g.uniform(0.96, 1)], np.full(n, h)]
    elif kind == "ball":
        r = g.uniform(0.02, 0.08)
        v = g.normal(size=(n, 3))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        v = v[v @ [0, -0.7, 0.7] > 0.05]
        p = v * r + [0, 0, r]
    elif kind == "cylinder":
        r, h = g.uniform(0.02, 0.06), g.uniform(0.03, 0.2)
        a = g.uniform(-np.pi, 0, n)
        p = np.c_[r * np.cos(a), r * np.sin(a), g.uniform(0, h, n)]
        top = g.uniform(0, 1, (n // 2, 2))
        p = np.vstack([p, np.c_[r * np.sqrt(top[:, 0]) * np.cos(6.3 * top[:, 1]),
                                r * np.sqrt(top[:, 0]) * np.sin(6.3 * top[:, 1]),
                                np.full(n // 2, h)]])  # fmt: skip
    elif kind == "flat":  # a sheet on the table: few points above a quarter of its height
        p = np.c_[g.uniform(-0.05, 0.05, (n, 2)), np.abs(g.normal(0, 0.001, n))]
    else:  # tiny: 3 to 80 points
        m = int(g.integers(3, 80))
        p = np.c_[g.uniform(-0.01, 0.01, (m, 2)), g.uniform(0, 0.02, m)]
    p[:, :2] += c
    return p + g.normal(0, g.choice([0.0, 0.0005, 0.002]), p.shape)


KINDS = ["box", "square", "ball", "cylinder", "flat", "tiny"]


def _frame(seed, k=10):
    g = np.random.default_rng(seed)
    return [_object(KINDS[int(g.integers(0, len(KINDS)))], g) for _ in range(k)]


def _same(a, b):
    assert a.yaw_rad == b.yaw_rad
    for f in ("center_m", "size_m", "corners_m", "ellipse_semi_axes_m"):
        x, y = getattr(a, f), getattr(b, f)
        assert x.shape == y.shape and x.dtype == y.dtype and np.array_equal(x, y), f


OPTIONS = [
    {},
    {"noise_sigma_m": 0.0015},
    {"method": "min-area"},
    {"trim": 0.0},
    {"complete_round": False, "noise_sigma_m": 0.001},
    {"foot_share": 0.3},
    {"square_tol": 0.2, "trim": 0.02},
]


@pytest.mark.parametrize("options", OPTIONS, ids=[str(o) for o in OPTIONS])
def test_fit_footprints_gives_fit_footprints_numbers(options):
    for seed in range(8):
        objs = _frame(seed)
        pts = np.vstack(objs)
        ends = np.cumsum([len(o) for o in objs])
        got = fit_footprints(pts, ends - [len(o) for o in objs], ends, **options)
        for o, f in zip(objs, got, strict=True):
            _same(f, fit_footprint(o, **options))


def test_rows_apart_and_float32_points():
    objs = _frame(11)
    pts = np.vstack(objs).astype(np.float32)
    lens = np.array([len(o) for o in objs])
    starts = np.cumsum(lens) - lens
    # every other object, and gaps between them
    sel = np.arange(0, len(objs), 2)
    got = fit_footprints(pts, starts[sel], starts[sel] + lens[sel], noise_sigma_m=0.001)
    for k, f in zip(sel, got, strict=True):
        o = pts[starts[k] : starts[k] + lens[k]]
        _same(f, fit_footprint(o, noise_sigma_m=0.001))


def test_a_huge_sparse_cloud_and_a_one_cell_object():
    g = np.random.default_rng(5)
    huge = np.c_[g.uniform(0, 8.0, (300, 2)), g.uniform(0.05, 0.06, 300)]  # grid > 4e6 cells
    cell = np.c_[0.3 + g.uniform(0, 0.001, (50, 2)), g.uniform(0.05, 0.06, 50)]  # one cell
    line = np.c_[np.linspace(0, 0.1, 90), np.zeros(90), np.full(90, 0.04)]
    objs = [huge, cell, line]
    pts = np.vstack(objs)
    ends = np.cumsum([len(o) for o in objs])
    for method in ("pca", "min-area"):
        got = fit_footprints(pts, ends - [len(o) for o in objs], ends, method=method)
        for o, f in zip(objs, got, strict=True):
            _same(f, fit_footprint(o, method=method))


def test_batch_pca_yaws_are_pca_yaws():
    g = np.random.default_rng(2)
    sets = [g.uniform(0, g.uniform(0.001, 0.3), (int(g.integers(1, 9000)), 2)) for _ in range(30)]
    sets.append(np.round(g.uniform(0, 0.1, (5000, 2)) / 0.003) * 0.003)  # on the cell edges
    x = np.concatenate([s[:, 0] for s in sets])
    y = np.concatenate([s[:, 1] for s in sets])
    nu = np.array([len(s) for s in sets])
    got = _batch_pca_yaws(x, y, np.cumsum(nu) - nu, nu)
    assert got == [pca_yaw(s) for s in sets]


@pytest.mark.parametrize("n", [1, 2, 3, 10, 1001, 20000])
def test_kth_is_the_partition_value(n):
    g = np.random.default_rng(n)
    a = np.round(g.normal(size=n), 2)  # ties
    for k in sorted({0, n // 3, n // 2, n - 2, n - 1} - {-1}):
        assert kth_smallest(a, k) == np.partition(a, k)[k]


def _shape(kind, g):
    n = int(g.integers(40, 3000))
    r = g.uniform(0.01, 0.15)
    if kind == "cap":  # a ball seen from one side, resting on the table or nearly
        v = g.normal(size=(n, 3))
        v /= np.linalg.norm(v, axis=1)[:, None]
        v = v[
            v @ [0, -np.cos(g.uniform(0, 1.4)), np.sin(g.uniform(0.2, 1.4))] > g.uniform(-0.3, 0.3)
        ]
        c = np.array([g.uniform(-0.5, 0.5), g.uniform(-0.5, 0.5), r * g.uniform(0.7, 1.3)])
        return c + r * v + g.normal(scale=g.choice([0, 1e-4, 1e-3, 4e-3]), size=v.shape)
    if kind == "arc":  # a narrow patch of a sphere: fails the span test
        a = g.uniform(-0.5, 0.5, n) * g.uniform(0.5, 1.5)
        e = g.uniform(0.3, 1.2, n)
        v = np.c_[np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)]
        return np.array([0.2, 0.1, r]) + r * v + g.normal(scale=1e-3, size=v.shape)
    if kind == "box":
        s = g.uniform(0.03, 0.15, size=3)
        u = g.uniform(-1, 1, size=(n, 3))
        f = g.integers(0, 3, n)
        u[np.arange(n), f] = np.sign(u[np.arange(n), f])
        return u * s / 2 + [0.1, -0.2, s[2] / 2] + g.normal(scale=1e-3, size=(n, 3))
    a = g.uniform(-np.pi, 0, n)  # a cylinder's visible wall and its top
    h = g.uniform(1.2, 2.5) * r
    p = np.c_[r * np.cos(a), r * np.sin(a), g.uniform(0.25 * h, h, n)]
    return p + g.normal(scale=1e-3, size=(n, 3))


@pytest.mark.parametrize("kind", ["cap", "arc", "box", "wall"])
def test_a_rejection_by_the_shape_screen_is_a_rejection_by_the_exact_test(kind):
    g = np.random.default_rng(["cap", "arc", "box", "wall"].index(kind) + 10)
    screened = accepted = 0
    for _ in range(200):
        p = _shape(kind, g)
        if len(p) < 40:
            continue
        top = float(p[:, 2].max()) * g.uniform(0.95, 1.05)
        cols = (p[:, 0].copy(), p[:, 1].copy(), p[:, 2].copy())
        G, h, b, mu = _sphere_normal_equations(cols)
        s = _sphere_screen(
            G[None], h[None], np.array([b]), np.array([len(p)]), mu[None], np.array([top]),
            **LIMITS,
        )  # fmt: skip
        exact = _sphere_accept(np.ascontiguousarray(p), top, **SHAPE, **LIMITS)
        accepted += exact is not None
        if s["rejected"][0]:
            assert exact is None
            continue
        if s["decided"][0] and _sphere_shape_surely_rejected(
            cols, s["center"][0], *(float(s[k][0]) for k in ("r0", "r_lo", "r_hi", "dc")), **SHAPE
        ):
            screened += 1
            assert exact is None
    # the screen decides many of the shapes that pass the radius and height tests
    assert screened >= {"cap": 10, "arc": 50, "box": 5, "wall": 20}[kind]
    if kind == "cap":
        assert accepted >= 50


@pytest.mark.realdata
@pytest.mark.parametrize("i", [0, 5])
def test_real_frames_fit_objects_is_fit_footprint_per_object(i):
    import json

    from ecgrasp.camera import CameraIntrinsics
    from ecgrasp.segment.segmenter import segment_frame

    cp = json.loads((shared_data.UOIS / "camera_params.json").read_text())
    K = CameraIntrinsics(640, 480, cp["fx"], cp["fy"], cp["x_offset"], cp["y_offset"])
    d = np.load(shared_data.UOIS / f"image_{i:04d}.npy", allow_pickle=True).item()
    r = segment_frame(d["depth"].astype(np.float32) / 1000.0, K, rng=0, rgb=d["rgb"])
    objects = {"id": r.ids, "label": r.object_labels, "source": r.sources, "score": r.scores}
    sigma = float(r.plane_rms_m)
    for rect in ("pca", "min-area"):
        tab = fit_objects(
            r.points_table_m, r.point_object_id, objects, T_base_from_table=None, rect=rect,
            noise_sigma_m=sigma,
        )  # fmt: skip
        pts = np.asarray(r.points_table_m, dtype=np.float64)
        assert len(tab["id"]) == len(r.ids) >= 3
        for row, k in enumerate(tab["id"]):
            f = fit_footprint(pts[r.point_object_id == k], method=rect, noise_sigma_m=sigma)
            assert np.array_equal(tab["center_table_m"][row], f.center_m)
            assert tab["yaw_rad"][row] == f.yaw_rad
            assert np.array_equal(tab["size_m"][row], f.size_m)
            assert np.array_equal(tab["corners_table_m"][row], f.corners_m)
            assert np.array_equal(tab["ellipse_semi_axes_m"][row], f.ellipse_semi_axes_m)


def test_the_hull_of_the_hull_candidates_is_cv2s_hull_of_all_points():
    import cv2

    from ecgrasp.fit.footprint import _hull_candidates

    g = np.random.default_rng(7)
    pruned = 0
    for t in range(300):
        n = int(g.integers(300, 16000))
        L, W = g.uniform(0.02, 0.3, 2)
        kind = t % 4
        if kind == 0:
            xy = g.uniform(-1, 1, (n, 2)) * [L, W]
        elif kind == 1:  # on a pixel grid: many collinear points on the hull's edges
            q = g.uniform(0.001, 0.004)
            xy = np.round(g.uniform(-1, 1, (n, 2)) * [L, W] / q) * q
        elif kind == 2:
            a, r = g.uniform(0, 2 * np.pi, n), L * np.sqrt(g.uniform(0, 1, n))
            xy = np.c_[r * np.cos(a), r * np.sin(a)]
        else:  # duplicates
            xy = np.repeat(g.uniform(-1, 1, (n // 4 + 1, 2)) * [L, W], 4, axis=0)[:n]
        pts = np.ascontiguousarray((xy - xy.mean(axis=0)) * 1000.0, dtype=np.float32)
        sub = _hull_candidates(pts)
        pruned += len(sub) < len(pts)
        a, b = cv2.convexHull(pts), cv2.convexHull(sub)
        assert a.shape == b.shape and np.array_equal(a, b)
        assert cv2.minAreaRect(a) == cv2.minAreaRect(b)
    assert pruned >= 100


def test_the_screen_centred_on_the_minima_rejects_only_what_the_exact_test_rejects():
    from ecgrasp.fit.sphere import _centred_sphere_normal_equations

    g = np.random.default_rng(21)
    sets = [_shape(["cap", "arc", "box", "wall"][t % 4], g) for t in range(240)]
    sets = [p for p in sets if len(p) >= 40]
    U = np.ascontiguousarray(np.concatenate([p.T for p in sets], axis=1))
    cnt = np.array([len(p) for p in sets])
    st = np.cumsum(cnt) - cnt
    mn = np.minimum.reduceat(U, st, axis=1)
    D = U - np.repeat(mn, cnt, axis=1)
    G, h, b = _centred_sphere_normal_equations(D, st, cnt, list(range(len(sets))))
    tops = np.array([p[:, 2].max() for p in sets]) * g.uniform(0.95, 1.05, len(sets))
    s = _sphere_screen(G, h, b, cnt.astype(float), np.ascontiguousarray(mn.T), tops, **LIMITS)
    rejected = 0
    for i, p in enumerate(sets):
        exact = _sphere_accept(np.ascontiguousarray(p), tops[i], **SHAPE, **LIMITS)
        shape = s["decided"][i] and _sphere_shape_surely_rejected(
            p.T, s["center"][i], *(float(s[k][i]) for k in ("r0", "r_lo", "r_hi", "dc")), **SHAPE
        )
        if s["rejected"][i] or shape:
            rejected += 1
            assert exact is None
    assert rejected >= 100
