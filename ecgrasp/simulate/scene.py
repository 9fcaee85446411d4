"""Records of a simulated tabletop scene: object classes, objects, their footprints, the scene.

Frames (all metres, radians):

- **base** (``base_link``): the robot base, Z up. The table top lies ``TABLE_TOP_Z_BASE_M``
  below its origin, so ``T_base_from_table`` is a pure translation along Z (not the identity).
- **table**: Z up = table normal, XY in the table top, X/Y parallel to the base X/Y, origin
  under the base origin. Object centres, yaws, footprints and the workspace are given here; since
  the axes are parallel the XY coordinates are the same in both frames, only Z differs.
- **camera**: the optical frame of the images (x right, y down, z forward).
  ``Scene.T_base_from_camera`` is the depth (IR) optical frame, the frame of the ``sd`` stream.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ecgrasp.simulate import kinect
from ecgrasp.transforms import invert_transform, make_transform

SHAPES = ("box", "cylinder", "sphere")

#: The table top is 4 cm below the robot base origin (the arm is mounted on a plate).
TABLE_TOP_Z_BASE_M = -0.04

#: Default manipulator workspace Wm in the table (= base XY) frame: xmin, ymin, xmax, ymax.
#: The paper's placements (-0.24, -0.49) m and (-0.12, -0.46) m lie inside it.
DEFAULT_WORKSPACE_TABLE_M = (-0.45, -0.70, 0.15, -0.30)

#: Default table top extent in the table frame (xmin, ymin, xmax, ymax); the robot stands at
#: its near edge (y = -0.15).
DEFAULT_TABLE_EXTENT_TABLE_M = (-0.80, -1.05, 0.50, -0.15)


@dataclass(frozen=True)
class ObjectClass:
    """A kind of real thing: its shape, typical size and plausible colours.

    Attributes
    ----------
    label : str
        Class label written in the ground truth (``"apple"``, ``"cereal_box"``, ...).
    shape : {"box", "cylinder", "sphere"}
    size_m : tuple of 3 float
        Typical (length, width, height); for cylinders and spheres length = width = diameter.
    colors_rgb : tuple of (r, g, b)
        Candidate surface albedos in [0, 1].
    coco_name : str or None
        The COCO category a detector trained on COCO would call it, or ``None`` (untrained).
    """

    label: str
    shape: str
    size_m: tuple[float, float, float]
    colors_rgb: tuple[tuple[float, float, float], ...]
    coco_name: str | None = None


#: Real household objects (sizes from common products, metres).
CATALOGUE: dict[str, ObjectClass] = {
    c.label: c
    for c in (
        ObjectClass(
            "apple",
            "sphere",
            (0.080, 0.080, 0.080),
            ((0.72, 0.08, 0.06), (0.55, 0.70, 0.12)),
            "apple",
        ),
        ObjectClass("orange", "sphere", (0.075, 0.075, 0.075), ((0.95, 0.50, 0.05),), "orange"),
        ObjectClass(
            "cup",
            "cylinder",
            (0.080, 0.080, 0.095),
            ((0.90, 0.90, 0.88), (0.15, 0.30, 0.70), (0.08, 0.08, 0.09)),
            "cup",
        ),
        ObjectClass(
            "can",
            "cylinder",
            (0.066, 0.066, 0.122),
            ((0.80, 0.05, 0.05), (0.75, 0.75, 0.78), (0.10, 0.25, 0.65)),
            None,
        ),
        ObjectClass(
            "bottle",
            "cylinder",
            (0.065, 0.065, 0.220),
            ((0.20, 0.55, 0.25), (0.85, 0.85, 0.90)),
            "bottle",
        ),
        ObjectClass(
            "beverage",
            "cylinder",
            (0.065, 0.065, 0.170),
            ((0.95, 0.80, 0.20), (0.90, 0.45, 0.10)),
            None,
        ),
        ObjectClass(
            "cereal_box",
            "box",
            (0.190, 0.070, 0.270),
            ((0.85, 0.65, 0.10), (0.60, 0.15, 0.15)),
            None,
        ),
        ObjectClass(
            "box",
            "box",
            (0.140, 0.070, 0.060),
            ((0.35, 0.55, 0.80), (0.70, 0.50, 0.30), (0.07, 0.07, 0.07)),
            None,
        ),
        ObjectClass(
            "bowl",
            "cylinder",
            (0.150, 0.150, 0.060),
            ((0.92, 0.92, 0.92), (0.80, 0.30, 0.20)),
            "bowl",
        ),
        ObjectClass(
            "book",
            "box",
            (0.210, 0.150, 0.030),
            ((0.20, 0.35, 0.60), (0.60, 0.10, 0.10)),
            "book",
        ),
    )
}

TABLE_COLOR_RGB = (0.62, 0.47, 0.32)  # light wood
FLOOR_COLOR_RGB = (0.35, 0.35, 0.37)


def wrap_half_pi(angle_rad: float) -> float:
    """An axis direction (period π) folded into (−π/2, π/2]."""
    a = math.fmod(float(angle_rad), math.pi)
    if a <= -math.pi / 2:
        a += math.pi
    elif a > math.pi / 2:
        a -= math.pi
    return a


@dataclass(frozen=True)
class Footprint:
    """The true footprint of an object on the table: its vertical projection.

    Attributes
    ----------
    kind : {"rect", "circle"}
    center_xy_m : tuple of 2 float
        Centre in the table frame, metres.
    yaw_rad : float
        Direction of the length axis in the table frame, in (−π/2, π/2]; 0 for circles.
    length_m, width_m : float
        Side lengths, ``length_m >= width_m``; a circle has both equal to its diameter.
    """

    kind: str
    center_xy_m: tuple[float, float]
    yaw_rad: float
    length_m: float
    width_m: float

    def corners_m(self) -> np.ndarray:
        """(4, 2) float64 corners of the envelope rectangle, counter-clockwise, table frame."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        hl, hw = self.length_m / 2, self.width_m / 2
        local = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])
        R = np.array([[c, -s], [s, c]])
        return local @ R.T + np.asarray(self.center_xy_m)

    @property
    def radius_m(self) -> float:
        """Radius of a circle footprint (half the diameter); for a rectangle half its width."""
        return self.width_m / 2


@dataclass(frozen=True)
class SceneObject:
    """One object standing on the table.

    Attributes
    ----------
    id : int
        ≥ 1; the value of its pixels in the instance mask.
    label : str
        Class label (a key of :data:`CATALOGUE`, e.g. ``"apple"``).
    shape : {"box", "cylinder", "sphere"}
    center_xy_table_m : tuple of 2 float
        Footprint centre in the table frame.
    yaw_rad : float
        Direction of the length axis, in (−π/2, π/2]; 0 for cylinders and spheres.
    size_m : tuple of 3 float
        (length, width, height), length ≥ width; diameter twice for cylinders and spheres.
    color_rgb : tuple of 3 float
        Surface albedo in [0, 1] (the infrared reflectivity is taken as its mean).
    """

    id: int
    label: str
    shape: str
    center_xy_table_m: tuple[float, float]
    yaw_rad: float
    size_m: tuple[float, float, float]
    color_rgb: tuple[float, float, float]

    def __post_init__(self) -> None:
        if self.shape not in SHAPES:
            raise ValueError(f"shape must be one of {SHAPES}, got {self.shape!r}")
        length, width, height = (float(v) for v in self.size_m)
        if min(length, width, height) <= 0:
            raise ValueError(f"object {self.id} has non-positive size {self.size_m}")
        yaw = float(self.yaw_rad)
        if self.shape != "box":
            width = length = max(length, width)
            yaw = 0.0
            if self.shape == "sphere":
                height = length
        elif width > length:
            length, width = width, length
            yaw += math.pi / 2
        object.__setattr__(self, "size_m", (length, width, height))
        object.__setattr__(self, "yaw_rad", wrap_half_pi(yaw))
        object.__setattr__(
            self, "center_xy_table_m", tuple(float(v) for v in self.center_xy_table_m)
        )
        object.__setattr__(self, "color_rgb", tuple(float(v) for v in self.color_rgb))

    @property
    def height_m(self) -> float:
        return self.size_m[2]

    @property
    def center_table_m(self) -> np.ndarray:
        """(3,) float64 centre of the object's 3-D box in the table frame (z = height / 2)."""
        x, y = self.center_xy_table_m
        return np.array([x, y, self.height_m / 2])

    def footprint(self) -> Footprint:
        """The true footprint (vertical projection) in the table frame."""
        kind = "rect" if self.shape == "box" else "circle"
        return Footprint(kind, self.center_xy_table_m, self.yaw_rad, self.size_m[0], self.size_m[1])

    def moved(self, center_xy_table_m: tuple[float, float], yaw_rad: float | None = None):
        """A copy standing somewhere else (e.g. where a planner put it)."""
        return replace(
            self,
            center_xy_table_m=tuple(center_xy_table_m),
            yaw_rad=self.yaw_rad if yaw_rad is None else yaw_rad,
        )


def look_at(eye_m: np.ndarray, target_m: np.ndarray) -> np.ndarray:
    """(4, 4) pose of an optical frame (x right, y down, z forward) at ``eye_m`` looking at
    ``target_m``, with the image's up direction along +Z of the frame the points are in."""
    eye = np.asarray(eye_m, dtype=np.float64)
    z = np.asarray(target_m, dtype=np.float64) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    nx = np.linalg.norm(x)
    if nx < 1e-9:
        raise ValueError("the camera cannot look straight down with look_at; tilt it a little")
    x /= nx
    y = np.cross(z, x)
    return make_transform(np.stack([x, y, z], axis=1), eye)


@dataclass(frozen=True, eq=False)
class Scene:
    """A table, a camera and the objects on the table; everything the renderer needs.

    Attributes
    ----------
    name : str
        Layout name (``"experiment3"``, ``"random"``, ...).
    seed : int or None
        Seed of a random layout.
    objects : tuple of SceneObject
        Ids 1..N in order.
    target_id : int
        Id of the object the robot must grasp.
    T_base_from_table : ndarray, (4, 4) float64
    T_base_from_camera : ndarray, (4, 4) float64
        Depth (IR) optical frame of the Kinect in the base frame.
    workspace_table_m : tuple of 4 float
        Manipulator workspace Wm (xmin, ymin, xmax, ymax) in the table frame.
    table_extent_table_m : tuple of 4 float
        Table top rectangle (xmin, ymin, xmax, ymax); beyond its edge is the floor.
    table_thickness_m, floor_z_table_m : float
        Table board thickness; floor height (negative, table frame).
    """

    name: str
    seed: int | None
    objects: tuple[SceneObject, ...]
    target_id: int
    T_base_from_table: np.ndarray
    T_base_from_camera: np.ndarray
    workspace_table_m: tuple[float, float, float, float] = DEFAULT_WORKSPACE_TABLE_M
    table_extent_table_m: tuple[float, float, float, float] = DEFAULT_TABLE_EXTENT_TABLE_M
    table_thickness_m: float = 0.03
    floor_z_table_m: float = -0.72
    table_color_rgb: tuple[float, float, float] = TABLE_COLOR_RGB
    floor_color_rgb: tuple[float, float, float] = FLOOR_COLOR_RGB
    extras: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("T_base_from_table", "T_base_from_camera"):
            T = np.array(getattr(self, name), dtype=np.float64)
            if T.shape != (4, 4):
                raise ValueError(f"{name} must be 4x4, got shape {T.shape}")
            T.setflags(write=False)
            object.__setattr__(self, name, T)
        object.__setattr__(self, "objects", tuple(self.objects))
        ids = [o.id for o in self.objects]
        if ids != list(range(1, len(ids) + 1)):
            raise ValueError(f"object ids must be 1..N in order, got {ids}")
        if self.target_id not in ids:
            raise ValueError(f"target_id {self.target_id} is not an object id {ids}")

    @property
    def target(self) -> SceneObject:
        return self.objects[self.target_id - 1]

    @property
    def target_label(self) -> str:
        return self.target.label

    @property
    def T_table_from_camera(self) -> np.ndarray:
        return invert_transform(self.T_base_from_table) @ self.T_base_from_camera

    def T_base_from_camera_for(self, resolution: str) -> np.ndarray:
        """Pose of the optical frame of the ``sd`` (IR) or ``qhd`` (colour) stream, or of the
        ``d435`` stream: a RealSense's colour camera put where the Kinect's IR camera is."""
        if resolution in ("d435", "d435_hd") or (
            kinect.optical_frame_for(resolution) == kinect.IR_OPTICAL_FRAME
        ):
            return self.T_base_from_camera.copy()
        return self.T_base_from_camera @ invert_transform(kinect.T_RGB_FROM_IR)

    @property
    def workspace_base_m(self) -> tuple[float, float, float, float]:
        """Workspace rectangle in base XY (the table axes are parallel to the base axes)."""
        dx, dy = self.T_base_from_table[0, 3], self.T_base_from_table[1, 3]
        x0, y0, x1, y1 = self.workspace_table_m
        return (x0 + dx, y0 + dy, x1 + dx, y1 + dy)

    @property
    def centers_table_m(self) -> np.ndarray:
        """(N, 3) float64 object box centres in the table frame (z = height / 2), id order."""
        return np.array([o.center_table_m for o in self.objects]).reshape(-1, 3)

    @property
    def centers_base_m(self) -> np.ndarray:
        """(N, 3) float64 object box centres in the base frame, id order."""
        c = self.centers_table_m
        return c @ self.T_base_from_table[:3, :3].T + self.T_base_from_table[:3, 3]

    def footprints(self) -> list[Footprint]:
        """True footprints of all objects, in id order."""
        return [o.footprint() for o in self.objects]

    def with_objects(self, objects: tuple[SceneObject, ...] | list[SceneObject]) -> Scene:
        """A copy with other objects (same ids), e.g. after a planner moved one."""
        return replace(self, objects=tuple(objects))
