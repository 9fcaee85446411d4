"""The table frame from the plane, with and without extrinsics."""

import numpy as np

from ecgrasp.segment.table_frame import table_frame
from ecgrasp.transforms import apply_transform, invert_transform, make_transform


def _rigid(T):
    R = T[:3, :3]
    return np.allclose(R @ R.T, np.eye(3), atol=1e-9) and np.isclose(np.linalg.det(R), 1.0)


def test_without_extrinsics_origin_under_camera_z_up_x_right():
    n = np.array([0.0, -0.6, -0.8])  # camera looking down at the table, 1.2 m away
    T_tc, T_bt = table_frame(np.array([*n, 1.2]))
    assert T_bt is None
    assert _rigid(T_tc)
    cam_in_table = T_tc[:3, 3]
    np.testing.assert_allclose(cam_in_table, [0, 0, 1.2], atol=1e-12)
    # a point on the plane has z = 0; the normal maps to +z
    p = -1.2 * n + np.array([0.3, 0.48, -0.36])  # plane point (offset ⟂ n)
    assert abs(apply_transform(T_tc, p)[2]) < 1e-12
    np.testing.assert_allclose(T_tc[:3, :3] @ n, [0, 0, 1], atol=1e-12)
    # X_d is the camera x axis (image right); Y_d points away from the camera
    np.testing.assert_allclose(T_tc[:3, :3] @ [1, 0, 0], [1, 0, 0], atol=1e-12)
    forward = T_tc[:3, :3] @ [0, 0, 1.0]
    assert forward[1] > 0


def test_with_extrinsics_the_table_frame_is_the_base_frame_lifted_to_the_table():
    # base: table level at z = 0.75 m; camera 1.0 m above the table looking down
    R_bc = np.array([[1, 0, 0], [0, -1, 0], [0, 0, -1.0]])
    T_bc = make_transform(R_bc, [0.4, -0.2, 1.75])
    T_cb = invert_transform(T_bc)
    n_b, d_b = np.array([0, 0, 1.0]), -0.75  # z = 0.75 in the base frame
    n_c = T_cb[:3, :3] @ n_b
    d_c = n_b @ T_bc[:3, 3] + d_b  # n_b·(R p_c + t) + d_b = n_c·p_c + d_c
    T_tc, T_bt = table_frame(np.array([*n_c, d_c]), T_base_from_camera=T_bc)
    np.testing.assert_allclose(T_bt, make_transform(np.eye(3), [0, 0, 0.75]), atol=1e-9)
    np.testing.assert_allclose(T_bt @ T_tc, T_bc, atol=1e-9)


def test_with_extrinsics_tilted_table_keeps_x_in_the_base_xz_plane():
    tilt = np.radians(3.0)
    n_b = np.array([0, np.sin(tilt), np.cos(tilt)])
    T_bc = make_transform(np.array([[1, 0, 0], [0, -1, 0], [0, 0, -1.0]]), [0.1, 0.2, 1.5])
    n_c = T_bc[:3, :3].T @ n_b
    d_c = n_b @ T_bc[:3, 3] - 0.7
    _T_tc, T_bt = table_frame(np.array([*n_c, d_c]), T_base_from_camera=T_bc)
    assert _rigid(T_bt)
    np.testing.assert_allclose(T_bt[:3, 2], n_b, atol=1e-9)
    np.testing.assert_allclose(T_bt[:3, 0], [1, 0, 0], atol=1e-9)  # base X is in the plane
    # the origin is the base origin's foot on the plane
    o = T_bt[:3, 3]
    assert abs(n_b @ o - 0.7) < 1e-9
    np.testing.assert_allclose(np.cross(o, n_b), 0, atol=1e-9)
