"""Scene layouts: the paper's three experiments, stress layouts, and random cluttered tables.

Scene generation is pure (no rendering, no files): the placement and segmentation benchmarks use
these scenes directly. Positions are in the table frame (see :mod:`ecgrasp.simulate.scene`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from ecgrasp.camera import CameraIntrinsics
from ecgrasp.errors import ConfigError
from ecgrasp.place.dt import DT_M as PAPER_DT_M
from ecgrasp.simulate import kinect
from ecgrasp.simulate.footprint import footprint_distance, footprint_inside
from ecgrasp.simulate.scene import (
    CATALOGUE,
    DEFAULT_WORKSPACE_TABLE_M,
    TABLE_TOP_Z_BASE_M,
    Scene,
    SceneObject,
    look_at,
)
from ecgrasp.transforms import apply_transform, invert_transform, make_transform

#: Interference threshold of the paper's experiments: objects whose centre is closer than this to
#: the target's centre are in the way.
DT_M = PAPER_DT_M  # re-exported: the simulator's ground truth uses the paper's Dt

T_BASE_FROM_TABLE = make_transform(np.eye(3), np.array([0.0, 0.0, TABLE_TOP_Z_BASE_M]))

#: Default Kinect pose: above the arm, 0.70 m above the table, looking at the workspace centre
#: 54.5° below the horizontal (0.86 m away).
DEFAULT_CAMERA_EYE_TABLE_M = (-0.15, 0.0, 0.70)
DEFAULT_CAMERA_TARGET_TABLE_M = (-0.15, -0.50, 0.0)


def camera_pose(eye_table_m: Sequence[float], target_table_m: Sequence[float]) -> np.ndarray:
    """``T_base_from_camera`` (4, 4) of a Kinect at ``eye_table_m`` looking at
    ``target_table_m`` (both in the table frame)."""
    return T_BASE_FROM_TABLE @ look_at(np.asarray(eye_table_m), np.asarray(target_table_m))


#: The paper's experiments' apple: a medium apple, 76 mm (3 in). The catalogue's apple (80 mm)
#: is exactly the default gripper's usable opening (85 mm less two 2.5 mm margins), so whether
#: the sample log's plan was feasible turned on the sign of a sub-millimetre measurement
#: error; the sample log is the first thing a user runs.
PAPER_APPLE_M = (0.076, 0.076, 0.076)


def _obj(i: int, label: str, xy: tuple[float, float], yaw: float = 0.0, color: int = 0, size=None):
    cls = CATALOGUE[label]
    return SceneObject(
        id=i,
        label=label,
        shape=cls.shape,
        center_xy_table_m=xy,
        yaw_rad=yaw,
        size_m=cls.size_m if size is None else size,
        color_rgb=cls.colors_rgb[color % len(cls.colors_rgb)],
    )


def _scene(name: str, objects: list[SceneObject], *, target_id: int = 1, T_base_from_camera=None):
    if T_base_from_camera is None:
        T_base_from_camera = camera_pose(DEFAULT_CAMERA_EYE_TABLE_M, DEFAULT_CAMERA_TARGET_TABLE_M)
    return Scene(
        name=name,
        seed=None,
        objects=tuple(objects),
        target_id=target_id,
        T_base_from_table=T_BASE_FROM_TABLE,
        T_base_from_camera=T_base_from_camera,
    )


def _experiment1() -> Scene:
    # Cup interferes (0.108 m from the apple); box and beverage do not; the beverage stands at
    # the workspace border (its field is cut there, as in the paper's Fig. 5(b)).
    return _scene(
        "experiment1",
        [
            _obj(1, "apple", (-0.15, -0.50), size=PAPER_APPLE_M),
            _obj(2, "cup", (-0.05, -0.46)),
            _obj(3, "box", (-0.33, -0.62), 0.4),
            _obj(4, "beverage", (0.09, -0.36)),
        ],
    )


def _experiment2() -> Scene:
    # The apple at the right-bottom corner of the image (image right = base -X, bottom = near);
    # the box interferes, the beverage does not.
    return _scene(
        "experiment2",
        [
            _obj(1, "apple", (-0.36, -0.38), size=PAPER_APPLE_M),
            _obj(2, "box", (-0.25, -0.44), -0.5, color=1),
            _obj(3, "beverage", (0.05, -0.60), color=1),
        ],
    )


def _experiment3() -> Scene:
    # Two interference objects: the cup (0.104 m) nearer than the box (0.136 m); the beverage
    # (0.26 m) does not interfere and stands near the workspace border.
    return _scene(
        "experiment3",
        [
            _obj(1, "apple", (-0.12, -0.50), size=PAPER_APPLE_M),
            _obj(2, "cup", (-0.02, -0.53)),
            _obj(3, "box", (-0.20, -0.61), 0.25),
            _obj(4, "beverage", (0.08, -0.335)),
        ],
    )


def _ring() -> Scene:
    # Seven objects in a dense ring (0.105 m from the target centre, gaps of a few mm).
    centre = (-0.15, -0.50)
    labels = ["cup", "can", "orange", "cup", "can", "bottle", "can"]
    objs = [_obj(1, "apple", centre)]
    for k, label in enumerate(labels):
        ang = 2 * math.pi * k / len(labels) + 0.2
        xy = (centre[0] + 0.105 * math.cos(ang), centre[1] + 0.105 * math.sin(ang))
        objs.append(_obj(k + 2, label, xy, color=k))
    return _scene("ring", objs)


def _touching() -> Scene:
    # Gaps of exactly zero: cup against apple, box against apple, box against box, can against cup.
    return _scene(
        "touching",
        [
            _obj(1, "apple", (-0.15, -0.50)),
            _obj(2, "cup", (-0.07, -0.50)),
            _obj(3, "box", (-0.15, -0.50 - 0.040 - 0.035), 0.0),
            _obj(4, "box", (-0.15 - 0.140, -0.50 - 0.040 - 0.035), 0.0, color=1),
            _obj(5, "can", (-0.07 + 0.040 + 0.033, -0.50)),
        ],
    )


def _tall_flat() -> Scene:
    # A bottle and a cereal box (22 and 27 cm) next to a book (3 cm) and a bowl (6 cm).
    return _scene(
        "tall-flat",
        [
            _obj(1, "apple", (-0.15, -0.50)),
            _obj(2, "bottle", (-0.05, -0.56)),
            _obj(3, "cereal_box", (-0.34, -0.60), 0.2),
            _obj(4, "book", (-0.31, -0.38), 0.0),
            _obj(5, "bowl", (0.05, -0.40)),
        ],
    )


def image_border_point(
    T_table_from_camera: np.ndarray, intrinsics: CameraIntrinsics, u: float, v: float, z_m: float
) -> np.ndarray:
    """(2,) table-frame XY where the ray of pixel (u, v) meets the plane z = ``z_m``."""
    d_cam = np.array([(u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy, 1])
    d = T_table_from_camera[:3, :3] @ d_cam
    o = T_table_from_camera[:3, 3]
    t = (z_m - o[2]) / d[2]
    return (o + t * d)[:2]


def _image_border() -> Scene:
    # A lower camera turned towards +X so that the right image border (base -X) crosses the
    # workspace; a can stands on that border, half in the image.
    T_base_from_camera = camera_pose((0.05, -0.10, 0.60), (0.10, -0.55, 0.0))
    T_table_from_camera = invert_transform(T_BASE_FROM_TABLE) @ T_base_from_camera
    intr = kinect.SD_INTRINSICS
    can_h = CATALOGUE["can"].size_m[2]
    xy = image_border_point(T_table_from_camera, intr, intr.width - 1, intr.height * 0.55, can_h)
    return _scene(
        "image-border",
        [
            _obj(1, "apple", (-0.15, -0.50)),
            _obj(2, "cup", (-0.06, -0.53)),
            _obj(3, "can", (float(xy[0]), float(xy[1]))),
            _obj(4, "box", (0.02, -0.62), 0.6),
        ],
        T_base_from_camera=T_base_from_camera,
    )


_NAMED = {
    "experiment1": _experiment1,
    "experiment2": _experiment2,
    "experiment3": _experiment3,
    "ring": _ring,
    "touching": _touching,
    "tall-flat": _tall_flat,
    "image-border": _image_border,
}

#: Names accepted by :func:`named_layout`.
LAYOUT_NAMES: tuple[str, ...] = tuple(_NAMED)


def named_layout(name: str) -> Scene:
    """A hand-made scene: ``experiment1..3`` (the paper's experiments) or a stress layout.

    Parameters
    ----------
    name : str
        One of :data:`LAYOUT_NAMES`.

    Returns
    -------
    Scene
        The target is the apple, id 1.
    """
    if name not in _NAMED:
        raise ConfigError(f"unknown layout {name!r}; choose one of {', '.join(LAYOUT_NAMES)}")
    return _NAMED[name]()


def project_table_points(scene_T_table_from_camera: np.ndarray, points_table_m, intrinsics):
    """(N, 2) pixel coordinates and (N,) depths of table-frame points in a camera."""
    pts_cam = apply_transform(
        invert_transform(scene_T_table_from_camera), np.asarray(points_table_m)
    )
    z = pts_cam[:, 2]
    u = intrinsics.fx * pts_cam[:, 0] / z + intrinsics.cx
    v = intrinsics.fy * pts_cam[:, 1] / z + intrinsics.cy
    return np.stack([u, v], axis=1), z


def _random_camera(
    rng: np.random.Generator,
    corners_table_m: np.ndarray,
    intr: CameraIntrinsics,
    *,
    min_range_m: float,
    height_range_m: tuple[float, float],
) -> np.ndarray:
    """A realistic camera pose from which ``intr`` sees all of ``corners_table_m`` ((N, 3),
    table frame) beyond ``min_range_m``, looking at their middle from ``height_range_m`` above
    the table."""
    lo, hi = corners_table_m.min(axis=0), corners_table_m.max(axis=0)
    for _ in range(100):
        target = np.r_[(lo[:2] + hi[:2]) / 2, 0.0] + np.r_[rng.uniform(-0.05, 0.05, 2), 0]
        elevation = math.radians(rng.uniform(35.0, 65.0))
        height = rng.uniform(*height_range_m)
        azimuth = math.radians(rng.uniform(-25.0, 25.0))
        horiz = height / math.tan(elevation)
        eye = target + np.array([-horiz * math.sin(azimuth), horiz * math.cos(azimuth), height])
        T_table_from_camera = look_at(eye, target)
        uv, z = project_table_points(T_table_from_camera, corners_table_m, intr)
        if (
            np.all(z > min_range_m + 0.05)
            and np.all(uv[:, 0] >= 5)
            and np.all(uv[:, 0] <= intr.width - 6)
            and np.all(uv[:, 1] >= 5)
            and np.all(uv[:, 1] <= intr.height - 6)
        ):
            return T_BASE_FROM_TABLE @ T_table_from_camera
    return camera_pose(DEFAULT_CAMERA_EYE_TABLE_M, DEFAULT_CAMERA_TARGET_TABLE_M)


#: The random camera's stand-offs: ``"kinect"`` sees the whole workspace from 0.7-1.1 m above
#: the table (objects 1.1-1.7 m away); ``"near"`` frames the objects themselves from 0.45-0.8 m
#: above it (0.6-1.1 m away, as the ``uois`` RealSense frames are taken).
CAMERA_STANDOFFS = ("kinect", "near")


def _workspace_corners(workspace) -> np.ndarray:
    """(8, 3) corners of the workspace up to 0.3 m above the table."""
    x0, y0, x1, y1 = workspace
    return np.array(
        [[x, y, z] for x in (x0, x1) for y in (y0, y1) for z in (0.0, 0.30)], dtype=np.float64
    )


def _object_corners(objects) -> np.ndarray:
    """(8 N, 3) corners of the objects' envelope boxes, table frame."""
    out = []
    for o in objects:
        xy = o.footprint().corners_m()
        for z in (0.0, o.height_m):
            out.append(np.c_[xy, np.full(len(xy), z)])
    return np.concatenate(out)


def _random_object(rng, label: str, i: int, xy, yaw) -> SceneObject:
    cls = CATALOGUE[label]
    if cls.shape == "box":
        size = tuple(s * rng.uniform(0.9, 1.1) for s in cls.size_m)
    else:
        d = cls.size_m[0] * rng.uniform(0.9, 1.1)
        size = (d, d, cls.size_m[2] * rng.uniform(0.9, 1.1))
    color = cls.colors_rgb[int(rng.integers(len(cls.colors_rgb)))]
    return SceneObject(i, label, cls.shape, xy, yaw, size, color)


def _clear(obj: SceneObject, placed: list[SceneObject], min_gap_m: float) -> bool:
    fp = obj.footprint()
    return all(footprint_distance(fp, o.footprint()) >= min_gap_m for o in placed)


def _place_next_to(obj: SceneObject, anchor: SceneObject, direction: float, gap_m: float):
    """``obj`` moved along ``direction`` from ``anchor``'s centre until the gap is ``gap_m``."""
    ax, ay = anchor.center_xy_table_m
    ux, uy = math.cos(direction), math.sin(direction)
    fa = anchor.footprint()
    lo, hi = 0.0, math.hypot(*anchor.size_m[:2]) / 2 + math.hypot(*obj.size_m[:2]) / 2 + gap_m
    hi += 1e-3
    # The gap grows monotonically along a ray from the anchor's centre (both shapes are convex
    # and centrally symmetric), so bisection finds the distance; keep the outer bound.
    for _ in range(32):  # 0.3 m / 2**32: sub-nanometre
        mid = (lo + hi) / 2
        cand = obj.moved((ax + mid * ux, ay + mid * uy))
        if footprint_distance(cand.footprint(), fa) >= gap_m:
            hi = mid
        else:
            lo = mid
    return obj.moved((ax + hi * ux, ay + hi * uy))


def random_layout(
    n_objects: int,
    *,
    rng: int | np.random.Generator | None,
    gap_range_m: tuple[float, float] = (0.0, 0.03),
    target_label: str = "apple",
    labels: Sequence[str] | None = None,
    cluster_prob: float = 0.8,
    workspace_table_m: tuple[float, float, float, float] = DEFAULT_WORKSPACE_TABLE_M,
    random_camera: bool = True,
    camera_intrinsics: CameraIntrinsics | None = None,
    camera_standoff: str = "kinect",
    max_tries: int = 300,
) -> Scene:
    """A random cluttered table: ``n_objects`` objects (target included), never interpenetrating.

    Each object after the target is of a class drawn from ``labels`` (another one is drawn after
    25 failed placements), and is, with probability ``cluster_prob``, put next to an already
    placed object (the target in 40 % of those cases) at a gap drawn uniformly from
    ``gap_range_m`` (tight clutter), otherwise anywhere in the workspace at least
    ``gap_range_m[0]`` from every other object. Every footprint lies inside the workspace.

    Parameters
    ----------
    n_objects : int
        Total number of objects, ≥ 1.
    rng : int, Generator or None
        Seed or generator (``np.random.default_rng(rng)``).
    gap_range_m : (float, float)
        Gap between an object and the neighbour it is put next to, metres.
    target_label : str
        Class of the target.
    labels : sequence of str, optional
        Classes to draw the other objects from (default: every class of the catalogue but the
        target's).
    cluster_prob : float
        Probability of putting an object next to another one.
    workspace_table_m : (xmin, ymin, xmax, ymax)
    random_camera : bool
        Draw a realistic camera pose (0.7–1.1 m above the table, 35–65° below the horizontal,
        ±25° azimuth, seeing the whole workspace); else the default pose.
    camera_intrinsics : CameraIntrinsics, optional
        The camera the random pose must frame the scene with (default: the Kinect's ``sd``
        depth camera; the RealSense's narrower colour camera needs other poses).
    camera_standoff : {"kinect", "near"}
        ``"kinect"``: the pose above (the whole workspace in view); ``"near"``: 0.45-0.8 m
        above the table, framing the objects (:data:`CAMERA_STANDOFFS`). Neither this nor
        ``camera_intrinsics`` changes the objects drawn.
    max_tries : int
        Placement attempts per object before giving up.

    Returns
    -------
    Scene
        ``name="random"``; ``seed`` is ``rng`` when it is an int. Ids are in a random order; the
        target is ``scene.target``.

    Raises
    ------
    ConfigError
        If the objects do not fit in the workspace.
    """
    if n_objects < 1:
        raise ConfigError(f"n_objects must be at least 1, got {n_objects}")
    if not 0 <= gap_range_m[0] <= gap_range_m[1]:
        raise ConfigError(f"gap_range_m must be (min, max) with 0 <= min <= max, got {gap_range_m}")
    for lab in [target_label, *(labels or [])]:
        if lab not in CATALOGUE:
            raise ConfigError(f"unknown object class {lab!r}; known: {', '.join(CATALOGUE)}")
    seed = int(rng) if isinstance(rng, int | np.integer) else None
    gen = np.random.default_rng(rng)
    pool = list(labels) if labels else [k for k in CATALOGUE if k != target_label]
    x0, y0, x1, y1 = workspace_table_m

    def uniform_xy():
        return (float(gen.uniform(x0, x1)), float(gen.uniform(y0, y1)))

    placed: list[SceneObject] = []
    for k in range(n_objects):
        label = target_label
        for attempt in range(max_tries):
            # A class that does not fit where there is room left is replaced by another one.
            if k > 0 and attempt % 25 == 0:
                label = pool[int(gen.integers(len(pool)))]
            yaw = float(gen.uniform(-math.pi / 2, math.pi / 2))
            obj = _random_object(gen, label, k + 1, uniform_xy(), yaw)
            if placed and gen.uniform() < cluster_prob:
                anchor = (
                    placed[0] if gen.uniform() < 0.4 else placed[int(gen.integers(len(placed)))]
                )
                gap = float(gen.uniform(*gap_range_m))
                obj = _place_next_to(obj, anchor, float(gen.uniform(-math.pi, math.pi)), gap)
            if footprint_inside(obj.footprint(), workspace_table_m) and _clear(
                obj, placed, gap_range_m[0]
            ):
                placed.append(obj)
                break
        else:
            raise ConfigError(
                f"could not place {n_objects} objects without overlap in the workspace "
                f"{workspace_table_m} (placed {len(placed)}); ask for fewer objects"
            )
    order = gen.permutation(n_objects)
    objects = [replace(placed[j], id=int(i + 1)) for i, j in enumerate(order)]
    target_id = int(np.nonzero(order == 0)[0][0]) + 1
    if random_camera:
        intr = kinect.SD_INTRINSICS if camera_intrinsics is None else camera_intrinsics
        if camera_standoff == "kinect":
            corners, heights = _workspace_corners(workspace_table_m), (0.7, 1.1)
        elif camera_standoff == "near":
            corners, heights = _object_corners(objects), (0.45, 0.8)
        else:
            raise ConfigError(f"camera_standoff must be one of {CAMERA_STANDOFFS}")
        T_base_from_camera = _random_camera(
            gen, corners, intr, min_range_m=kinect.MIN_RANGE_M, height_range_m=heights
        )
    else:
        T_base_from_camera = camera_pose(DEFAULT_CAMERA_EYE_TABLE_M, DEFAULT_CAMERA_TARGET_TABLE_M)
    return Scene(
        name="random",
        seed=seed,
        objects=tuple(objects),
        target_id=target_id,
        T_base_from_table=T_BASE_FROM_TABLE,
        T_base_from_camera=T_base_from_camera,
        workspace_table_m=tuple(workspace_table_m),
    )
