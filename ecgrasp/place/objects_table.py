"""Building an objects table (interfaces item 4) from known footprints.

The planner reads the objects table of a ``fit-ellipses`` artifact. Tests and benchmarks build
the same table from ground truth (e.g. a simulated :class:`ecgrasp.simulate.Scene`): the envelope
rectangle Rs of each footprint (a circle of diameter D: its D × D square) and Rs's minimum
circumscribed ellipse, a = √2·l, b = √2·w.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np


def objects_table(
    *,
    ids: Sequence[int],
    labels: Sequence[str],
    centers_xy_table_m: np.ndarray,
    yaws_rad: Sequence[float],
    sizes_m: np.ndarray,
    sources: Sequence[str] | None = None,
    scores: Sequence[float] | None = None,
    T_base_from_table: np.ndarray | None = None,
    round_: Sequence[bool] | None = None,
) -> dict[str, np.ndarray]:
    """The columns of an objects table for boxes standing on the table.

    Parameters
    ----------
    ids, labels : sequences of length N
    centers_xy_table_m : ndarray, shape (N, 2)
        Footprint centres, table frame, metres.
    yaws_rad : sequence of N floats
        Direction of each footprint's length axis, table frame.
    sizes_m : ndarray, shape (N, 3)
        (length, width, height); length < width is fixed by swapping and turning by π/2.
    sources, scores : optional
        Default "detected" and NaN.
    T_base_from_table : ndarray (4, 4), optional
        Gives ``center_base_m`` (NaN without it).
    round_ : sequence of N bools, optional
        Which footprints are round (a cylinder or sphere: the gripper's width across it is its
        diameter at every yaw); adds the optional column ``round``.
    """
    n = len(ids)
    xy = np.asarray(centers_xy_table_m, dtype=np.float64).reshape(n, 2)
    size = np.asarray(sizes_m, dtype=np.float64).reshape(n, 3).copy()
    yaw = np.asarray(yaws_rad, dtype=np.float64).reshape(n).copy()
    swap = size[:, 1] > size[:, 0]
    size[swap, 0], size[swap, 1] = size[swap, 1], size[swap, 0].copy()
    yaw[swap] += np.pi / 2
    yaw = np.where(yaw > np.pi / 2, yaw - np.pi, yaw)
    yaw = np.where(yaw <= -np.pi / 2, yaw + np.pi, yaw)
    center = np.column_stack([xy, size[:, 2] / 2])
    if T_base_from_table is not None:
        T = np.asarray(T_base_from_table, dtype=np.float64)
        center_base = center @ T[:3, :3].T + T[:3, 3]
    else:
        center_base = np.full((n, 3), np.nan)
    hl, hw = size[:, 0] / 2, size[:, 1] / 2
    c, s = np.cos(yaw), np.sin(yaw)
    local = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=np.float64)
    corners = np.empty((n, 4, 2))
    for k, (sx, sy) in enumerate(local):
        u, v = sx * hl, sy * hw
        corners[:, k, 0] = xy[:, 0] + c * u - s * v
        corners[:, k, 1] = xy[:, 1] + s * u + c * v
    out = {
        "id": np.asarray(ids, dtype=np.int32).reshape(n),
        "label": np.asarray(list(labels), dtype=str).reshape(n),
        "source": np.asarray(list(sources) if sources is not None else ["detected"] * n, dtype=str),
        "score": (
            np.asarray(scores, dtype=np.float32)
            if scores is not None
            else np.full(n, np.nan, np.float32)
        ),
        "point_count": np.zeros(n, np.int32),
        "center_table_m": center,
        "center_base_m": center_base,
        "yaw_rad": yaw,
        "size_m": size,
        "corners_table_m": corners,
        "ellipse_center_m": xy.copy(),
        "ellipse_semi_axes_m": np.column_stack([np.sqrt(2.0) * hl, np.sqrt(2.0) * hw]),
        "ellipse_yaw_rad": yaw.copy(),
    }
    if round_ is not None:
        out["round"] = np.asarray(list(round_), dtype=bool).reshape(n)
    return out


def objects_table_from_scene(scene: Any) -> dict[str, np.ndarray]:
    """The ground-truth objects table of a simulated scene (duck-typed: ``scene.objects`` with
    ``id``, ``label``, ``center_xy_table_m``, ``yaw_rad``, ``size_m``; ``T_base_from_table``)."""
    objs: Iterable[Any] = list(scene.objects)
    return objects_table(
        ids=[o.id for o in objs],
        labels=[o.label for o in objs],
        centers_xy_table_m=np.array([o.center_xy_table_m for o in objs]).reshape(-1, 2),
        yaws_rad=[o.yaw_rad for o in objs],
        sizes_m=np.array([o.size_m for o in objs]).reshape(-1, 3),
        T_base_from_table=getattr(scene, "T_base_from_table", None),
        round_=[getattr(o, "shape", "box") != "box" for o in objs],
    )
