"""A ball hidden in part behind nearer objects is the resting sphere the view explains
(``fit/hidden_ball.py``); an object that only fits a sphere is not, where the camera saw
through the sphere it would be."""

import math

import numpy as np
import pytest
from rendered_scene import rendered_d435

from ecgrasp.camera import depth_mm_of
from ecgrasp.fit.hidden_ball import (
    CameraView,
    hidden_ball,
    sphere_pixels,
    view_shares,
)

FX = FY = 600.0
CX, CY = 320.0, 240.0


def _view(labels, depth_m, T_camera_from_table=None):
    return CameraView(
        labels=labels,
        depth_mm=depth_mm_of(depth_m),
        fx=FX,
        fy=FY,
        cx=CX,
        cy=CY,
        T_camera_from_table=np.eye(4) if T_camera_from_table is None else T_camera_from_table,
    )


def test_a_sphere_straight_ahead_covers_its_disc_and_its_near_surface_reads_its_front():
    # the table frame is the camera's here: a 4 cm ball 1 m ahead
    shape = (480, 640)
    view = _view(np.zeros(shape, np.int32), np.full(shape, np.nan))
    rr, cc, z = sphere_pixels(np.array([0.0, 0.0, 1.0]), 0.04, view, rim_px=0.0)
    # its outline's angular radius asin(r / d): a disc of that radius, in pixels, of
    # fx tan(asin(0.04)) = 24.0 px
    r_px = FX * math.tan(math.asin(0.04))
    assert abs(len(rr) - math.pi * r_px**2) < 0.03 * math.pi * r_px**2
    centre = (rr == 240) & (cc == 320)
    assert abs(float(z[centre][0]) - 0.96) < 1e-9
    assert np.all(z >= 0.96 - 1e-9) and np.all(z < 1.0)
    # rim_px pixels in: the disc shrinks by about that many pixels of radius
    rr2, _, _ = sphere_pixels(np.array([0.0, 0.0, 1.0]), 0.04, view, rim_px=2.0)
    assert abs(len(rr2) - math.pi * (r_px - 2.0 * 1.0008) ** 2) < 0.05 * len(rr2)


def test_the_shares_tell_hidden_from_seen_through():
    shape = (480, 640)
    labels = np.zeros(shape, np.int32)
    depth = np.full(shape, 1.5)  # the table, far behind
    ball = np.array([0.0, 0.0, 1.0])
    rr, cc, z = sphere_pixels(ball, 0.04, _view(labels, depth), rim_px=0.0)
    # the ball (object 1) seen on the right half; a nearer object 2 hides the left half
    right = cc >= 320
    labels[rr[right], cc[right]] = 1
    depth[rr[right], cc[right]] = z[right]
    labels[rr[~right], cc[~right]] = 2
    depth[rr[~right], cc[~right]] = 0.9
    s = view_shares(1, ball, 0.04, _view(labels, depth), rim_px=0.0)
    assert s.seen == 0.0 and s.behind == 0.0
    assert abs(s.own - right.mean()) < 1e-12 and abs(s.hidden - (~right).mean()) < 1e-12
    # where nothing hides the left half, the camera saw the table through the sphere
    labels[rr[~right], cc[~right]] = 0
    depth[rr[~right], cc[~right]] = 1.5
    s = view_shares(1, ball, 0.04, _view(labels, depth), rim_px=0.0)
    assert s.hidden == 0.0 and abs(s.seen - (~right).mean()) < 1e-12
    # an object farther than the sphere where it would stand: behind, not hidden
    labels[rr[~right], cc[~right]] = 2
    s = view_shares(1, ball, 0.04, _view(labels, depth), rim_px=0.0)
    assert abs(s.behind - (~right).mean()) < 1e-12
    assert abs(sum(s[1:]) - 1.0) < 1e-12


def _row_of(frame, res, tab, true_id):
    mask = frame.instance_mask
    (k,) = [k for k in res.ids if np.bincount(mask[res.labels == k]).argmax() == true_id]
    return k, list(tab["id"]).index(k)


@pytest.mark.parametrize("seed", [831, 861])
def test_a_target_apple_seen_as_a_strip_behind_others_is_the_whole_ball(seed):
    # rendered D435 scenes where the target apple, most of it behind nearer objects, was a
    # strip 16-27 mm wide: the gripper opened for it came down into the apple
    scene, frame, res, tab = rendered_d435(seed)
    apple = scene.target
    assert apple.label == "apple"
    k, i = _row_of(frame, res, tab, apple.id)
    assert tab["round"][i]
    assert abs(tab["size_m"][i][0] - apple.size_m[0]) < 0.003
    assert np.hypot(*(tab["center_table_m"][i][:2] - apple.center_xy_table_m)) < 0.005
    # the look needs the view: the fit of the points alone is the strip
    from ecgrasp.stages.fit import fit_objects

    alone = fit_objects(
        res.points_table_m,
        res.point_object_id,
        {"id": res.ids},
        T_base_from_table=None,
        noise_sigma_m=res.plane_rms_m,
    )
    j = list(alone["id"]).index(k)
    assert not alone["round"][j] and alone["size_m"][j][1] < 0.03


def _looking_at(eye, target):
    """T_camera_from_table of a camera at ``eye`` looking at ``target`` (optical frame: x
    right, y down, z ahead)."""
    z = np.subtract(target, eye) / np.linalg.norm(np.subtract(target, eye))
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.c_[x, np.cross(z, x), z]
    T[:3, 3] = eye
    return np.linalg.inv(T)


def _strip_of_a_ball(around):
    """A 4 cm ball on the table seen 0.7 m away, only a 24 mm wide vertical strip of it:
    its points (table frame) and the view. Left of the strip its silhouette is an occluder's
    face 5 cm in front; right of it ``around``: "nearer" (another such face), "table" (seen
    through, 30 cm behind) or "farther" (another object's face 3 cm behind the ball's)."""
    T_ct = _looking_at([0.0, -0.5, 0.5], [0.0, 0.0, 0.04])
    shape = (480, 640)
    labels = np.zeros(shape, np.int32)
    depth = np.full(shape, np.nan)
    view = _view(labels, depth, T_ct)
    centre = np.array([0.0, 0.0, 0.04])
    rr, cc, z = sphere_pixels(centre, 0.04, view, rim_px=0.0)
    cam = np.c_[(cc - CX) / FX * z, (rr - CY) / FY * z, z]
    T_tc = np.linalg.inv(T_ct)
    pts = cam @ T_tc[:3, :3].T + T_tc[:3, 3]
    pts += np.random.default_rng(0).normal(scale=0.0005, size=pts.shape)
    mine = np.abs(pts[:, 0]) < 0.012
    labels[rr[mine], cc[mine]] = 1
    depth[rr[mine], cc[mine]] = z[mine]
    # the silhouette left of the strip behind an occluder's face 5 cm in front of the ball
    left = ~mine & (pts[:, 0] < 0)
    labels[rr[left], cc[left]], depth[rr[left], cc[left]] = 2, z[left] - 0.05
    right = ~mine & ~left
    rest = (rr[right], cc[right])
    if around == "nearer":
        labels[rest], depth[rest] = 3, z[right] - 0.05
    elif around == "table":
        depth[rest] = z[right] + 0.3
    else:
        labels[rest], depth[rest] = 3, z[right] + 0.03
    return pts[mine], _view(labels, depth, T_ct)


def test_a_strip_of_a_ball_is_the_ball_where_nearer_objects_hide_the_rest():
    pts, view = _strip_of_a_ball("nearer")
    top = float(pts[:, 2].max())
    found = hidden_ball(pts, top, 1, view)
    assert found is not None
    assert abs(found[1] - 0.04) < 0.002 and np.hypot(*found[0]) < 0.003


@pytest.mark.parametrize("around", ["table", "farther"])
def test_a_strip_of_a_ball_is_no_ball_where_the_camera_saw_past_the_rest(around):
    # the same points: were they a ball, it would have hidden what the camera saw there
    pts, view = _strip_of_a_ball(around)
    assert hidden_ball(pts, float(pts[:, 2].max()), 1, view) is None
    shares = view_shares(1, np.array([0.0, 0.0, 0.04]), 0.04, view)
    assert shares.hidden > 0.25  # hidden enough for the look: what it saw past decides
    assert (shares.seen if around == "table" else shares.behind) > 0.25


def test_a_can_whose_side_fits_a_resting_sphere_is_no_ball():
    # D435 scene 184: a can, a quarter of it hidden, fits the resting sphere of half its
    # height (65 mm radius) with residuals a ball's (median 0.027 of the radius); its top is
    # flat where the sphere's crown would be
    scene, frame, res, tab = rendered_d435(184)
    can = scene.objects[0]
    assert can.label == "can"
    _, i = _row_of(frame, res, tab, can.id)
    assert not tab["round"][i]
    assert tab["size_m"][i][0] < can.size_m[0] + 0.005


def test_no_look_without_enough_points_or_height():
    view = _view(np.zeros((480, 640), np.int32), np.full((480, 640), np.nan))
    pts = np.random.default_rng(0).normal(size=(50, 3))
    assert hidden_ball(pts, 0.07, 1, view) is None
    assert hidden_ball(np.zeros((100, 3)), 0.0, 1, view) is None


def test_the_segment_artifact_carries_the_depth_the_fit_judges_by():
    from dataclasses import replace as replace_record

    from ecgrasp.stages.fit import fit_frame
    from ecgrasp.stages.segment import result_to_frame

    scene, frame, res, _ = rendered_d435(861)
    record = result_to_frame(
        res,
        index=0,
        log_time_ns=0,
        intrinsics=frame.intrinsics.to_dict(),
        camera_frame_id="camera",
        source_log="rendered",
        n_detections=None,
        depth_m=frame.depth_m,
    )
    assert record.arrays["depth_mm"].dtype == np.uint16
    objs = fit_frame(record).tables["objects"]
    k, i = _row_of(frame, res, objs, scene.target.id)
    assert objs["round"][i] and abs(objs["size_m"][i][0] - scene.target.size_m[0]) < 0.003
    # an artifact written before the depth was recorded: fitted without the look
    old = replace_record(record, arrays={a: v for a, v in record.arrays.items() if a != "depth_mm"})
    objs = fit_frame(old).tables["objects"]
    assert not objs["round"][list(objs["id"]).index(k)]
