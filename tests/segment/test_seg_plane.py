"""Table plane: RANSAC + least squares, the supporting plane among several."""

import numpy as np
import pytest

from ecgrasp.segment.plane import fit_table_plane, plane_distance, refine_plane


def _plane_points(normal, d, n, *, half=0.5, noise=0.0, center=None, rng=0):
    g = np.random.default_rng(rng)
    normal = np.asarray(normal, float)
    normal /= np.linalg.norm(normal)
    a = np.cross(normal, [1.0, 0, 0] if abs(normal[0]) < 0.9 else [0, 1.0, 0])
    a /= np.linalg.norm(a)
    b = np.cross(normal, a)
    c = -d * normal if center is None else np.asarray(center, float)
    st = g.uniform(-half, half, size=(n, 2))
    pts = c + st[:, :1] * a + st[:, 1:] * b + g.normal(0, noise, size=(n, 1)) * normal
    return pts.astype(np.float32)


def _angle_deg(n1, n2):
    return np.degrees(np.arccos(min(1.0, abs(float(np.dot(n1, n2))))))


@pytest.mark.parametrize("d", [0.8, 2.5])
def test_recovers_a_noisy_tilted_plane_with_outliers(d):
    n_true = np.array([0.1, -0.6, -0.8])
    n_true /= np.linalg.norm(n_true)
    pts = _plane_points(n_true, d, 20000, noise=0.002, rng=1)
    g = np.random.default_rng(2)
    outliers = g.uniform(-1, 1, size=(5000, 3)).astype(np.float32) + np.float32(d)
    fit = fit_table_plane(np.vstack([pts, outliers]), rng=0)
    assert fit.status == "ok"
    # the normal points towards the camera (origin): d > 0 and n = -n_true's orientation
    assert fit.plane[3] > 0
    assert _angle_deg(fit.plane[:3], n_true) < 0.3
    assert abs(fit.plane[3] - d) < 0.002
    assert fit.rms_m == pytest.approx(0.002, rel=0.25)
    assert fit.inlier_count >= 19000


def test_same_seed_same_plane_and_different_seed_close():
    pts = _plane_points([0, -0.5, -0.86], 1.0, 5000, noise=0.003, rng=3)
    a = fit_table_plane(pts, rng=7)
    b = fit_table_plane(pts, rng=7)
    c = fit_table_plane(pts, rng=8)
    assert np.array_equal(a.plane, b.plane)
    assert _angle_deg(a.plane[:3], c.plane[:3]) < 0.2


def test_table_wins_over_a_smaller_parallel_box_top_and_a_lower_floor():
    n = [0, -0.6, -0.8]
    table = _plane_points(n, 1.0, 20000, half=0.5, rng=1)
    box_top = _plane_points(n, 0.9, 3000, half=0.1, rng=2)  # 10 cm above the table
    floor = _plane_points(n, 1.8, 30000, half=1.5, rng=3)  # floor 80 cm below, bigger
    fit = fit_table_plane(np.vstack([table, box_top, floor]), rng=0)
    assert fit.status == "ok"
    assert abs(fit.plane[3] - 1.0) < 0.003


def test_with_extrinsics_a_larger_wall_is_not_the_table():
    table = _plane_points([0, -0.6, -0.8], 1.0, 10000, rng=1)
    wall = _plane_points([0, 0.8, -0.6], 1.6, 30000, half=1.0, rng=2)  # ⟂ the table
    pts = np.vstack([table, wall])
    up = np.array([0, -0.6, -0.8])  # base +Z seen from the camera
    fit = fit_table_plane(pts, up_base_cam=up, rng=0)
    assert fit.status == "ok"
    assert _angle_deg(fit.plane[:3], up) < 0.5


def test_too_few_points_is_a_failed_value():
    fit = fit_table_plane(np.zeros((10, 3), np.float32), rng=0)
    assert fit.status == "failed"
    assert "only 10 valid depth points" in fit.reason
    assert np.isnan(fit.plane).all()


def test_no_dominant_plane_is_a_failed_value():
    g = np.random.default_rng(0)
    pts = g.uniform(-1, 1, size=(5000, 3)).astype(np.float32) + np.float32([0, 0, 2])
    fit = fit_table_plane(pts, rng=0)
    assert fit.status == "failed"
    assert fit.reason == "no plane holds enough depth points"


def test_wrong_shape_names_the_argument():
    with pytest.raises(ValueError, match=r"points_cam must have shape \(N, 3\), got \(10, 2\)"):
        fit_table_plane(np.zeros((10, 2)), rng=0)


def test_refine_plane_and_distance_agree():
    pts = _plane_points([0.2, 0.3, -0.93], 1.5, 1000, rng=4)
    plane = refine_plane(pts)
    assert plane[3] > 0
    assert np.abs(plane_distance(pts, plane)).max() < 1e-4


@pytest.mark.parametrize("seed", [1219, 1251])
def test_a_plane_tilted_through_the_table_is_not_taken_for_a_table_above_it(seed):
    # rendered D435 scenes: a plane 6-7 degrees off the table, through a band of it and some
    # objects' tops, held a contiguous patch of a quarter of the table's support when the band
    # counted, and was taken for a table above the floor: no object stood on it
    from ecgrasp.segment.segmenter import segment_frame
    from ecgrasp.simulate import random_layout
    from ecgrasp.simulate.render import render_frame, stream_intrinsics

    K = stream_intrinsics("d435")
    scene = random_layout(
        8, rng=seed, gap_range_m=(0.01, 0.03), camera_intrinsics=K, camera_standoff="near"
    )
    frame = render_frame(scene, rng=seed, resolution="d435")
    res = segment_frame(
        frame.depth_m,
        frame.intrinsics,
        T_base_from_camera=frame.T_base_from_camera,
        rng=seed,
        rgb=frame.color_rgb,
    )
    T_ct = np.linalg.inv(frame.T_base_from_camera) @ scene.T_base_from_table
    normal, origin = T_ct[:3, 2], T_ct[:3, 3]
    true = np.r_[normal, -normal @ origin]
    true = true if true[3] > 0 else -true
    assert np.degrees(np.arccos(min(1.0, abs(res.plane_camera[:3] @ true[:3])))) < 0.5
    assert abs(res.plane_camera[3] - true[3]) < 0.005
    assert len(res.ids) == 8
