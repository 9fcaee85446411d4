"""The active-stereo (RealSense D435) depth model and its rendering: shadows, fattening, noise."""

from __future__ import annotations

import numpy as np
import pytest

from ecgrasp.simulate import SceneObject, realsense
from ecgrasp.simulate.layouts import T_BASE_FROM_TABLE, camera_pose, random_layout
from ecgrasp.simulate.render import cast_view, render_frame, stream_intrinsics
from ecgrasp.simulate.scene import Scene
from ecgrasp.simulate.stereo_noise import StereoNoiseModel, stereo_depth

SHAPE = (120, 160)


def _flat(depth_m: float, amplitude: float = 0.5):
    z = np.full(SHAPE, depth_m, np.float32)
    return z, np.ones(SHAPE, bool), np.full(SHAPE, amplitude, np.float32), np.zeros(SHAPE)


def _std_of_flat(depth_m: float) -> float:
    z, seen, amp, inc = _flat(depth_m)
    out = stereo_depth(z, seen, amp, inc, rng=3, model=StereoNoiseModel(speckle_prob=0.0))
    return float(np.nanstd(out[10:-10, 10:-10]))


def test_the_noise_grows_with_the_square_of_the_depth():
    near, far = _std_of_flat(0.8), _std_of_flat(1.6)
    m = StereoNoiseModel()
    assert near == pytest.approx(float(m.sigma_depth_m(0.8)), rel=0.25)
    assert far / near == pytest.approx(4.0, rel=0.2)


def test_readings_lie_on_the_1mm_grid_and_are_seeded():
    z, seen, amp, inc = _flat(0.9)
    a = stereo_depth(z, seen, amp, inc, rng=5)
    b = stereo_depth(z, seen, amp, inc, rng=5)
    np.testing.assert_array_equal(a, b)
    mm = a[np.isfinite(a)].astype(np.float64) * 1000.0
    assert np.max(np.abs(mm - np.rint(mm))) < 1e-3


def test_a_point_one_imager_cannot_see_has_no_reading_and_dark_surfaces_drop_out():
    z, seen, amp, inc = _flat(0.9)
    seen[:, :40] = False
    amp[:, 120:] = 0.001  # far below amplitude_low: the projector's dots are lost
    out = stereo_depth(z, seen, amp, inc, rng=0)
    assert np.isnan(out[:, :40]).all()
    assert np.isnan(out[:, 120:]).all()
    assert np.isfinite(out[:, 40:120]).mean() > 0.99


def test_an_edge_fattens_the_nearer_surface_and_no_reading_lies_between():
    z = np.full(SHAPE, 1.0, np.float32)
    z[:, :80] = 0.6  # a nearer surface on the left
    seen = np.ones(SHAPE, bool)
    amp = np.full(SHAPE, 0.5, np.float32)
    out = stereo_depth(z, seen, amp, np.zeros(SHAPE), rng=1)
    col80, col81 = out[:, 80], out[:, 81]  # first and second background columns
    m = StereoNoiseModel()
    near80 = np.abs(col80 - 0.6) < 0.01
    assert near80.mean() == pytest.approx(m.fatten_prob_1px, abs=0.12)
    near81 = np.abs(col81 - 0.6) < 0.01
    assert near81.mean() == pytest.approx(m.fatten_prob_2px, abs=0.12)
    # two pixels out only beside a fattened pixel one out (the same row or the next)
    beside = near80 | np.r_[False, near80[:-1]] | np.r_[near80[1:], False]
    assert np.all(beside[near81])
    # every reading is on one of the two surfaces: no flying pixel between them
    v = out[np.isfinite(out)]
    assert np.all((np.abs(v - 0.6) < 0.01) | (np.abs(v - 1.0) < 0.02))


def _box_scene() -> Scene:
    box = SceneObject(1, "box", "box", (-0.15, -0.50), 0.0, (0.10, 0.10, 0.15), (0.7, 0.5, 0.3))
    return Scene(
        name="one-box",
        seed=None,
        objects=(box,),
        target_id=1,
        T_base_from_table=T_BASE_FROM_TABLE,
        T_base_from_camera=camera_pose((-0.15, 0.05, 0.55), (-0.15, -0.50, 0.0)),
    )


def test_the_stereo_shadows_lie_beside_an_object_as_wide_as_the_imagers_offsets_say():
    scene = _box_scene()
    view = cast_view(scene, resolution="d435")
    assert view.intrinsics == realsense.COLOR_INTRINSICS == stream_intrinsics("d435")
    seen = view.stereo.seen_by_both
    mask = view.instance_mask == 1
    rows = np.flatnonzero(mask.sum(axis=1) > 20)
    widths_left, widths_right, expect = [], [], []
    for r in rows[len(rows) // 3 : 2 * len(rows) // 3]:  # the box's middle rows
        cols = np.flatnonzero(mask[r])
        left = ~seen[r, : cols[0]]
        right = ~seen[r, cols[-1] + 1 :]
        w = int(np.argmin(left[::-1])) if left[-1] else 0
        widths_left.append(w)
        widths_right.append(int(np.argmin(right)) if right[0] else 0)
        # the right imager, 35 mm right of the colour camera, misses b f (1/z_near - 1/z_far)
        # pixels of the table behind the box's left edge (z_far: where it sees the table again)
        z_near, z_far = view.depth_m[r, cols[0]], view.depth_m[r, cols[0] - w - 1]
        expect.append(0.035 * view.intrinsics.fx * (1 / z_near - 1 / z_far))
    assert np.median(widths_left) == pytest.approx(np.median(expect), abs=1.5)
    # and the left imager, 15 mm left of it, misses a narrower band right of the box
    assert np.median(widths_right) == pytest.approx(np.median(expect) * 15 / 35, abs=1.5)
    frame = render_frame(scene, view=view, rng=0)
    assert np.isnan(frame.depth_m[~seen & ~mask]).mean() > 0.7  # fattening keeps a few


def test_a_random_d435_scene_is_framed_and_its_readings_follow_the_truth():
    intr = stream_intrinsics("d435")
    near = random_layout(6, rng=11, camera_intrinsics=intr, camera_standoff="near")
    kin = random_layout(6, rng=11)
    assert [o.center_xy_table_m for o in near.objects] == [o.center_xy_table_m for o in kin.objects]
    frame = render_frame(near, resolution="d435", rng=2)
    dist = np.linalg.norm(
        np.linalg.inv(near.T_base_from_table)[:3] @ np.r_[frame.T_base_from_camera[:3, 3], 1.0]
        - np.r_[np.mean([o.center_xy_table_m for o in near.objects], axis=0), 0.0]
    )
    assert 0.5 < dist < 1.4
    for o in near.objects:
        assert (frame.instance_mask == o.id).sum() > 100  # every object in view
    ok = np.isfinite(frame.depth_m) & np.isfinite(frame.true_depth_m)
    err = frame.depth_m[ok] - frame.true_depth_m[ok]
    assert np.median(np.abs(err)) < 0.004
    with pytest.raises(ValueError, match="resolution must be one of"):
        stream_intrinsics("hd")


def test_the_hd_stream_is_the_colour_cameras_1280x720_with_the_same_model():
    intr = stream_intrinsics("d435_hd")
    assert (intr.width, intr.height) == (1280, 720) and intr == realsense.COLOR_INTRINSICS_HD
    frame = render_frame(_box_scene(), resolution="d435_hd", rng=0)
    assert frame.depth_m.shape == (720, 1280) and frame.color_rgb.shape == (720, 1280, 3)
    ok = np.isfinite(frame.depth_m) & np.isfinite(frame.true_depth_m)
    assert np.median(np.abs(frame.depth_m[ok] - frame.true_depth_m[ok])) < 0.003
    assert np.isnan(frame.depth_m[frame.instance_mask == 0]).mean() > 0.005  # its shadows
