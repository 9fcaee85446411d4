"""The placement methods ours is compared with, all validated by the same checker
(:mod:`ecgrasp.place.constraints`) and searching the same valid set, so only the objective and
the search differ (docs/method.md, "Baselines").

- ``rect-apf`` (Zhao et al.): every object is its axis-aligned projected rectangle (the bounding
  box of its footprint, sides parallel to the base X/Y axes); a discretised potential field on
  the grid cells: attractive ½·k_att·|p − c_g|², repulsive Khatib-style
  ½·η·(1/d − 1/d0)² for d < d0 with d the distance from the cell to the rectangle; the best
  valid cell, no refinement.
- ``rsc`` (Stilman et al.'s resolve-spatial-constraints): uniformly sampled valid placements, one
  chosen at random with probability proportional to the free area around it (the area of the
  largest free disc around its footprint); seeded ``rng``.
- ``circle``: our fields and search, with every ellipse replaced by the circumscribed circle of
  the projected rectangle (radius √(l² + w²) = √((a² + b²)/2)).
"""

from __future__ import annotations

import numpy as np

from ecgrasp.field.ellipse import Ellipse
from ecgrasp.field.potential import build_fields
from ecgrasp.place.constraints import feasible_mask, feasible_points
from ecgrasp.place.search import Proposal, StageContext, search_field_minimum, tie_pick
from ecgrasp.place.workspace_polygon import boundary_rho

# rect-apf: repulsion reaches d0 beyond a rectangle; η, k_att as our k_rep, μ (docs/method.md).
RECT_APF_D0_M = 0.10
_RECT_APF_D_MIN_M = 0.005


def _aabb_half(e: Ellipse) -> tuple[float, float]:
    """Half-sides of the axis-aligned box of the projected rectangle (l = a/√2, w = b/√2)."""
    l, w = e.a / np.sqrt(2.0), e.b / np.sqrt(2.0)
    c, s = abs(np.cos(e.yaw_rad)), abs(np.sin(e.yaw_rad))
    return l * c + w * s, l * s + w * c


def propose_rect_apf(ctx: StageContext) -> Proposal | None:
    """Zhao et al.: discretised field on axis-aligned rectangles; the best valid grid cell."""
    s = ctx.scene
    g = s.ellipses[ctx.grasped]
    xs, ys = ctx.grid.xs, ctx.grid.ys
    fp = ctx.params.field
    k_att = fp.mu / max(ctx.d_cg_m, fp.d_cg_min_m) ** 2
    F = 0.5 * k_att * ((xs[None, :] - g.center_m[0]) ** 2 + (ys[:, None] - g.center_m[1]) ** 2)
    for i in ctx.others:
        e = s.ellipses[i]
        hx, hy = _aabb_half(e)
        ddx = np.maximum(np.abs(xs - e.center_m[0]) - hx, 0.0)
        ddy = np.maximum(np.abs(ys - e.center_m[1]) - hy, 0.0)
        d = np.sqrt(ddx[None, :] ** 2 + ddy[:, None] ** 2)
        d = np.maximum(d, _RECT_APF_D_MIN_M)
        eta = fp.k_rep * max(float(s.heights_m[i]), 0.0) / fp.h_ref_m
        # Scaled so that the value at d_min equals η, comparable with our k_rep·h/h_ref.
        scale = eta / (0.5 * (1 / _RECT_APF_D_MIN_M - 1 / RECT_APF_D0_M) ** 2)
        F += np.where(d < RECT_APF_D0_M, 0.5 * scale * (1 / d - 1 / RECT_APF_D0_M) ** 2, 0.0)
    others = [s.ellipses[i] for i in ctx.others]
    best = None
    d2 = (xs[None, :] - g.center_m[0]) ** 2 + (ys[:, None] - g.center_m[1]) ** 2
    for yaw in ctx.yaws_rad:
        mask = feasible_mask(
            xs,
            ys,
            semi_axes_m=g.semi_axes_m,
            yaw_rad=yaw,
            others=others,
            constraints=ctx.constraints,
        )
        if not mask.any():
            continue
        Fm = np.where(mask, F, np.inf)
        k = tie_pick(Fm.ravel(), d2.ravel())
        iy, ix = np.unravel_index(k, F.shape)
        key = (float(Fm[iy, ix]), float(d2[iy, ix]))
        if best is None or key[0] < best[0][0] - 1e-9 * (1 + abs(best[0][0])):
            best = (key, (float(xs[ix]), float(ys[iy])), float(yaw))
    if best is None:
        return None
    return Proposal(best[1], best[2], best[0][0], None)


def propose_rsc(ctx: StageContext) -> Proposal | None:
    """Stilman et al.: sample valid placements, pick one with probability ∝ free area."""
    s = ctx.scene
    g = s.ellipses[ctx.grasped]
    xmin, ymin, xmax, ymax = ctx.constraints.workspace_table_m
    others = [s.ellipses[i] for i in ctx.others]
    n = int(ctx.params.rsc_samples)
    yaws = np.asarray(ctx.yaws_rad)
    pts = np.column_stack([ctx.rng.uniform(xmin, xmax, n), ctx.rng.uniform(ymin, ymax, n)])
    yaw_idx = ctx.rng.integers(0, len(yaws), n)
    ok = np.zeros(n, bool)
    free = np.zeros(n)
    for k, yaw in enumerate(yaws):
        sel = yaw_idx == k
        if not sel.any():
            continue
        o, clr = feasible_points(
            pts[sel],
            semi_axes_m=g.semi_axes_m,
            yaw_rad=float(yaw),
            others=others,
            constraints=ctx.constraints,
        )
        # Free radius: the gap to the nearest footprint or to the workspace border.
        ex, ey = Ellipse((0, 0), g.semi_axes_m, float(yaw)).half_extents()
        p = pts[sel]
        border = np.minimum.reduce(
            [p[:, 0] - xmin - ex, xmax - ex - p[:, 0], p[:, 1] - ymin - ey, ymax - ey - p[:, 1]]
        )
        poly = ctx.constraints.polygon()
        if poly is not None:
            # the gap to the polygon's boundary, a lower bound: (rho - 1) * b (workspace_polygon)
            rho = boundary_rho(p, semi_axes_m=g.semi_axes_m, yaw_rad=float(yaw), polygon_m=poly)
            border = np.minimum(border, (rho - 1.0) * g.b)
        ok[sel] = o
        free[sel] = np.maximum(np.minimum(clr, border), 0.0)
    if not ok.any():
        return None
    idx = np.flatnonzero(ok)
    area = np.pi * (free[idx] + g.b) ** 2  # area of the free disc the footprint sits in
    j = int(ctx.rng.choice(idx, p=area / area.sum()))
    # field_value: rsc has no field; it reports the free radius it chose by.
    return Proposal(
        (float(pts[j, 0]), float(pts[j, 1])), float(yaws[yaw_idx[j]]), float(free[j]), None
    )


def _circle(e: Ellipse) -> Ellipse:
    r = float(np.sqrt((e.a**2 + e.b**2) / 2.0))
    return Ellipse(e.center_m, (r, r), 0.0)


def propose_circle(ctx: StageContext) -> Proposal | None:
    """Our fields and search on circumscribed circles instead of ellipses."""
    s = ctx.scene
    fields = build_fields(
        int(s.ids[ctx.grasped]),
        _circle(s.ellipses[ctx.grasped]),
        ctx.d_cg_m,
        [int(s.ids[i]) for i in ctx.others],
        [_circle(s.ellipses[i]) for i in ctx.others],
        [float(s.heights_m[i]) for i in ctx.others],
        params=ctx.params.field,
    )
    return search_field_minimum(fields, ctx)
