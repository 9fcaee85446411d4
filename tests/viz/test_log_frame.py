"""The camera: pinhole, colour, depth in metres, placed so depth back-projects onto the scene."""

from __future__ import annotations

import numpy as np
import pytest
import viz_scene as sc

from ecgrasp.viz import entities as ent
from ecgrasp.viz.log_frame import depth_to_mm, log_camera, log_rgbd_frame, log_world
from ecgrasp.viz.recording import set_frame_time

RIGHT, DOWN, FORWARD, UP = 3, 2, 5, 1


def _mat3(flat: list[float]) -> np.ndarray:
    # Rerun stores Mat3x3 column-major.
    return np.asarray(flat, dtype=np.float64).reshape(3, 3).T


def test_camera_pose_pinhole_and_images(recorded):
    frame = sc.rgbd_frames(1)[0]
    T = sc.camera_pose()

    def fn(rec):
        log_world(rec, world_frame="table")
        set_frame_time(rec, index=0, log_time_ns=frame.log_time_ns)
        log_rgbd_frame(rec, frame, T_world_from_camera=T)

    r = recorded(fn)
    assert r.at_frame(ent.WORLD, "ViewCoordinates:xyz", 0) == [[RIGHT, FORWARD, UP]]
    t = r.at_frame(ent.CAMERA, "Transform3D:translation", 0)[0]
    R = _mat3(r.at_frame(ent.CAMERA, "Transform3D:mat3x3", 0)[0])
    np.testing.assert_allclose(t, T[:3, 3], atol=1e-6)
    np.testing.assert_allclose(R, T[:3, :3], atol=1e-6)
    K = _mat3(r.at_frame(ent.CAMERA, "Pinhole:image_from_camera", 0)[0])
    np.testing.assert_allclose(K, sc.INTR.K, atol=1e-6)
    assert r.at_frame(ent.CAMERA, "Pinhole:resolution", 0)[0] == [64.0, 48.0]
    assert r.at_frame(ent.CAMERA, "Pinhole:camera_xyz", 0)[0] == [RIGHT, DOWN, FORWARD]
    fmt = r.at_frame(ent.COLOR, "Image:format", 0)[0]
    assert (fmt["width"], fmt["height"]) == (64, 48)
    rgb = np.frombuffer(bytes(r.at_frame(ent.COLOR, "Image:buffer", 0)[0]), np.uint8)
    np.testing.assert_array_equal(rgb.reshape(48, 64, 3), frame.color_rgb)
    assert r.at_frame(ent.DEPTH, "DepthImage:meter", 0) == [1000.0]


def test_logged_depth_back_projects_onto_the_box_top_and_the_table(recorded):
    """Reading the depth, pinhole and pose back gives points at the box height / on the table."""
    frame = sc.rgbd_frames(1)[0]
    _, _, labels = sc.render()

    def fn(rec):
        log_world(rec, world_frame="table")
        set_frame_time(rec, index=0, log_time_ns=frame.log_time_ns)
        log_rgbd_frame(rec, frame, T_world_from_camera=sc.camera_pose())

    r = recorded(fn)
    mm = np.frombuffer(bytes(r.at_frame(ent.DEPTH, "DepthImage:buffer", 0)[0]), np.uint16)
    z = mm.reshape(48, 64).astype(np.float64) / r.at_frame(ent.DEPTH, "DepthImage:meter", 0)[0]
    K = _mat3(r.at_frame(ent.CAMERA, "Pinhole:image_from_camera", 0)[0])
    R = _mat3(r.at_frame(ent.CAMERA, "Transform3D:mat3x3", 0)[0])
    t = np.asarray(r.at_frame(ent.CAMERA, "Transform3D:translation", 0)[0])
    v, u = np.mgrid[0:48, 0:64]
    cam = np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z], -1)
    world = cam @ R.T + t
    valid = z > 0
    # millimetre depth quantisation → a few mm in height at this range
    box_z = world[(labels == 1) & valid][:, 2]
    table_z = world[(labels == 0) & valid][:, 2]
    assert len(box_z) > 20 and len(table_z) > 500
    np.testing.assert_allclose(box_z, sc.BOX_SIZE[2], atol=0.003)
    np.testing.assert_allclose(table_z, 0.0, atol=0.003)


def test_depth_to_mm_rounds_and_marks_missing_as_zero():
    d = np.array([[0.5004, np.nan], [0.0, -1.0], [70.0, 1.2346]], np.float32)
    np.testing.assert_array_equal(depth_to_mm(d), [[500, 0], [0, 0], [0, 1235]])
    assert depth_to_mm(d).dtype == np.uint16


def test_camera_world_is_rdf_and_without_images_only_the_pinhole(recorded):
    def fn(rec):
        log_world(rec, world_frame="camera")
        set_frame_time(rec, index=3, log_time_ns=10)
        log_camera(rec, intrinsics=sc.INTR, T_world_from_camera=np.eye(4))

    r = recorded(fn)
    assert r.at_frame(ent.WORLD, "ViewCoordinates:xyz", 3) == [[RIGHT, DOWN, FORWARD]]
    assert ent.COLOR not in r.entities and ent.DEPTH not in r.entities
    assert r.frames_of(ent.CAMERA, "Pinhole:image_from_camera") == [3]


def test_base_axes_are_logged_when_the_base_is_known(recorded):
    T = np.eye(4)
    T[:3, 3] = [0.1, -0.2, 0.05]
    r = recorded(lambda rec: log_world(rec, world_frame="table", T_world_from_base=T))
    np.testing.assert_allclose(
        r.at_frame(ent.BASE, "Transform3D:translation", 0)[0], [0.1, -0.2, 0.05], atol=1e-6
    )
    assert r.at_frame(ent.BASE, "TransformAxes3D:axis_length", 0) == [pytest.approx(0.1)]


def test_unknown_world_frame_is_refused(recorded):
    with pytest.raises(ValueError, match="world_frame must be table, base or camera"):
        recorded(lambda rec: log_world(rec, world_frame="map"))
