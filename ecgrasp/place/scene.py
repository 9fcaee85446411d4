"""The objects of one frame as the planner moves them (:class:`SceneState`), read from the columns
of an objects table (:func:`scene_from_table`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np

from ecgrasp.field.ellipse import Ellipse
from ecgrasp.place.gripper import Boxes, Grasp, GripperParams, grasps_of


@dataclass
class SceneState:
    """The objects of one frame, as the planner moves them.

    Arrays are indexed by row of the objects table; ``ellipses[i]`` is the footprint of row i at
    its current pose, ``centers_table_m[i]`` its 3-D box centre (table frame).
    """

    ids: np.ndarray
    labels: list[str]
    sources: list[str]
    scores: np.ndarray
    centers_table_m: np.ndarray
    yaws_rad: np.ndarray
    sizes_m: np.ndarray
    ellipses: list[Ellipse]
    round_: np.ndarray | None = None  # (N,) bool: round footprint (diameter at every yaw)

    @property
    def heights_m(self) -> np.ndarray:
        return self.sizes_m[:, 2]

    def xy(self) -> np.ndarray:
        return np.array([e.center_m for e in self.ellipses]).reshape(-1, 2)

    def is_round(self, row: int) -> bool:
        return bool(self.round_ is not None and self.round_[row])

    def boxes(self) -> Boxes:
        """The objects' 3-D boxes at their current poses, for the gripper's sweep."""
        return Boxes(
            self.centers_table_m[:, :2].copy(),
            self.yaws_rad.copy(),
            self.sizes_m[:, :2] / 2,
            self.sizes_m[:, 2].copy(),
        )

    def grasps(self, row: int, gripper: GripperParams) -> tuple[list[Grasp], float]:
        """Every grasp of ``row`` at its current pose, and its narrowest width."""
        return grasps_of(
            row,
            center_xy_m=self.centers_table_m[row, :2],
            yaw_rad=float(self.yaws_rad[row]),
            size_m=self.sizes_m[row],
            round_=self.is_round(row),
            gripper=gripper,
        )


_REQUIRED = (
    "id",
    "label",
    "source",
    "score",
    "center_table_m",
    "yaw_rad",
    "size_m",
    "ellipse_center_m",
    "ellipse_semi_axes_m",
    "ellipse_yaw_rad",
)


def scene_from_table(objects: Mapping[str, np.ndarray]) -> SceneState:
    """A :class:`SceneState` from the columns of an objects table (interfaces item 4).

    Raises ValueError naming a missing or malformed column.
    """
    missing = [c for c in _REQUIRED if c not in objects]
    if missing:
        raise ValueError(f"objects table lacks column(s) {', '.join(missing)}")
    n = len(objects["id"])
    shapes = {
        "center_table_m": (n, 3),
        "size_m": (n, 3),
        "ellipse_center_m": (n, 2),
        "ellipse_semi_axes_m": (n, 2),
    }
    for c in _REQUIRED:
        arr = np.asarray(objects[c])
        want = shapes.get(c, (n,))
        if arr.shape != want and not (n == 0 and arr.size == 0):
            raise ValueError(f"objects column {c} has shape {arr.shape}, expected {want}")
    ids = np.asarray(objects["id"], dtype=np.int64).reshape(n)
    round_ = None
    if "round" in objects:
        round_ = np.asarray(objects["round"], dtype=bool).reshape(n)
    if len(set(ids.tolist())) != n:
        raise ValueError("objects table has duplicate ids")
    centers = np.asarray(objects["center_table_m"], dtype=np.float64).reshape(n, 3)
    semi = np.asarray(objects["ellipse_semi_axes_m"], dtype=np.float64).reshape(n, 2)
    ec = np.asarray(objects["ellipse_center_m"], dtype=np.float64).reshape(n, 2)
    eyaw = np.asarray(objects["ellipse_yaw_rad"], dtype=np.float64).reshape(n)
    ellipses = []
    for i in range(n):
        a, b = semi[i]
        if not (np.isfinite(a) and np.isfinite(b) and a > 0 and b > 0):
            raise ValueError(f"object {ids[i]} has invalid ellipse semi-axes ({a}, {b})")
        if b > a:
            a, b, ey = b, a, eyaw[i] + np.pi / 2
        else:
            ey = eyaw[i]
        ellipses.append(Ellipse((float(ec[i, 0]), float(ec[i, 1])), (float(a), float(b)), ey))
    return SceneState(
        ids=ids,
        labels=[str(s) for s in np.asarray(objects["label"]).reshape(n)],
        sources=[str(s) for s in np.asarray(objects["source"]).reshape(n)],
        scores=np.asarray(objects["score"], dtype=np.float64).reshape(n),
        centers_table_m=centers.copy(),
        yaws_rad=np.asarray(objects["yaw_rad"], dtype=np.float64).reshape(n).copy(),
        sizes_m=np.asarray(objects["size_m"], dtype=np.float64).reshape(n, 3),
        ellipses=ellipses,
        round_=round_,
    )


def copy_scene(scene: SceneState) -> SceneState:
    """A copy of ``scene`` whose poses (centres, yaws, ellipses) may change apart from it."""
    return replace(
        scene,
        centers_table_m=scene.centers_table_m.copy(),
        yaws_rad=scene.yaws_rad.copy(),
        ellipses=list(scene.ellipses),
    )


def object_name(scene: SceneState, row: int) -> str:
    """``object <id> (<label>)``, as the plan's reasons name an object."""
    return f"object {int(scene.ids[row])} ({scene.labels[row]})"
