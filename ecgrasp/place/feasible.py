"""Which centres are valid placements, for the searches: :func:`feasible_mask` on a grid,
:func:`feasible_points` at scattered centres (the constraints of :mod:`ecgrasp.place.constraints`).

Both test 144 directions: a circumscribed 144-gon of the Minkowski sum of the moved ellipse and
each obstacle, so they may reject a centre up to ~2.4e-4·(a_m + a_r) inside the true free space
(< 0.1 mm here) but never accept an overlapping one; anything they accept
:func:`~ecgrasp.place.constraints.check_placement` accepts too (its 720 directions include these
144).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ecgrasp.field.ellipse import Ellipse
from ecgrasp.place.workspace_polygon import ellipses_inside, grid_inside

if TYPE_CHECKING:
    from ecgrasp.place.constraints import PlacementConstraints

_MASK_DIRECTIONS = 144


def _directions(k: int) -> np.ndarray:
    t = 2 * np.pi * np.arange(k) / k
    return np.stack([np.cos(t), np.sin(t)], axis=-1)


@dataclass(frozen=True)
class PreparedObstacles:
    """The other footprints as seen by one moved shape at one yaw (for :func:`feasible_mask`).

    ``G[j, k]`` = h_m(d_k) + h_j(d_k) + clearance for the 144 mask directions d_k: centre p is
    blocked by obstacle j iff d_k·(p − c_j) < G[j, k] for every k.
    """

    semi_axes_m: tuple[float, float]
    yaw_rad: float
    constraints: PlacementConstraints
    centers_m: np.ndarray  # (J, 2)
    G: np.ndarray  # (J, K)
    reach_m: np.ndarray  # (J,) max_k G[j, k]
    half_extents_m: tuple[float, float] = (0.0, 0.0)  # of the moved ellipse at yaw_rad


def prepare_obstacles(
    *,
    semi_axes_m: tuple[float, float],
    yaw_rad: float,
    others: Sequence[Ellipse],
    constraints: PlacementConstraints,
) -> PreparedObstacles:
    """Precompute the support sums of the moved shape and every other footprint."""
    dirs = _directions(_MASK_DIRECTIONS)
    moved = Ellipse((0.0, 0.0), semi_axes_m, yaw_rad)
    h_moved = moved.support(dirs)
    others = [*others, *constraints.keep_out]  # constraint 4: obstacles of the mask alike
    if others:
        G = np.stack([h_moved + e.support(dirs) for e in others]) + constraints.clearance_m
        centers = np.array([e.center_m for e in others], dtype=np.float64)
    else:
        G = np.zeros((0, _MASK_DIRECTIONS))
        centers = np.zeros((0, 2))
    return PreparedObstacles(
        tuple(semi_axes_m),
        float(yaw_rad),
        constraints,
        centers,
        G,
        G.max(axis=1, initial=0.0),
        moved.half_extents(),
    )


_DIRS = _directions(_MASK_DIRECTIONS)
_COS, _SIN = _DIRS[:, 0], _DIRS[:, 1]
_POS = np.flatnonzero(_COS > 1e-12)
_NEG = np.flatnonzero(_COS < -1e-12)
_ZERO = np.flatnonzero(np.abs(_COS) <= 1e-12)


def _row_intervals(G: np.ndarray, qy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Blocked x-interval (lo, hi) relative to the obstacle centre for rows at offsets ``qy``.

    ``G`` (..., K), ``qy`` (..., R) → lo, hi (..., R); lo ≥ hi means the row is free. For
    cos_k > 0 the half-plane d_k·q < G_k bounds q_x from above, for cos_k < 0 from below.
    """
    qy3 = qy[..., :, None]
    Gp, Gn, Gz = G[..., None, _POS], G[..., None, _NEG], G[..., None, _ZERO]
    hi = np.min((Gp - _SIN[_POS] * qy3) / _COS[_POS], axis=-1)
    lo = np.max((Gn - _SIN[_NEG] * qy3) / _COS[_NEG], axis=-1)
    row_ok = np.all(_SIN[_ZERO] * qy3 < Gz, axis=-1)
    return lo, np.where(row_ok, hi, -np.inf)


def feasible_mask(
    xs: np.ndarray,
    ys: np.ndarray,
    *,
    semi_axes_m: tuple[float, float] | None = None,
    yaw_rad: float | None = None,
    others: Sequence[Ellipse] = (),
    constraints: PlacementConstraints | None = None,
    prepared: PreparedObstacles | None = None,
) -> np.ndarray:
    """Which centres of the tensor grid ys × xs are valid placements (conservative, see above).

    Parameters
    ----------
    xs, ys : ndarray, shape (nx,), (ny,)
        Increasing cell-centre coordinates, table frame, metres.
    semi_axes_m, yaw_rad
        The moved object's ellipse shape and its placement yaw.
    others : sequence of Ellipse
        Every other footprint (target included).
    constraints : PlacementConstraints
    prepared : PreparedObstacles, optional
        :func:`prepare_obstacles` of the above (then they may be omitted); faster when the same
        obstacles are tested on many grids.

    Returns
    -------
    ndarray of bool, shape (ny, nx)
    """
    if prepared is None:
        if semi_axes_m is None or yaw_rad is None or constraints is None:
            raise ValueError("feasible_mask needs semi_axes_m, yaw_rad and constraints")
        prepared = prepare_obstacles(
            semi_axes_m=semi_axes_m, yaw_rad=yaw_rad, others=others, constraints=constraints
        )
    xs = np.asarray(xs, dtype=np.float64)
    ys = np.asarray(ys, dtype=np.float64)
    mask = _mask_in_rectangle(xs, ys, prepared)
    poly = prepared.constraints.polygon()
    if poly is not None and mask.any():
        # last: only the cells every other constraint leaves are measured against its edges
        mask = grid_inside(
            xs,
            ys,
            semi_axes_m=prepared.semi_axes_m,
            yaw_rad=prepared.yaw_rad,
            polygon_m=poly,
            slack_m=prepared.constraints.workspace_polygon_slack_m,
            candidates=mask,
        )
    return mask


def _mask_in_rectangle(xs: np.ndarray, ys: np.ndarray, prepared: PreparedObstacles) -> np.ndarray:
    """:func:`feasible_mask` without the workspace polygon."""
    c = prepared.constraints
    xmin, ymin, xmax, ymax = c.workspace_table_m
    ex, ey = prepared.half_extents_m
    okx = (xs >= xmin + ex) & (xs <= xmax - ex)
    oky = (ys >= ymin + ey) & (ys <= ymax - ey)
    mask = oky[:, None] & okx[None, :]
    if not mask.any():
        return mask
    # Dt disc around the target.
    tx, ty = c.target_center_m
    dx2 = (xs - tx) ** 2
    dy2 = (ys - ty) ** 2
    rows = np.nonzero(dy2 < c.dt_m**2)[0]
    if rows.size:
        mask[rows] &= (dx2[None, :] + dy2[rows, None]) >= c.dt_m**2
    if len(prepared.centers_m) == 0:
        return mask
    # Obstacles that can reach the grid at all.
    cx, cy = prepared.centers_m[:, 0], prepared.centers_m[:, 1]
    r = prepared.reach_m
    live = (cx + r > xs[0]) & (cx - r < xs[-1]) & (cy + r > ys[0]) & (cy - r < ys[-1])
    idx = np.flatnonzero(live)
    if idx.size == 0:
        return mask
    if len(xs) * len(ys) <= 4096:
        # Small grid (refinement windows): every obstacle at once.
        lo, hi = _row_intervals(prepared.G[idx], ys[None, :] - cy[idx, None])  # (J, R)
        lo += cx[idx, None]
        hi += cx[idx, None]
        blocked = (xs[None, None, :] > lo[..., None]) & (xs[None, None, :] < hi[..., None])
        mask &= ~blocked.any(axis=0)
        return mask
    for j in idx:
        qy = ys - cy[j]
        band = np.nonzero(np.abs(qy) < r[j])[0]
        if band.size == 0:
            continue
        lo, hi = _row_intervals(prepared.G[j], qy[band])
        lo, hi = lo + cx[j], hi + cx[j]
        keep = lo < hi
        if not keep.any():
            continue
        band, lo, hi = band[keep], lo[keep], hi[keep]
        c0, c1 = np.searchsorted(xs, [lo.min(), hi.max()])
        xc = xs[c0:c1]
        if xc.size == 0:
            continue
        r0, r1 = band[0], band[-1] + 1
        inside = (xc[None, :] > lo[:, None]) & (xc[None, :] < hi[:, None])
        if r1 - r0 == band.size:
            mask[r0:r1, c0:c1] &= ~inside
        else:
            mask[band, c0:c1] &= ~inside
    return mask


def feasible_points(
    points_m: np.ndarray,
    *,
    semi_axes_m: tuple[float, float],
    yaw_rad: float,
    others: Sequence[Ellipse],
    constraints: PlacementConstraints,
) -> tuple[np.ndarray, np.ndarray]:
    """The same test as :func:`feasible_mask` at scattered centres.

    Returns
    -------
    ok : ndarray of bool, shape (N,)
    clearance_m : ndarray of float64, shape (N,)
        Lower bound of the smallest gap to another footprint or keep-out (inf when none).
    """
    p = np.asarray(points_m, dtype=np.float64).reshape(-1, 2)
    moved = Ellipse((0.0, 0.0), semi_axes_m, yaw_rad)
    xmin, ymin, xmax, ymax = constraints.workspace_table_m
    ex, ey = moved.half_extents()
    ok = (p[:, 0] >= xmin + ex) & (p[:, 0] <= xmax - ex)
    ok &= (p[:, 1] >= ymin + ey) & (p[:, 1] <= ymax - ey)
    poly = constraints.polygon()
    if poly is not None and ok.any():
        idx = np.flatnonzero(ok)
        ok[idx] = ellipses_inside(
            p[idx],
            semi_axes_m=semi_axes_m,
            yaw_rad=yaw_rad,
            polygon_m=poly,
            slack_m=constraints.workspace_polygon_slack_m,
        )
    t = np.asarray(constraints.target_center_m)
    ok &= np.sum((p - t) ** 2, axis=1) >= constraints.dt_m**2
    dirs = _directions(_MASK_DIRECTIONS)
    h_moved = moved.support(dirs)
    clearance = np.full(len(p), np.inf)
    for e in [*others, *constraints.keep_out]:
        G = h_moved + e.support(dirs)
        gap = ((p - e.center) @ dirs.T - G[None, :]).max(axis=1)
        clearance = np.minimum(clearance, gap)
    ok &= clearance >= constraints.clearance_m
    return ok, clearance
