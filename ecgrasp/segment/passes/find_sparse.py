"""Objects whose depth is too sparse and noisy to link pixel by pixel, found on a grid of
cells."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecgrasp.segment.context import FrameContext
from ecgrasp.segment.passes.thresholds import thresholds

#: the most cells the grid may have (50 m x 50 m of 1 cm cells: readings far off any table, a
#: wrong plane); a larger one is not binned (its counts alone would take 200 MB) and finds none
_MAX_GRID_CELLS = 25_000_000


def _grid_span(
    xl: np.ndarray, yl: np.ndarray, xt: np.ndarray, yt: np.ndarray, cell_m: float
) -> tuple[float, float, int, int]:
    """The ``cell_m`` grid over the leftover (``xl``, ``yl``) and the taken (``xt``, ``yt``)
    points, table-frame metres (the taken ones may be empty): its corner ``x0, y0`` (metres)
    and its size ``nx, ny`` (cells)."""
    # the grid spans the leftover and the taken points (extremes of each, no concatenation)
    x_lo, x_hi, y_lo, y_hi = xl.min(), xl.max(), yl.min(), yl.max()
    if len(xt):
        x_lo, x_hi = np.minimum(x_lo, xt.min()), np.maximum(x_hi, xt.max())
        y_lo, y_hi = np.minimum(y_lo, yt.min()), np.maximum(y_hi, yt.max())
    x0, y0 = float(x_lo), float(y_lo)
    nx = int((x_hi - x0) / cell_m) + 1
    ny = int((y_hi - y0) / cell_m) + 1
    return x0, y0, nx, ny


def _busy_cells(
    xt: np.ndarray,
    yt: np.ndarray,
    x0: float,
    y0: float,
    shape: tuple[int, int],
    *,
    cell_m: float,
    min_taken_cell_points: int,
) -> np.ndarray:
    """(ny, nx) uint8: 1 on the cells of the grid (corner ``x0, y0``, metres) holding at least
    ``min_taken_cell_points`` of the found objects' points (``xt``, ``yt``, table frame,
    metres), and on their 8 neighbours."""
    import cv2

    ny, nx = shape
    busy = np.zeros((ny, nx), dtype=np.uint8)
    if len(xt):
        ti = ((xt - x0) / cell_m).astype(np.int64)
        tj = ((yt - y0) / cell_m).astype(np.int64)
        # a cell is busy with at least ``min_taken_cell_points`` points of found objects: a
        # stray pixel of the dark object linked to its neighbour does not block it
        taken_counts = np.bincount(tj * nx + ti, minlength=nx * ny).reshape(ny, nx)
        busy[taken_counts >= min_taken_cell_points] = 1
        busy = cv2.dilate(busy, np.ones((3, 3), np.uint8))
    return busy


def _new_objects(
    comp: np.ndarray,
    k: int,
    cell: np.ndarray,
    z_left: np.ndarray,
    busy: np.ndarray,
    *,
    min_points: int,
    min_median_height_m: float,
    max_busy_share: float,
    touching_points_factor: float,
) -> np.ndarray:
    """(k,) bool: the groups of cells (``comp``, (ny, nx) int32 labels 0..k-1, 0 = none) that
    are new objects; ``cell`` (N,) int64 is each leftover point's flat cell, ``z_left`` (N,)
    its height above the table, metres, ``busy`` the cells of the objects found."""
    # most of the points well above the table: the leftovers also hold the table's noise and
    # low clutter, which a real object's sparse returns are not
    point_comp = comp.ravel()[cell]
    high = z_left >= min_median_height_m
    high_per = np.bincount(point_comp, weights=high.astype(np.float64), minlength=k)
    # points per group (the sum of its cells' counts)
    all_per = np.bincount(point_comp, minlength=k)
    # ... none of them in the cells of the objects found or next to them, or, for a group of
    # touching_points_factor x min_points or more, at most max_busy_share: the leftovers of
    # a found object (its fringe) lie there all but whole, and the rest of a sparse object
    # the first pass found part of is small; a dark object standing a centimetre from
    # another touches them along one side (1-2 % of its points in the simulated Kinect v2
    # scenes; with the colour camera's finer pixels its group reaches them more often)
    busy_per = np.bincount(point_comp, weights=busy.ravel()[cell], minlength=k)
    apart = (busy_per == 0) | (
        (busy_per <= max_busy_share * all_per) & (all_per >= touching_points_factor * min_points)
    )
    good = (all_per >= min_points) & apart & (high_per >= 0.5 * np.maximum(all_per, 1))
    good[0] = False
    return good


def sparse_clusters(
    points_table: np.ndarray,
    leftover: np.ndarray,
    taken: np.ndarray,
    *,
    cell_m: float,
    min_points: int,
    min_cell_points: int = 2,
    min_median_height_m: float = 0.02,
    min_taken_cell_points: int = 2,
    max_busy_share: float = 0.1,
    touching_points_factor: float = 2.0,
) -> tuple[np.ndarray, int]:
    """Second pass for objects whose depth is too sparse and noisy to link pixel by pixel.

    A dark object seen by a time-of-flight camera returns few, noisy readings: its pixels do
    not touch each other on the image grid and the first pass shreds it into specks. Here the
    pixels left over are binned on a ``cell_m`` grid in the table plane; cells with at least
    ``min_cell_points`` points (the table's own noise above the height threshold is far
    sparser) are grouped 8-connected, and a group of at least ``min_points`` points, half of
    them at least ``min_median_height_m`` high, with none of them in the cells of an object
    already found or next to them, or at most ``max_busy_share`` of them for a group of
    ``touching_points_factor`` x ``min_points`` points or more (a found object's fringe lies
    there all but whole), is a new object.

    Parameters
    ----------
    points_table : ndarray, (H, W, 3) float
        Organized cloud in the table frame, metres.
    leftover, taken : ndarray, (H, W) bool
        Pass-through pixels no object took; the pixels of the objects already found.

    Returns
    -------
    labels, k : ndarray, (H, W) int32, and int
        New objects 1..k on the leftover pixels (0 elsewhere), and k.
    """
    import cv2

    h, w = leftover.shape
    out = np.zeros((h, w), dtype=np.int32)
    idx = np.flatnonzero(leftover.ravel())
    if len(idx) < min_points:
        return out, 0
    x = points_table[..., 0].ravel()
    y = points_table[..., 1].ravel()
    z = points_table[..., 2].ravel()
    tk = np.flatnonzero(taken.ravel())
    xl, yl = x[idx], y[idx]
    xt, yt = x[tk], y[tk]
    x0, y0, nx, ny = _grid_span(xl, yl, xt, yt, cell_m)
    ci = ((xl - x0) / cell_m).astype(np.int64)
    cj = ((yl - y0) / cell_m).astype(np.int64)
    if nx * ny > _MAX_GRID_CELLS:
        return out, 0
    cell = cj * nx + ci
    counts = np.bincount(cell, minlength=nx * ny).reshape(ny, nx)
    occ = (counts >= min_cell_points).astype(np.uint8)
    busy = _busy_cells(
        xt, yt, x0, y0, (ny, nx), cell_m=cell_m, min_taken_cell_points=min_taken_cell_points
    )
    k, comp = cv2.connectedComponents(occ, connectivity=8, ltype=cv2.CV_32S)
    if k <= 1:
        return out, 0
    good = _new_objects(
        comp,
        k,
        cell,
        z[idx],
        busy,
        min_points=min_points,
        min_median_height_m=min_median_height_m,
        max_busy_share=max_busy_share,
        touching_points_factor=touching_points_factor,
    )
    lut = np.zeros(k, dtype=np.int32)
    lut[good] = np.arange(1, int(good.sum()) + 1, dtype=np.int32)
    out.ravel()[idx] = lut[comp.ravel()[cell]]
    return out, int(good.sum())


@dataclass(frozen=True)
class Params:
    """``cell_m``: the grid's cell; ``min_points``: the size filter's smallest object; the
    cells' and the heights' thresholds are :func:`sparse_clusters`' defaults."""

    cell_m: float
    min_points: int
    min_cell_points: int = 2
    min_median_height_m: float = 0.02
    min_taken_cell_points: int = 2
    max_busy_share: float = 0.1
    touching_points_factor: float = 2.0
    #: one line of meaning per threshold with a default (`ecgrasp config`, [segment.<name>])
    meanings: ClassVar[dict[str, str]] = {
        "min_cell_points": (
            "the leftover points a grid cell must hold to join a group of cells (points)"
        ),
        "min_median_height_m": (
            "the height above the table that half of a new object's points must reach (m)"
        ),
        "min_taken_cell_points": (
            "the found objects' points that bar a cell and its 8 neighbours to new objects (points)"
        ),
        "max_busy_share": (
            "the most share of a new object's points that may lie in barred cells (share, 0-1)"
        ),
        "touching_points_factor": (
            "a new object with points in barred cells has this many times min_points or more (x)"
        ),
    }
    name: ClassVar[str] = "sparse"

    def run(
        self, objects: np.ndarray, free: np.ndarray, frame: FrameContext
    ) -> tuple[np.ndarray, int]:
        return sparse_clusters(
            frame.points_table_m,
            free,
            objects > 0,
            **thresholds(self),
        )
