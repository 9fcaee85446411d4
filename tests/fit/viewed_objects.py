"""One object on the table as the simulated Kinect v2 sees it: its points in the table frame.

The forward model of ``ecgrasp.simulate`` (ray cast, time-of-flight noise, flying pixels) with
one more shape the simulator's scenes do not have: a cylinder lying on its side (a bottle, a
can), meshed as the simulator meshes an upright one and turned onto its side.
"""

from __future__ import annotations

from unittest import mock

import numpy as np

from ecgrasp.camera import back_project
from ecgrasp.simulate import render
from ecgrasp.simulate.layouts import T_BASE_FROM_TABLE, look_at
from ecgrasp.simulate.scene import Scene, SceneObject
from ecgrasp.transforms import rotation_z


def lying_cylinder_mesh(obj: SceneObject) -> tuple[np.ndarray, np.ndarray]:
    """A cylinder of length ``size_m[0]`` and diameter ``size_m[1]`` lying along ``yaw_rad``."""
    length, diameter = obj.size_m[0], obj.size_m[1]
    v, t = render._cylinder_mesh(diameter / 2, length)
    v = v - [0.0, 0.0, length / 2]
    # axis +Z -> +X (a quarter turn about Y), then the yaw, then onto the table
    turn = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    cx, cy = obj.center_xy_table_m
    return v @ (rotation_z(obj.yaw_rad) @ turn).T + [cx, cy, diameter / 2], t


def object_points(
    obj: SceneObject,
    *,
    eye_table_m: tuple[float, float, float] = (-0.15, 0.0, 0.70),
    lying: bool = False,
    rng: int = 0,
) -> np.ndarray:
    """(N, 3) float64 points of ``obj`` (id 1) in the table frame, seen from ``eye_table_m``
    looking at the object; ``lying``: the box ``obj`` (length, width = height = diameter) is
    rendered as a cylinder lying along its length axis."""
    x, y = obj.center_xy_table_m
    T_bc = T_BASE_FROM_TABLE @ look_at(np.asarray(eye_table_m), np.array([x, y, 0.0]))
    scene = Scene("one", 0, (obj,), 1, T_BASE_FROM_TABLE, T_bc)
    meshes = render.object_mesh
    if lying:

        def meshes(o: SceneObject) -> tuple[np.ndarray, np.ndarray]:
            return lying_cylinder_mesh(o)

    with mock.patch.object(render, "object_mesh", meshes):
        frame = render.render_frame(scene, rng=rng)
    pts = back_project(frame.depth_m, frame.intrinsics)[frame.instance_mask == 1]
    pts = pts[np.isfinite(pts).all(axis=1)].astype(np.float64)
    T = scene.T_table_from_camera
    return pts @ T[:3, :3].T + T[:3, 3]
