"""Tiny seeded scenes for the placement tests (objects tables built from known footprints)."""

from __future__ import annotations

import numpy as np

from ecgrasp.place.objects_table import objects_table

WS = (-0.5, -0.5, 0.5, 0.5)


def table(rows, **kw):
    """rows: (id, label, x, y, yaw, length, width, height)."""
    rows = list(rows)
    return objects_table(
        ids=[r[0] for r in rows],
        labels=[r[1] for r in rows],
        centers_xy_table_m=np.array([[r[2], r[3]] for r in rows]).reshape(-1, 2),
        yaws_rad=[r[4] for r in rows],
        sizes_m=np.array([[r[5], r[6], r[7]] for r in rows]).reshape(-1, 3),
        **kw,
    )


def cluttered(seed: int, n: int = 6):
    """A simulated random cluttered table (the simulator's generator, ground-truth footprints).

    Returns (objects table, workspace, scene); the target is the apple.
    """
    from ecgrasp.place.objects_table import objects_table_from_scene
    from ecgrasp.simulate import random_layout

    scene = random_layout(n, rng=seed, random_camera=False)
    return objects_table_from_scene(scene), scene.workspace_table_m, scene
