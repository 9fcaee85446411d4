"""The placement search shared by every method: the minimum of a field over the valid centres.

A method (:mod:`ecgrasp.place.methods`) builds the fields of one stage and hands them here:
:func:`search_field_minimum` takes the grid minimum of the resultant over the centres the
constraints allow (:mod:`ecgrasp.place.constraints`), relaxing the clearance ring by ring when
none is allowed, refines it continuously (:func:`refine`), and breaks ties by distance
(:func:`tie_pick`). What a method sees is a :class:`StageContext`; what it returns a
:class:`Proposal`. Nothing here knows which method asked, so the methods and the search no
longer import each other.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ecgrasp.field.potential import (
    Grid,
    ObjectField,
    attractive_rho_sq_bound,
    resultant_at,
    resultant_on_axes,
)
from ecgrasp.place.constraints import (
    PlacementConstraints,
    PreparedObstacles,
    feasible_mask,
    prepare_obstacles,
)
from ecgrasp.place.gripper import wrap_half_pi

if TYPE_CHECKING:
    from ecgrasp.place.planner import PlannerParams, SceneState


@dataclass(frozen=True)
class StageContext:
    """What a placement method sees at one stage."""

    grasped: int  # row of the current grasped object
    others: list[int]  # rows of every other object (target included)
    target: int
    scene: SceneState
    d_cg_m: float
    constraints: PlacementConstraints
    params: PlannerParams
    yaws_rad: list[float]  # candidate placement yaws, the current one first
    grid: Grid
    rng: np.random.Generator


@dataclass(frozen=True)
class Proposal:
    """A method's proposed placement: centre (table frame), yaw, and its objective value."""

    center_m: tuple[float, float]
    yaw_rad: float
    field_value: float
    fields: list[ObjectField] | None = None


def tie_pick(values: np.ndarray, dist2: np.ndarray, *, rel_tol: float = 1e-6) -> int:
    """Index of the minimum of ``values`` (inf = invalid); among equal minima (within
    ``rel_tol``·(1 + |min|)) the closest (smallest ``dist2``)."""
    vmin = float(values.min())
    tol = rel_tol * (1.0 + abs(vmin))
    cand = np.flatnonzero(values <= vmin + tol)
    return int(cand[np.argmin(dist2[cand])])


def _masked_min(
    fields: Sequence[ObjectField],
    xs: np.ndarray,
    ys: np.ndarray,
    mask: np.ndarray,
    origin: np.ndarray,
    dtype=np.float64,
    rel_tol: float = 1e-6,
) -> tuple[float, np.ndarray] | None:
    if not mask.any():
        return None
    F = resultant_on_axes(fields, xs, ys, dtype=dtype)
    F = np.where(mask, F, np.inf)
    d2 = (ys[:, None] - origin[1]) ** 2 + (xs[None, :] - origin[0]) ** 2
    k = tie_pick(F.ravel(), d2.ravel(), rel_tol=rel_tol)
    iy, ix = np.unravel_index(k, F.shape)
    return float(F[iy, ix]), np.array([xs[ix], ys[iy]])


def refine(
    fields: Sequence[ObjectField],
    start_m: np.ndarray,
    step_m: float,
    *,
    prepared: PreparedObstacles,
    origin_m: np.ndarray,
    tol_m: float = 1e-4,
) -> tuple[float, np.ndarray] | None:
    """Refine a grid minimum continuously: nested local grids, each 8× finer, down to ``tol_m``.

    Each local grid spans ±2 steps of the previous level around the current best valid centre
    (re-centred on each better point: a pattern search), with the same closed-form field and
    the same constraint test as the search, so the result no longer depends on the search grid.
    None if no valid centre is found near ``start_m``.
    """
    best = np.asarray(start_m, dtype=np.float64)
    start_ok = feasible_mask(best[:1], best[1:], prepared=prepared)[0, 0]
    # A start cell flagged by the relaxed search mask may itself be invalid: then any valid
    # point of the first window is better.
    best_val = float(resultant_at(fields, best)) if start_ok else np.inf
    h = float(step_m)
    n = 16  # ±16 cells of h/8 = ±2 h
    while h > tol_m:
        s = h / 8.0
        offs = s * np.arange(-n, n + 1)
        for _ in range(40):  # walk (re-centre) until the window's best is its centre
            xs, ys = best[0] + offs, best[1] + offs
            mask = feasible_mask(xs, ys, prepared=prepared)
            # Equal minima are told apart on the search grid; here only exact ties count.
            r = _masked_min(fields, xs, ys, mask, origin_m, rel_tol=1e-13)
            if r is None:
                break
            val, p = r
            if val < best_val and not np.array_equal(p, best):
                best_val, best = val, p
            else:
                break
        h = s
        if not np.isfinite(best_val):
            return None
    return best_val, best


def _candidate_cells(
    F: np.ndarray, xs: np.ndarray, ys: np.ndarray, origin: np.ndarray, k: int
) -> list[tuple[float, np.ndarray]]:
    """The grid minimum (ties: closest to ``origin``) and up to k − 1 other local minima of the
    valid cells whose value is within 5 % of it (candidates for refinement)."""
    flat = F.ravel()
    if not np.isfinite(flat).any():
        return []
    d2 = (xs[None, :] - origin[0]) ** 2 + (ys[:, None] - origin[1]) ** 2
    j0 = tie_pick(flat, d2.ravel())
    vmin = float(flat[j0])
    iy0, ix0 = np.unravel_index(j0, F.shape)
    out = [(vmin, np.array([xs[ix0], ys[iy0]]))]
    if k <= 1:
        return out
    thr = vmin + 0.05 * (1.0 + abs(vmin))
    near = np.flatnonzero(flat <= thr)
    if near.size > 20000:  # a flat plateau: the tie rule already chose
        return out
    iy, ix = np.unravel_index(near, F.shape)
    P = np.pad(F, 1, constant_values=np.inf)
    v = F[iy, ix]
    is_min = np.ones(near.size, bool)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dy or dx:
                is_min &= v <= P[iy + 1 + dy, ix + 1 + dx]
    order = np.argsort(v[is_min], kind="stable")
    cy, cx = iy[is_min][order], ix[is_min][order]
    sep2 = 9.0
    for a, b in zip(cy, cx, strict=True):
        if len(out) >= k:
            break
        p = np.array([xs[b], ys[a]])
        h = xs[1] - xs[0] if len(xs) > 1 else 1.0
        if all(np.sum((p - q) ** 2) > sep2 * h * h for _, q in out):
            out.append((float(F[a, b]), p))
    return out


def _relaxed(c: PlacementConstraints, r: float) -> PlacementConstraints:
    """The constraints loosened by r: every centre within r of a valid one passes."""
    xmin, ymin, xmax, ymax = c.workspace_table_m
    return PlacementConstraints(
        (xmin - r, ymin - r, xmax + r, ymax + r),
        c.target_center_m,
        c.dt_m - r,
        c.clearance_m - r,
        c.workspace_polygon_table_m,
        c.workspace_polygon_slack_m + r,
        c.keep_out,
        c.keep_out_names,
    )


def search_field_minimum(
    fields: Sequence[ObjectField],
    ctx: StageContext,
    *,
    refine_result: bool = True,
    n_candidates: int = 3,
) -> Proposal | None:
    """Minimum of the resultant field over the valid centres of ``ctx.grid``, for every candidate
    yaw; among equal minima the closest to the object (then the smallest turn); refined.

    Speed (exact, not a heuristic): F_res ≥ F_at, so with U the field value at any valid centre
    (the best of a 4× coarser grid), the minimum lies where F_at ≤ U, an ellipse around g
    (:func:`attractive_rho_sq_bound`); masks and fields at full resolution are only evaluated on
    that ellipse's bounding box. Pockets narrower than a cell: cells within half a cell diagonal
    of a valid centre (a relaxed mask) that beat every valid cell are refined too.
    """
    scene = ctx.scene
    g = scene.ellipses[ctx.grasped]
    origin = g.center
    others = [scene.ellipses[i] for i in ctx.others]
    h = ctx.grid.resolution_m
    best: tuple[float, float, float, np.ndarray, float] | None = None  # (val, d2, |dyaw|, p, yaw)
    for yaw in ctx.yaws_rad:
        prepared = prepare_obstacles(
            semi_axes_m=g.semi_axes_m, yaw_rad=yaw, others=others, constraints=ctx.constraints
        )
        found = _candidates_at_yaw(fields, ctx, yaw, prepared, n_candidates)
        if found is None:
            continue
        cands, vmin = found
        for val, p, valid in cands:
            # Refine a runner-up only if refinement could plausibly overtake the best.
            if valid and val > vmin + 0.05 * (1.0 + abs(vmin)):
                continue
            if refine_result:
                r = refine(fields, p, h, prepared=prepared, origin_m=origin)
                if r is None:
                    continue
                val, p = r
            elif not valid:
                continue
            d2 = float(np.sum((p - origin) ** 2))
            dyaw = abs(wrap_half_pi(yaw - g.yaw_rad))
            key = (val, d2, dyaw)
            if best is None or _better(key, best[:3]):
                best = (val, d2, dyaw, p, yaw)
    if best is None:
        return None
    return Proposal(
        (float(best[3][0]), float(best[3][1])), float(best[4]), float(best[0]), list(fields)
    )


def _search_box(
    fields: Sequence[ObjectField], grid: Grid, prepared: PreparedObstacles
) -> tuple[np.ndarray, np.ndarray]:
    """The grid's axes cut to where the minimum can lie: with U the field value at the best
    valid centre of a 4x coarser grid, the bounding box of the ellipse around g where F_at ≤ U
    (the whole grid when no coarse centre is valid or the attraction is off)."""
    xs, ys = grid.xs, grid.ys
    h = grid.resolution_m
    attractive = fields[0]
    ac = attractive.ellipse.center
    ex, ey = attractive.ellipse.half_extents()
    # Upper bound U from a coarse grid (every 4th cell).
    cxs, cys = xs[2::4], ys[2::4]
    U = np.inf
    if len(cxs) and len(cys):
        cm = feasible_mask(cxs, cys, prepared=prepared)
        if cm.any():
            Fc = resultant_on_axes(fields, cxs, cys, dtype=np.float32)
            U = float(np.min(np.where(cm, Fc, np.inf))) * 1.0001 + 1e-9
    if attractive.coefficient > 0 and np.isfinite(U):
        scale = np.sqrt(attractive_rho_sq_bound(U, coefficient=attractive.coefficient))
        cx0, cx1 = np.searchsorted(xs, [ac[0] - scale * ex - h, ac[0] + scale * ex + h])
        cy0, cy1 = np.searchsorted(ys, [ac[1] - scale * ey - h, ac[1] + scale * ey + h])
    else:
        cx0, cx1, cy0, cy1 = 0, len(xs), 0, len(ys)
    return xs[cx0:cx1], ys[cy0:cy1]


def _candidates_at_yaw(
    fields: Sequence[ObjectField],
    ctx: StageContext,
    yaw: float,
    prepared: PreparedObstacles,
    n_candidates: int,
) -> tuple[list[tuple[float, np.ndarray, bool]], float] | None:
    """The cells to refine at one placement yaw, as (value, centre, valid), and the least value
    of a valid cell (inf when none): the grid minimum and other local minima of the valid cells,
    then up to 2 pockets (cells of the relaxed mask that beat every valid one). None when not
    even the relaxed mask has a cell."""
    scene = ctx.scene
    g = scene.ellipses[ctx.grasped]
    origin = g.center
    others = [scene.ellipses[i] for i in ctx.others]
    h = ctx.grid.resolution_m
    sxs, sys_ = _search_box(fields, ctx.grid, prepared)
    if len(sxs) == 0 or len(sys_) == 0:
        return None
    exact = feasible_mask(sxs, sys_, prepared=prepared)
    relaxed = feasible_mask(
        sxs,
        sys_,
        semi_axes_m=g.semi_axes_m,
        yaw_rad=yaw,
        others=others,
        constraints=_relaxed(ctx.constraints, h * np.sqrt(0.5)),
    )
    if not relaxed.any():
        return None
    F = resultant_on_axes(fields, sxs, sys_, dtype=np.float32).astype(np.float64)
    cands = [
        (v, p, True)
        for v, p in _candidate_cells(np.where(exact, F, np.inf), sxs, sys_, origin, n_candidates)
    ]
    vmin = cands[0][0] if cands else np.inf
    pocket = relaxed & ~exact & (vmin > F)
    if pocket.any():
        for v, p in _candidate_cells(np.where(pocket, F, np.inf), sxs, sys_, origin, 2):
            # a relaxed cell next to a valid candidate lies on the same boundary: skip it
            if all(np.sum((p - q) ** 2) > (3 * h) ** 2 for _, q, _ in cands):
                cands.append((v, p, False))
    return cands, vmin


def _better(a: tuple[float, float, float], b: tuple[float, float, float]) -> bool:
    tol = 1e-6 * (1.0 + abs(b[0]))
    if a[0] < b[0] - tol:
        return True
    if a[0] > b[0] + tol:
        return False
    if abs(a[1] - b[1]) > 1e-10:
        return a[1] < b[1]
    return a[2] < b[2]
