"""Fitted objects: oriented boxes, envelope rectangles and ellipses in the table plane."""

from __future__ import annotations

import math

import numpy as np
import pytest
import viz_scene as sc

from ecgrasp.viz import entities as ent
from ecgrasp.viz.log_objects import ellipse_outline, log_objects, yaw_quaternion_xyzw
from ecgrasp.viz.recording import set_frame_time


def _record(recorded, table):
    def fn(rec):
        set_frame_time(rec, index=0, log_time_ns=0)
        log_objects(rec, table)

    return recorded(fn)


def test_ellipse_semi_axes_and_yaw_appear_in_the_logged_strips(recorded):
    tab = sc.objects_table()
    r = _record(recorded, tab)
    strips = r.at_frame(ent.OBJECT_ELLIPSES, "LineStrips3D:strips", 0)
    assert len(strips) == 2
    for k, strip in enumerate(strips):
        p = np.asarray(strip)
        assert np.allclose(p[0], p[-1])  # closed
        np.testing.assert_allclose(p[:, 2], 0.001, atol=1e-7)  # on the table, lifted 1 mm
        d = p[:, :2] - tab["ellipse_center_m"][k]
        r_ = np.hypot(d[:, 0], d[:, 1])
        a, b = tab["ellipse_semi_axes_m"][k]
        assert r_.max() == pytest.approx(a, abs=1e-6)
        assert r_.min() == pytest.approx(b, abs=1e-6)
        if a > 1.01 * b:
            far = d[np.argmax(r_)]
            yaw = math.atan2(far[1], far[0])
            # the major axis direction, modulo pi
            assert abs(math.sin(yaw - tab["ellipse_yaw_rad"][k])) < 1e-5
    # the box's ellipse is the circumscribed one: sqrt(2) x the half-sides 0.06, 0.03
    d = np.asarray(strips[0])[:, :2] - sc.BOX_CENTER
    r_ = np.hypot(d[:, 0], d[:, 1])
    assert r_.max() == pytest.approx(math.sqrt(2) * 0.06, abs=1e-6)
    assert r_.min() == pytest.approx(math.sqrt(2) * 0.03, abs=1e-6)


def test_envelope_rectangles_are_the_corners_closed(recorded):
    tab = sc.objects_table()
    r = _record(recorded, tab)
    strips = r.at_frame(ent.OBJECT_ENVELOPES, "LineStrips3D:strips", 0)
    for k, strip in enumerate(strips):
        p = np.asarray(strip)
        assert p.shape == (5, 3)
        np.testing.assert_allclose(p[:4, :2], tab["corners_table_m"][k], atol=1e-6)
        np.testing.assert_allclose(p[4], p[0])


def test_boxes_are_oriented_by_yaw_and_stand_on_the_table(recorded):
    tab = sc.objects_table()
    r = _record(recorded, tab)
    centers = np.asarray(r.at_frame(ent.OBJECT_BOXES, "Boxes3D:centers", 0))
    halves = np.asarray(r.at_frame(ent.OBJECT_BOXES, "Boxes3D:half_sizes", 0))
    quats = np.asarray(r.at_frame(ent.OBJECT_BOXES, "Boxes3D:quaternions", 0))
    np.testing.assert_allclose(centers, tab["center_table_m"], atol=1e-6)
    np.testing.assert_allclose(halves, tab["size_m"] / 2, atol=1e-6)
    np.testing.assert_allclose(centers[:, 2] - halves[:, 2], 0.0, atol=1e-6)  # bottom at z = 0
    yaws = 2 * np.arctan2(quats[:, 2], quats[:, 3])
    np.testing.assert_allclose(yaws, tab["yaw_rad"], atol=1e-6)
    assert r.at_frame(ent.OBJECT_BOXES, "Boxes3D:labels", 0) == [
        "cup #1, h 8.0 cm",
        "unknown #2, h 6.0 cm",
    ]
    assert r.at_frame(ent.OBJECT_BOXES, "Boxes3D:class_ids", 0) == [1, 2]


def test_no_objects_logs_empty_batches(recorded):
    empty = {k: v[:0] for k, v in sc.objects_table().items()}
    r = _record(recorded, empty)
    assert r.at_frame(ent.OBJECT_BOXES, "Boxes3D:centers", 0) == []
    assert r.at_frame(ent.OBJECT_ELLIPSES, "LineStrips3D:strips", 0) == []


def test_yaw_quaternion_rotates_x_onto_the_yaw_direction():
    q = yaw_quaternion_xyzw(np.array([0.3, -1.2]))
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0)
    np.testing.assert_allclose(2 * np.arctan2(q[:, 2], q[:, 3]), [0.3, -1.2])


def test_ellipse_outline_far_from_the_origin():
    p = ellipse_outline(np.array([120.0, -40.0]), np.array([0.2, 0.1]), 1.0)
    r = np.hypot(p[:, 0] - 120.0, p[:, 1] + 40.0)
    assert r.max() == pytest.approx(0.2, abs=1e-9) and r.min() == pytest.approx(0.1, abs=1e-9)
