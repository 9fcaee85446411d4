"""Back-projection, intrinsics scaling, the seen area against the pinhole forward model, and depth
images in whole millimetres."""

import numpy as np
import pytest

from ecgrasp.camera import CameraIntrinsics, back_project, seen_area_m2


def test_back_projection_inverts_projection():
    K = CameraIntrinsics(width=64, height=48, fx=50.0, fy=52.0, cx=31.2, cy=24.7)
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.5, 2.0, size=(48, 64)).astype(np.float32)
    depth[3, 5] = 0.0
    depth[7, 9] = np.nan
    pts = back_project(depth, K)
    assert pts.shape == (48, 64, 3)
    assert pts.dtype == np.float32
    assert np.isnan(pts[3, 5]).all() and np.isnan(pts[7, 9]).all()
    ok = np.isfinite(pts[..., 2])
    u = pts[..., 0] / pts[..., 2] * K.fx + K.cx
    v = pts[..., 1] / pts[..., 2] * K.fy + K.cy
    uu, vv = np.meshgrid(np.arange(64), np.arange(48))
    np.testing.assert_allclose(u[ok], uu[ok], atol=1e-3)
    np.testing.assert_allclose(v[ok], vv[ok], atol=1e-3)


def test_back_projection_rejects_mismatched_size():
    K = CameraIntrinsics(width=64, height=48, fx=50.0, fy=50.0, cx=32, cy=24)
    with pytest.raises(ValueError, match="depth image is 10x20 but the intrinsics are for 64x48"):
        back_project(np.ones((20, 10)), K)


def test_scaled_intrinsics_keep_pixel_centres():
    K = CameraIntrinsics(width=1920, height=1080, fx=1081.4, fy=1081.4, cx=959.5, cy=539.5)
    q = K.scaled(960, 540)
    assert q.fx == pytest.approx(540.7)
    assert q.cx == pytest.approx(479.5) and q.cy == pytest.approx(269.5)
    assert CameraIntrinsics.from_dict(q.to_dict()) == q


def test_seen_area_is_the_pixels_footprint_at_its_depth():
    # a pixel at 1 m with fx = fy = 500 sees 2 mm x 2 mm; at 2 m four times that
    assert seen_area_m2(1.0, 500.0, 500.0) == pytest.approx(4e-6)
    z = np.array([1.0, 2.0], np.float32)
    area = seen_area_m2(z, 500.0, 500.0)
    assert area.dtype == np.float32
    assert area == pytest.approx([4e-6, 16e-6])
    # a wall 0.5 m x 0.4 m facing the camera at 1.5 m: its pixels' areas sum to its area
    fx, fy = 600.0, 580.0
    n_px = (0.5 * fx / 1.5) * (0.4 * fy / 1.5)
    assert n_px * seen_area_m2(1.5, fx, fy) == pytest.approx(0.2)


def test_depth_in_millimetres_rounds_and_marks_no_reading_as_zero():
    from ecgrasp.camera import depth_mm_of

    d = np.array([[np.nan, 0.0, -0.5, 0.0004, 0.0006, 1.2344, 1.2346, 65.535, 65.6, np.inf]])
    mm = depth_mm_of(d.astype(np.float32))
    assert mm.dtype == np.uint16 and mm.shape == d.shape
    assert mm.tolist() == [[0, 0, 0, 0, 1, 1234, 1235, 65535, 0, 0]]
    # a real frame's readings to within half a millimetre
    z = np.random.default_rng(0).uniform(0.3, 4.0, size=(48, 64)).astype(np.float32)
    assert np.abs(depth_mm_of(z) / 1000.0 - z).max() <= 0.0005 + 1e-7
