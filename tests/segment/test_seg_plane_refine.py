"""The table plane's final fit (segment/plane_refine.py): Tukey's M-estimate of the table's
largest patch reaches one plane from every start, so the plane does not change with the seed."""

import numpy as np
import pytest
import shared_data

from ecgrasp.camera import CameraIntrinsics
from ecgrasp.content_seed import frame_rng
from ecgrasp.segment.plane_refine import patch_cell_px, patch_grid, table_plane_fit, tukey_plane
from ecgrasp.segment.table_stage import fit_frame_plane

K = CameraIntrinsics(width=160, height=120, fx=150.0, fy=150.0, cx=79.5, cy=59.5)


def _plane_cloud(rng, *, n=4000, warp_m=0.0):
    """Points of the plane z = 0.8 (normal (0, 0, -1) towards the camera, d = 0.8) with
    2 mm noise, a bow of ``warp_m`` across it, and 20 % of them a box 5 cm above it."""
    xy = rng.uniform(-0.4, 0.4, size=(n, 2))
    z = 0.8 + rng.normal(0, 0.002, n) + warp_m * (xy[:, 0] / 0.4) ** 2
    box = rng.random(n) < 0.2
    z[box] -= 0.05
    return np.column_stack([xy, z])


def test_tukey_recovers_the_plane_and_ignores_what_stands_on_it():
    rng = np.random.default_rng(0)
    pts = _plane_cloud(rng)
    start = np.array([0.02, -0.01, -1.0, 0.81])
    start[:3] /= np.linalg.norm(start[:3])
    plane = tukey_plane(pts, start, scale_m=0.01)
    assert np.linalg.norm(plane[:3]) == pytest.approx(1.0)
    assert plane[3] > 0  # towards the camera
    assert abs(plane[2]) == pytest.approx(1.0, abs=1e-4)
    assert plane[3] == pytest.approx(0.8, abs=5e-4)  # the box (20 % of the points) pulls nothing


def test_tukey_reaches_one_plane_from_different_starts_on_a_warped_table():
    rng = np.random.default_rng(1)
    pts = _plane_cloud(rng, warp_m=0.004)
    fits = []
    # (RANSAC's planes on such a table: tilted by up to ~0.5 degrees, a few mm apart)
    for tilt, d in ((-0.008, 0.797), (0.0, 0.8), (0.008, 0.803)):
        start = np.array([tilt, 0.005, -1.0, d])
        start[:3] /= np.linalg.norm(start[:3])
        fits.append(tukey_plane(pts, start, scale_m=0.01))
    assert np.abs(np.array(fits) - fits[0]).max() < 1e-8


def test_tukey_keeps_the_start_without_three_points_near_it():
    pts = np.array([[0.0, 0.0, 2.0], [0.1, 0.0, 2.0], [0.0, 0.1, 2.0]])
    start = np.array([0.0, 0.0, -1.0, 0.8])
    assert np.array_equal(tukey_plane(pts, start, scale_m=0.01), start)


def test_the_patch_grid_grows_with_sparser_points():
    assert patch_cell_px((480, 640), 60000) == 4
    assert patch_cell_px((1227, 1636), 60000) == 9  # two points a cell, were every pixel read
    assert patch_cell_px((480, 640), 600) > 30


def test_the_fit_keeps_to_the_largest_patch():
    """Two coplanar-ish surfaces in the image: the table (rows 50-119) and, above a gap, a
    second table 8 mm higher (rows 0-29); the fit is the first's alone."""
    rng = np.random.default_rng(2)
    v, u = np.mgrid[0:120, 0:160]
    keep = (v >= 50) | (v < 30)
    u, v = u[keep], v[keep]
    z = np.where(v >= 50, 0.8, 0.792) + rng.normal(0, 0.001, len(u))
    pts = np.column_stack([(u - K.cx) / K.fx * z, (v - K.cy) / K.fy * z, z])
    pix = (v * K.width + u).astype(np.int64)
    start = np.array([0.0, 0.0, -1.0, 0.797])
    grid = patch_grid(pix, (120, 160))
    plane = table_plane_fit(pts, start, threshold_m=0.01, max_points=5000, grid=grid)
    assert plane[3] == pytest.approx(0.8, abs=3e-4)  # not pulled towards the second table
    alone = tukey_plane(pts[::2], start, scale_m=0.01)  # (all points: a compromise)
    assert abs(alone[3] - 0.8) > 1e-3


@pytest.mark.realdata
@pytest.mark.parametrize("i", [6, 8])
def test_the_uois_planes_are_the_same_for_every_seed(i):
    d, K_u, _ = shared_data.uois_frame(i)
    planes = np.array([fit_frame_plane(d, K_u, rng=frame_rng(s, d)).plane for s in range(16)])
    # (frame 8 before this fit: the distance spread over 9.5 mm)
    assert np.abs(planes - planes[0]).max() < 1e-7


def test_points_without_a_reading_are_ignored():
    rng = np.random.default_rng(3)
    pts = _plane_cloud(rng)
    start = np.array([0.0, 0.0, -1.0, 0.801])
    with_nan = np.vstack([pts, [[np.nan, 0.0, 0.8], [0.0, np.inf, 0.8]]])
    assert np.array_equal(
        tukey_plane(with_nan, start, scale_m=0.01), tukey_plane(pts, start, scale_m=0.01)
    )


def test_a_narrow_strip_keeps_ransacs_plane():
    """Points along a line (a strip a few noise widths wide): the loss is flat for turns about
    it, and a fit free to swing could end far from any table; RANSAC's plane is kept."""
    rng = np.random.default_rng(4)
    t = rng.uniform(-0.4, 0.4, 3000)
    pts = np.column_stack([t, rng.normal(0, 0.0005, 3000), 0.8 + rng.normal(0, 0.002, 3000)])
    start = np.array([0.0, 0.0, -1.0, 0.8])
    plane = table_plane_fit(pts, start, threshold_m=0.01, max_points=5000)
    assert abs(float(plane[:3] @ start[:3])) >= np.cos(np.radians(5.0))
    assert plane[3] == pytest.approx(0.8, abs=0.01)
