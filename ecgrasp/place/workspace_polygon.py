"""A polygonal workspace: which ellipses lie inside a simple polygon (convex or not).

The default workspace Wm is the board (the support surface the objects stand on) shrunk by a
clearance, a polygon in the table frame; its bounding box is the rectangle the field grid
covers. An ellipse E (centre p, semi-axes a ≥ b, yaw ψ) lies inside a simple polygon P iff its
centre is inside P and E does not cross P's boundary (E is connected and P has no holes). The
second test is exact in the ellipse's own metric: with M = diag(1/a, 1/b) R(−ψ), x ↦ M(x − p)
maps E onto the unit disc and every edge [A, B] of P onto the segment [M(A − p), M(B − p)]; E
meets the edge iff that segment comes within 1 of the origin. ``rho`` below is that distance,
the smallest over the edges: E lies inside P iff the centre is inside and ``rho >= 1`` (touching
allowed, as the rectangle's test; exact up to floating point, no sampling of the ellipse).

Lower bounds used elsewhere: the Euclidean gap from E to P's boundary is at least
(rho − 1)·b (the boundary stays outside rho·E, whose gap to E is (rho − 1)·b along the minor
axis); and every centre within r < b of a centre that passes also passes with the threshold
1 − r/b (E(p, (1 − r/b)·(a, b)) ⊕ disc(r) ⊆ E(p, (a, b)), since (1 − r/b)·h_E(d) + r ≤ h_E(d)
for every direction d, h_E ≥ b the support function).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

#: Points tested per chunk (memory: about 8 x chunk x edges float64 temporaries).
_CHUNK = 8192


def as_polygon(polygon_m: Sequence[Sequence[float]] | np.ndarray, *, name: str) -> np.ndarray:
    """Validate a workspace polygon: (K, 2) finite float64, K ≥ 3, non-zero area.

    Raises ValueError naming ``name`` otherwise. A closing vertex equal to the first is dropped.
    """
    try:
        P = np.asarray(polygon_m, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be an (N, 2) array of x, y in metres") from err
    if P.ndim != 2 or P.shape[1] != 2 or len(P) < 3:
        raise ValueError(f"{name} must be an (N, 2) array with N >= 3, got shape {P.shape}")
    if not np.all(np.isfinite(P)):
        raise ValueError(f"{name} must be finite")
    if len(P) > 3 and np.array_equal(P[0], P[-1]):
        P = P[:-1]
    area2 = float(np.sum(P[:, 0] * np.roll(P[:, 1], -1) - np.roll(P[:, 0], -1) * P[:, 1]))
    if not abs(area2) > 1e-12:
        raise ValueError(f"{name} has zero area")
    return P


def points_inside(points_m: np.ndarray, polygon_m: np.ndarray) -> np.ndarray:
    """(N,) bool: which (N, 2) points lie inside the polygon (even-odd rule; a point on an edge
    may go either way)."""
    p = np.asarray(points_m, dtype=np.float64).reshape(-1, 2)
    P = np.asarray(polygon_m, dtype=np.float64)
    x1, y1 = P[:, 0], P[:, 1]
    x2, y2 = np.roll(x1, -1), np.roll(y1, -1)
    out = np.zeros(len(p), bool)
    if len(p) == 0:
        return out
    # only edges beside the points' rows, not wholly left of them, can cross a ray to +x
    lo, hi = p.min(axis=0), p.max(axis=0)
    e = (np.maximum(y1, y2) >= lo[1]) & (np.minimum(y1, y2) <= hi[1])
    e &= np.maximum(x1, x2) >= lo[0]
    x1, y1, x2, y2 = x1[e], y1[e], x2[e], y2[e]
    for s in range(0, len(p), _CHUNK):
        px, py = p[s : s + _CHUNK, :1], p[s : s + _CHUNK, 1:]
        straddle = (y1 > py) != (y2 > py)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_cross = x1 + (py - y1) * (x2 - x1) / (y2 - y1)
        out[s : s + _CHUNK] = (np.count_nonzero(straddle & (px < x_cross), axis=1) % 2) == 1
    return out


def boundary_rho(
    centers_m: np.ndarray,
    *,
    semi_axes_m: tuple[float, float],
    yaw_rad: float,
    polygon_m: np.ndarray,
    max_rho: float | None = None,
) -> np.ndarray:
    """(N,) float64: for an ellipse of this shape at each centre, the distance in its own metric
    (1 = its boundary) from the centre to the nearest point of the polygon's boundary.

    With ``max_rho``, only the edges that may come within it are measured: a value above
    ``max_rho`` may be any value above it (inf when no edge is near)."""
    p = np.asarray(centers_m, dtype=np.float64).reshape(-1, 2)
    a, b = (float(v) for v in semi_axes_m)
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    # M = diag(1/a, 1/b) R(−ψ): rows (c, s)/a and (−s, c)/b
    M = np.array([[c / a, s / a], [-s / b, c / b]])
    P = np.asarray(polygon_m, dtype=np.float64)
    P1 = np.roll(P, -1, axis=0)
    if max_rho is not None and len(p):
        # an edge whose box lies farther than max_rho·a (Euclidean) from the centres' box is
        # farther than max_rho in the ellipse's metric (a ≥ every semi-axis)
        r = float(max_rho) * max(a, b)
        lo, hi = p.min(axis=0) - r, p.max(axis=0) + r
        near = np.all(np.minimum(P, P1) <= hi, axis=1) & np.all(np.maximum(P, P1) >= lo, axis=1)
        if not near.any():
            return np.full(len(p), np.inf)
        P, P1 = P[near], P1[near]
    A = P @ M.T  # (K, 2)
    D = P1 @ M.T - A
    dd = np.maximum(np.sum(D * D, axis=1), 1e-300)
    q = p @ M.T  # (N, 2)
    out = np.empty(len(p))
    for k in range(0, len(p), _CHUNK):
        # origin-relative edge start: A − q; closest point A − q + t D, t = clip(−(A−q)·D/|D|²)
        ux = A[None, :, 0] - q[k : k + _CHUNK, :1]
        uy = A[None, :, 1] - q[k : k + _CHUNK, 1:]
        t = np.clip(-(ux * D[:, 0] + uy * D[:, 1]) / dd, 0.0, 1.0)
        ux += t * D[:, 0]
        uy += t * D[:, 1]
        out[k : k + _CHUNK] = np.sqrt(np.min(ux * ux + uy * uy, axis=1))
    return out


def ellipses_inside(
    centers_m: np.ndarray,
    *,
    semi_axes_m: tuple[float, float],
    yaw_rad: float,
    polygon_m: np.ndarray,
    slack_m: float = 0.0,
) -> np.ndarray:
    """(N,) bool: whether the ellipse of this shape and yaw at each centre lies inside the
    polygon (exact; touching counts as inside, within 1e-9 of the ellipse's scale).

    ``slack_m`` > 0 loosens the test so that every centre within ``slack_m`` of a passing one
    passes too (the threshold 1 − slack/b, module docstring); ``slack_m`` ≥ b: the centres
    are not tested at all (all pass).
    """
    p = np.asarray(centers_m, dtype=np.float64).reshape(-1, 2)
    b = float(min(semi_axes_m))
    if slack_m >= b:
        return np.ones(len(p), bool)
    thr = 1.0 - float(slack_m) / b if slack_m > 0 else 1.0
    ok = points_inside(p, polygon_m)
    if ok.any():
        idx = np.flatnonzero(ok)
        rho = boundary_rho(
            p[idx], semi_axes_m=semi_axes_m, yaw_rad=yaw_rad, polygon_m=polygon_m, max_rho=1.0
        )
        ok[idx] = rho >= thr - 1e-9
    return ok


def grid_inside(
    xs: np.ndarray,
    ys: np.ndarray,
    *,
    semi_axes_m: tuple[float, float],
    yaw_rad: float,
    polygon_m: np.ndarray,
    slack_m: float = 0.0,
    candidates: np.ndarray | None = None,
) -> np.ndarray:
    """(ny, nx) bool: :func:`ellipses_inside` at the centres of the tensor grid ys × xs.

    The centres inside the polygon come row by row (each row's edge crossings, sorted), so only
    those inside, and among them only the ``candidates`` (an (ny, nx) bool mask, e.g. the cells
    the other constraints leave), are measured against the edges.
    """
    xs = np.asarray(xs, dtype=np.float64)
    ys = np.asarray(ys, dtype=np.float64)
    out = np.zeros((len(ys), len(xs)), bool) if candidates is None else candidates.copy()
    if candidates is None:
        out[:] = True
    b = float(min(semi_axes_m))
    if slack_m >= b or not out.any():
        return out
    P = np.asarray(polygon_m, dtype=np.float64)
    x1, y1 = P[:, 0], P[:, 1]
    x2, y2 = np.roll(x1, -1), np.roll(y1, -1)
    straddle = (y1[None, :] > ys[:, None]) != (y2[None, :] > ys[:, None])  # (ny, K)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = x1 + (ys[:, None] - y1) * (x2 - x1) / (y2 - y1)
    xc = np.sort(np.where(straddle, xc, np.inf), axis=1)
    n = straddle.sum(axis=1)
    for r in np.flatnonzero(out.any(axis=1)):
        # crossings to the right of x: n − #(xc ≤ x); inside when odd (even-odd rule)
        right = n[r] - np.searchsorted(xc[r, : n[r]], xs, side="right")
        out[r] &= (right % 2) == 1
    iy, ix = np.nonzero(out)
    if iy.size:
        thr = 1.0 - float(slack_m) / b if slack_m > 0 else 1.0
        rho = boundary_rho(
            np.column_stack([xs[ix], ys[iy]]),
            semi_axes_m=semi_axes_m,
            yaw_rad=yaw_rad,
            polygon_m=P,
            max_rho=1.0,
        )
        out[iy, ix] = rho >= thr - 1e-9
    return out
