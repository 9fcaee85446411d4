"""The renderer against the truth: depth on the true surfaces, masks agree with depth, colour."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from ecgrasp.camera import back_project
from ecgrasp.simulate import SceneObject, named_layout
from ecgrasp.simulate.kinect import QHD_INTRINSICS, SD_INTRINSICS
from ecgrasp.simulate.layouts import T_BASE_FROM_TABLE, camera_pose
from ecgrasp.simulate.render import cast_view, render_frame
from ecgrasp.simulate.scene import Scene
from ecgrasp.simulate.tof_noise import TofNoiseModel
from ecgrasp.transforms import apply_transform, invert_transform

BOX = SceneObject(1, "box", "box", (-0.12, -0.48), 0.35, (0.15, 0.09, 0.06), (0.35, 0.55, 0.80))


def _box_scene() -> Scene:
    return Scene(
        name="one-box",
        seed=None,
        objects=(BOX,),
        target_id=1,
        T_base_from_table=T_BASE_FROM_TABLE,
        T_base_from_camera=camera_pose((-0.15, 0.0, 0.70), (-0.15, -0.50, 0.0)),
    )


def _table_points(depth_m, view):
    pts_cam = back_project(depth_m, view.intrinsics)
    return apply_transform(view.T_table_from_camera, pts_cam.astype(np.float64))


def _box_local(pts, obj):
    c, s = math.cos(obj.yaw_rad), math.sin(obj.yaw_rad)
    d = pts[..., :2] - np.asarray(obj.center_xy_table_m)
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], -1)


@pytest.fixture(scope="module")
def exp3():
    scene = named_layout("experiment3")
    view = cast_view(scene)
    return scene, view, render_frame(scene, view=view, rng=0)


@pytest.mark.parametrize("resolution", ["sd", "qhd"])
def test_box_top_lies_on_the_true_top_within_the_noise(resolution):
    scene = _box_scene()
    view = cast_view(scene, resolution=resolution)
    assert view.intrinsics == (SD_INTRINSICS if resolution == "sd" else QHD_INTRINSICS)
    frame = render_frame(scene, view=view, rng=1)
    true_pts = _table_points(view.depth_m, view)
    top = (view.instance_mask == 1) & (np.abs(true_pts[..., 2] - 0.06) < 1e-4)
    top = ndimage.binary_erosion(top, iterations=2)  # away from the edges (flying pixels)
    assert top.sum() > (150 if resolution == "sd" else 400)
    meas = _table_points(frame.depth_m, view)[top]
    ok = np.isfinite(meas[:, 2])
    assert ok.mean() > 0.95
    dz = meas[ok, 2] - 0.06
    # depth noise along the ray: σ(z, θ) of the model, projected onto the table normal
    z = view.depth_m[top][ok]
    sigma = TofNoiseModel().sigma_m(z, view.sub_incidence_rad[0][top][ok]).mean()
    assert abs(dz.mean()) < 3 * sigma / math.sqrt(ok.sum()) + 2e-4
    assert dz.std() < sigma and dz.std() > 0.3 * sigma
    assert np.mean(np.abs(dz) < 4 * sigma) > 0.99
    # and inside the true footprint
    local = _box_local(meas[ok], BOX)
    assert np.all(np.abs(local[:, 0]) < 0.075 + 0.004)
    assert np.all(np.abs(local[:, 1]) < 0.045 + 0.004)


def _inside(obj: SceneObject, pts: np.ndarray, tol: float) -> np.ndarray:
    l, w, h = obj.size_m
    x, y = obj.center_xy_table_m
    if obj.shape == "box":
        loc = _box_local(pts, obj)
        return (
            (np.abs(loc[:, 0]) <= l / 2 + tol)
            & (np.abs(loc[:, 1]) <= w / 2 + tol)
            & (pts[:, 2] <= h + tol)
            & (pts[:, 2] >= -tol)
        )
    r_xy = np.hypot(pts[:, 0] - x, pts[:, 1] - y)
    if obj.shape == "cylinder":
        return (r_xy <= l / 2 + tol) & (pts[:, 2] <= h + tol) & (pts[:, 2] >= -tol)
    return np.linalg.norm(pts - [x, y, l / 2], axis=1) <= l / 2 + tol


def _on_surface(obj: SceneObject, pts: np.ndarray, tol: float) -> np.ndarray:
    """Points within ``tol`` of the object's surface (inside the grown, outside the shrunk)."""
    return _inside(obj, pts, tol) & ~_inside(obj, pts, -tol)


@pytest.mark.parametrize("name", ["experiment3", "ring", "tall-flat", "touching"])
def test_instance_masks_agree_with_depth(name):
    scene = named_layout(name)
    view = cast_view(scene)
    pts = _table_points(view.depth_m, view)
    mask = view.instance_mask
    assert set(np.unique(mask)) == {0, *(o.id for o in scene.objects)}
    for o in scene.objects:
        p = pts[mask == o.id]
        assert np.all(_on_surface(o, p, 1.5e-3)), o.label
    bg = pts[(mask == 0) & np.isfinite(view.depth_m)]
    x0, _y0, x1, _y1 = scene.table_extent_table_m
    on_table = (np.abs(bg[:, 2]) < 1e-4) & (bg[:, 0] >= x0 - 1e-4) & (bg[:, 0] <= x1 + 1e-4)
    on_floor = np.abs(bg[:, 2] - scene.floor_z_table_m) < 1e-4
    on_edge = (bg[:, 2] <= 1e-4) & (bg[:, 2] >= -scene.table_thickness_m - 1e-4)
    assert np.all(on_table | on_floor | on_edge)
    assert on_table.mean() > 0.5
    for o in scene.objects:  # no background pixel is inside an object
        assert not np.any(_inside(o, bg, -1.5e-3))


def test_measured_depth_follows_the_mask(exp3):
    scene, view, frame = exp3
    for o in scene.objects:
        m = ndimage.binary_erosion(view.instance_mask == o.id, iterations=2)
        d = frame.depth_m[m] - view.depth_m[m]
        assert np.isfinite(d).mean() > 0.9
        assert np.nanmedian(np.abs(d)) < 0.004


def test_flying_and_missing_pixels_sit_at_depth_edges(exp3):
    _scene, view, frame = exp3
    z = np.nan_to_num(view.depth_m, nan=10.0)
    jump = ndimage.maximum_filter(z, size=3) - ndimage.minimum_filter(z, size=3)
    edge = jump > 0.02  # true depth discontinuities (objects, table edge)
    # where the noise itself stays well below 2 cm: near, not at grazing incidence
    near = (z < 1.3) & (np.degrees(view.sub_incidence_rad.min(axis=0)) < 70)
    err = np.abs(frame.depth_m - view.depth_m)
    flying = np.isfinite(err) & (err > 0.02) & near
    assert flying.sum() > 20
    assert (flying & edge).sum() / flying.sum() > 0.95
    missing_edge = np.isnan(frame.depth_m)[edge & near].mean()
    smooth = near & ~ndimage.binary_dilation(edge, iterations=1) & (view.instance_mask == 0)
    assert missing_edge > 0.2 and np.isnan(frame.depth_m)[smooth].mean() < 0.01


def test_table_noise_grows_with_distance(exp3):
    _scene, view, frame = exp3
    table = (view.instance_mask == 0) & np.isfinite(view.depth_m)
    pts = _table_points(view.depth_m, view)
    table &= np.abs(pts[..., 2]) < 1e-4
    table = ndimage.binary_erosion(table, iterations=2)
    err = frame.depth_m - view.depth_m
    z = view.depth_m
    model = TofNoiseModel()
    stds = []
    qs = np.quantile(z[table], [0.02, 0.1, 0.45, 0.55, 0.9, 0.98])
    assert qs[-1] - qs[0] > 0.3  # the table spans a good range of depths
    for lo, hi in ((qs[0], qs[1]), (qs[2], qs[3]), (qs[4], qs[5])):
        sel = table & (z >= lo) & (z < hi) & np.isfinite(err)
        assert sel.sum() > 500
        expected = model.sigma_m(z[sel], view.sub_incidence_rad[0][sel]).mean()
        stds.append(err[sel].std())
        assert stds[-1] == pytest.approx(expected, rel=0.15)
    assert stds[0] < stds[1] < stds[2]


def test_colour_looks_like_the_objects(exp3):
    _scene, view, frame = exp3
    rgb = frame.color_rgb.astype(float)
    apple = rgb[view.instance_mask == 1].mean(axis=0)
    assert apple[0] > 2 * apple[1] and apple[0] > 2 * apple[2]
    box = rgb[view.instance_mask == 3].mean(axis=0)
    assert box[2] > box[0]
    table = rgb[(view.instance_mask == 0) & (view.depth_m < 1.2)].mean(axis=0)
    assert table[0] > table[1] > table[2]
    # shading: pixel colours of one object vary (not a flat mask) but stay its hue
    assert rgb[view.instance_mask == 1][:, 0].std() > 10


def test_frames_differ_only_by_noise(exp3):
    scene, view, frame = exp3
    other = render_frame(scene, view=view, rng=1)
    assert np.array_equal(other.instance_mask, frame.instance_mask)
    assert not np.array_equal(other.depth_m, frame.depth_m, equal_nan=True)
    diff = other.color_rgb.astype(int) - frame.color_rgb.astype(int)
    assert 1.5 < diff.std() < 4.5  # two independent σ = 2 noises
    same = render_frame(scene, view=view, rng=0)
    assert np.array_equal(same.depth_m, frame.depth_m, equal_nan=True)
    assert np.array_equal(same.color_rgb, frame.color_rgb)


def test_image_border_layout_cuts_an_object():
    scene = named_layout("image-border")
    view = cast_view(scene)
    can = next(o for o in scene.objects if o.label == "can")
    m = view.instance_mask == can.id
    assert m[:, -1].sum() > 5  # touches the right border
    from ecgrasp.simulate.layouts import project_table_points

    ring = [
        [
            can.center_xy_table_m[0] + 0.033 * math.cos(a),
            can.center_xy_table_m[1] + 0.033 * math.sin(a),
            can.height_m,  # the top rim
        ]
        for a in np.linspace(0, 2 * math.pi, 16)
    ]
    uv, _ = project_table_points(view.T_table_from_camera, np.array(ring), SD_INTRINSICS)
    assert uv[:, 0].max() > SD_INTRINSICS.width  # part of it is outside the image
    others = [o for o in scene.objects if o.id != can.id]
    for o in others:
        mo = view.instance_mask == o.id
        assert mo.sum() > 50 and not mo[:, -1].any()


def test_qhd_views_from_the_colour_camera():
    scene = named_layout("experiment3")
    T_sd = scene.T_base_from_camera_for("sd")
    T_qhd = scene.T_base_from_camera_for("qhd")
    # the colour camera sits 5.2 cm left of the depth camera, same orientation
    np.testing.assert_allclose(T_sd[:3, :3], T_qhd[:3, :3])
    offset = invert_transform(T_qhd) @ T_sd
    np.testing.assert_allclose(offset[:3, 3], [0.052, 0, 0], atol=1e-12)
