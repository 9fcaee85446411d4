"""An object's footprint (BRIEF.md stage 3): major axis, 3-D box, envelope rectangle Rs and its
circumscribed ellipse El, all in the table frame (z = height above the table).

- PCA of the vertically projected footprint (its occupied cells on a 3 mm grid, see
  :func:`pca_yaw`) gives the principal (major) axis in the table plane.
- The minimal 3-D box along those axes with a vertical axis spans the points' extents along the
  major axis u, the minor axis v and from the table (z = 0) up to the top; projected vertically,
  its vertices give the rectangle Rs itself, oriented along the major axis (the paper's).
- ``method="min-area"`` instead takes the minimum-area rectangle of the projected points' convex
  hull (``cv2.minAreaRect``): PCA is not minimal for every shape (an L, a mug with its handle).
- El, the minimum-area ellipse through Rs's corners sharing its axes, has semi-axes
  a = √2·l, b = √2·w for half-sides l ≥ w (area π/2 times the rectangle's).

Yaw convention: the major axis direction in (−π/2, π/2]. Near-square footprints (the two sides
within ``square_tol``) have no meaningful major axis: the rectangle axis nearest the table X
axis is taken (yaw in (−π/4, π/4]) and both sides are reported as the longer one, so that the
choice is the same in every frame and the footprint never shrinks.

:func:`fit_footprint` fits one object; :func:`fit_footprints` fits all objects of a frame at
once with bit-identical results (``fit_objects`` uses it, about 2x faster on the real uois
frames): the per-point steps run in a few passes over all points, and the sphere test's
screens (error-bounded, so that they only reject what the exact test rejects) run for every
object in one stacked solve.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

SQRT2 = float(np.sqrt(2.0))


@dataclass(frozen=True)
class Footprint:
    """One object's fitted footprint and box, table frame, metres and radians.

    Attributes
    ----------
    center_m : ndarray, (3,) float64
        Centre of the 3-D box: footprint centre x, y and z = height / 2.
    yaw_rad : float
        Direction of the major axis, in (−π/2, π/2].
    size_m : ndarray, (3,) float64
        Length (along the major axis) ≥ width, height.
    corners_m : ndarray, (4, 2) float64
        Rs's corners, counter-clockwise.
    ellipse_semi_axes_m : ndarray, (2,) float64
        a ≥ b of El (centre = ``center_m[:2]``, yaw = ``yaw_rad``).
    """

    center_m: np.ndarray
    yaw_rad: float
    size_m: np.ndarray
    corners_m: np.ndarray
    ellipse_semi_axes_m: np.ndarray


def canonical_yaw(yaw_rad: float) -> float:
    """An axis direction folded into (−π/2, π/2] (an axis has no sign)."""
    y = float(np.mod(yaw_rad + np.pi / 2, np.pi) - np.pi / 2)  # [−π/2, π/2)
    if y <= -np.pi / 2 + 1e-12:
        y = np.pi / 2
    return y


def _points_pca_yaw(xy_m: np.ndarray) -> float:
    q = xy_m - xy_m.mean(axis=0)
    cxx = float(q[:, 0] @ q[:, 0])
    cyy = float(q[:, 1] @ q[:, 1])
    cxy = float(q[:, 0] @ q[:, 1])
    # closed form of the 2x2 eigenvector of the largest eigenvalue
    return canonical_yaw(0.5 * np.arctan2(2.0 * cxy, cxx - cyy))


def polygon_moments(poly: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Area, centroid (2,) and central second moments [cxx, cyy, cxy] (per unit area) of a
    simple polygon (K, 2) (Green's theorem; either orientation)."""
    x, y = poly[:, 0], poly[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cr = x * yn - xn * y
    a = cr.sum() / 2
    if abs(a) < 1e-15:
        return 0.0, poly.mean(axis=0), np.zeros(3)
    cx = ((x + xn) * cr).sum() / (6 * a)
    cy = ((y + yn) * cr).sum() / (6 * a)
    ixx = ((x * x + x * xn + xn * xn) * cr).sum() / (12 * a)
    iyy = ((y * y + y * yn + yn * yn) * cr).sum() / (12 * a)
    ixy = ((x * yn + 2 * x * y + 2 * xn * yn + xn * y) * cr).sum() / (24 * a)
    return abs(a), np.array([cx, cy]), np.array([ixx - cx * cx, iyy - cy * cy, ixy - cx * cy])


def pca_yaw(xy_m: np.ndarray, *, cell_m: float = 0.003) -> float:
    """Direction of the principal axis of the vertically projected footprint, in (−π/2, π/2].

    PCA of the footprint's *area*, not of the points: the projected points are binned on a
    ``cell_m`` grid and every occupied cell counts once. A camera sees an object's top and the
    sides facing it; projected, the side points pile up along two edges of the footprint and
    tilt a plain point PCA by several degrees (10° for a box whose sides hold as many points as
    its top), and the point density also changes with depth. The occupied cells are the same
    however the points are spread over them; a few flying pixels add a few cells only.

    Parameters
    ----------
    xy_m : ndarray, (N, 2) float
        The object's points projected on the table plane, metres.
    cell_m : float
        Grid cell; about the point spacing (3 mm: Kinect v2 at 1 m).
    """
    xy_m = np.asarray(xy_m)
    # per-column minima (exact, and much faster than ``min(axis=0)`` on (N, 2))
    q = xy_m - np.array([xy_m[:, 0].min(), xy_m[:, 1].min()])
    ij = (q / cell_m).astype(np.int64)
    nx, ny = int(ij[:, 0].max()) + 1, int(ij[:, 1].max()) + 1
    if nx * ny > 4_000_000:  # a huge, sparse cloud: the grid would not pay off
        return _points_pca_yaw(xy_m)
    occupied = np.zeros(nx * ny, dtype=bool)
    occupied[ij[:, 0] * ny + ij[:, 1]] = True
    key = np.flatnonzero(occupied)
    if len(key) < 3:
        return _points_pca_yaw(xy_m)
    cells = np.empty((len(key), 2))
    cells[:, 0] = key // ny
    cells[:, 1] = key % ny
    cells *= cell_m
    return _points_pca_yaw(cells)


def min_area_yaw(xy_m: np.ndarray) -> float:
    """Direction of one side of the minimum-area rectangle of (N, 2) points."""
    pts = np.ascontiguousarray((xy_m - xy_m.mean(axis=0)) * 1000.0, dtype=np.float32)
    return _min_area_yaw_mm(pts)


def _min_area_yaw_cols(x: np.ndarray, y: np.ndarray) -> float:
    """:func:`min_area_yaw` of the points with columns ``x``, ``y`` (N,): the same number.

    The mean of the (N, 2) array that :func:`min_area_yaw` takes is a sequential sum of each
    column (numpy reduces such an array row by row), as the cumulative sum of the column is.
    """
    n = len(x)
    mean = np.array([np.cumsum(x)[-1], np.cumsum(y)[-1]]) / n
    pts = np.empty((n, 2), dtype=np.float32)
    pts[:, 0] = (x - mean[0]) * 1000.0
    pts[:, 1] = (y - mean[1]) * 1000.0
    return _min_area_yaw_mm(pts)


def _min_area_yaw_mm(pts: np.ndarray) -> float:
    """:func:`min_area_yaw` of centred (N, 2) float32 points in millimetres."""
    import cv2

    hull = cv2.convexHull(_hull_candidates(pts))
    (_, _), (_, _), angle_deg = cv2.minAreaRect(hull)
    return canonical_yaw(np.radians(angle_deg))


def _hull_candidates(pts: np.ndarray, *, margin: float = 0.5) -> np.ndarray:
    """The rows of (N, 2) float32 ``pts`` (millimetres) that may matter to their convex hull,
    in their order: all but those ``margin`` or more inside the polygon through the extreme
    points in 8 directions (so inside the hull): first those in a disc around which that polygon
    winds, then those on the inner side of all its edges.

    ``cv2.convexHull`` sorts all points, O(N log N); a point dropped here is at least
    ``margin`` (half a millimetre, 10^4 times the rounding of cv2's float32 orientation tests)
    inside the hull, where no test that cv2 makes on it is a close call, and the kept points
    keep their relative order (cv2 breaks ties by it and orders its output by it): the hull
    cv2 returns, its vertices, their order and its first vertex, are the same.
    """
    n = len(pts)
    if n < 1000:  # below, cv2 alone is quicker
        return pts
    x, y = pts[:, 0], pts[:, 1]
    s, d = x + y, y - x
    idx = [x.argmax(), s.argmax(), y.argmax(), d.argmax()]
    idx += [x.argmin(), s.argmin(), y.argmin(), d.argmin()]
    P = pts[idx].astype(np.float64)  # counter-clockwise along the hull
    E = np.roll(P, -1, axis=0) - P
    L = np.hypot(E[:, 0], E[:, 1])
    keep = L > 0
    if keep.sum() < 3:
        return pts
    c = P.mean(axis=0)
    # signed distance of c to each edge's line (positive: on its left); every point that is
    # further than margin on the left of every edge line is inside the polygon's hull
    dist = (E[keep, 0] * (c[1] - P[keep, 1]) - E[keep, 1] * (c[0] - P[keep, 0])) / L[keep]
    rho = float(dist.min()) - margin - 0.01  # 0.01 mm: the float32 distances below
    if not rho > 1.0:
        return pts
    cx, cy = np.float32(c[0]), np.float32(c[1])
    dx = x - cx
    dy = y - cy
    dx *= dx
    dy *= dy
    dx += dy
    pts = np.compress(dx >= np.float32(rho * rho), pts, axis=0)
    # of the rest, those further than margin inside every edge of the polygon go too (0.01 mm:
    # the float32 rounding of these products)
    x, y = pts[:, 0], pts[:, 1]
    deep = None
    for (px, py), (ex, ey), ln in zip(P[keep], E[keep], L[keep], strict=True):
        f = np.float32(ex) * y
        f -= np.float32(ey) * x
        inside = f > np.float32(ex * py - ey * px + (margin + 0.01) * ln)
        deep = inside if deep is None else deep & inside
    return np.compress(~deep, pts, axis=0)


def rectangle_corners(center_xy: np.ndarray, yaw_rad: float, length: float, width: float):
    """(4, 2) corners of a rectangle, counter-clockwise, starting at (+l/2, −w/2) in its frame."""
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    R = np.array([[c, -s], [s, c]])
    local = np.array([[1, -1], [1, 1], [-1, 1], [-1, -1]], dtype=np.float64)
    local *= np.array([length / 2, width / 2])
    return center_xy[None, :] + local @ R.T


def _kth(a: np.ndarray, k: int) -> float:
    """``np.partition(a, k)[k]``, the k-th smallest value of ``a`` (N,) (exact: a selection).

    Asks for a pair of order statistics: numpy's partition for one ``kth`` is several times
    slower than its partition for a sequence of them (120 vs 35 us on 20 000 points)."""
    n = len(a)
    b = np.array(a)  # a copy, partitioned in place
    b.partition(k if n < 2 else (k, k + 1) if k + 1 < n else (k - 1, k))
    return float(b[k])


def _upper_quantile(z: np.ndarray, share: float) -> float:
    """The value with ``share`` of ``z`` above it (np.partition: O(N), unlike np.quantile)."""
    return _kth(z, len(z) - 1 - int(share * len(z)))


def _extents(
    x: np.ndarray, y: np.ndarray, yaw: float, trim: float
) -> tuple[float, float, float, float]:
    """Trimmed extents (u0, u1, v0, v1) of points (their x, y columns, (N,) each) along the
    axes at ``yaw``."""
    c, s = np.cos(yaw), np.sin(yaw)
    u = x * c
    u += y * s
    v = y * c
    v -= x * s
    if trim > 0 and len(x) >= 20:
        k = int(trim * len(x))
        n = len(x)
        u.partition((k, n - 1 - k))
        v.partition((k, n - 1 - k))
        return float(u[k]), float(u[n - 1 - k]), float(v[k]), float(v[n - 1 - k])
    return float(u.min()), float(u.max()), float(v.min()), float(v.max())


def _sphere_fit(p: np.ndarray) -> tuple[np.ndarray, float]:
    """Algebraic least-squares sphere through (N, 3) points: centre (3,), radius."""
    q0 = p.mean(axis=0)
    q = p - q0
    A = np.c_[2.0 * q, np.ones(len(q))]
    sol = np.linalg.lstsq(A, (q * q).sum(axis=1), rcond=None)[0]
    c = sol[:3]
    return c + q0, float(np.sqrt(max(sol[3] + c @ c, 0.0)))


def _sphere_normal_equations(
    cols: tuple[np.ndarray, np.ndarray, np.ndarray] | np.ndarray,
) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
    """Normal equations of the algebraic sphere fit through points given by their x, y, z
    columns (a (3, N) array, rows contiguous for speed, or three (N,) arrays): ``G`` (4, 4),
    ``h`` (4,), ``|b|`` and the centring mean ``mu`` (3,).

    With q = p - mu and b = |q|^2, the sphere |p - c|^2 = r^2 reads A (c - mu, r^2 - |c - mu|^2)
    = b with A = [2 q, 1] (N, 4); ``G`` = AᵀA, ``h`` = Aᵀb. Up to 2000 points, one 4x4 matmul
    of [q; b]; beyond, BLAS ``ddot`` calls on the rows up to 10 000 points (a few microseconds
    each; OpenBLAS splits longer ones over threads, whose wake-up costs far more on a busy
    machine: ``einsum`` there; in pieces of 8192 instead, ``fit_objects`` after
    ``segment_frame`` was slower). Any summation order is within the error bound that
    :func:`_sphere_screen` allows for.
    """
    U = np.asarray(cols, dtype=np.float64)
    n = U.shape[1]
    mu = U.sum(axis=1) / n
    if n <= 2000:  # small: one 4x4 matmul of [q; b] is quicker than ten dot products
        W = np.empty((4, n))
        np.subtract(U, mu[:, None], out=W[:3])
        np.einsum("ij,ij->j", W[:3], W[:3], out=W[3])
        M = W @ W.T
        s = W.sum(axis=1)
        G = np.empty((4, 4))
        G[:3, :3] = 4.0 * M[:3, :3]
        G[:3, 3] = G[3, :3] = 2.0 * s[:3]
        G[3, 3] = n
        h = np.empty(4)
        h[:3] = 2.0 * M[:3, 3]
        h[3] = s[3]
        return G, h, float(np.sqrt(M[3, 3])), mu
    dot = _dot if n <= 10_000 else _einsum_dot
    q = U - mu[:, None]
    b = np.einsum("ij,ij->j", q, q)
    s = q.sum(axis=1)
    G = np.empty((4, 4))
    h = np.empty(4)
    for i in range(3):
        for j in range(i, 3):
            G[i, j] = G[j, i] = 4.0 * dot(q[i], q[j])
        G[i, 3] = G[3, i] = 2.0 * float(s[i])
        h[i] = 2.0 * dot(q[i], b)
    G[3, 3] = n
    h[3] = float(b.sum())
    return G, h, float(np.sqrt(dot(b, b))), mu


def _centred_sphere_normal_equations(
    D: np.ndarray, starts: np.ndarray, counts: np.ndarray, sets: list[int]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_sphere_normal_equations` of the point sets ``sets``, columns ``starts[k]:starts[k]
    + counts[k]`` of ``D`` (3, N), each set already centred (on any point: its minima here;
    the screen's centring mean is then that point): ``G`` (K, 4, 4), ``h`` (K, 4), ``|b|`` (K,).

    The sums of all sets at once (``reduceat``), the products of each set by dot products (a
    4x4 matmul up to 2000 points: see :func:`_sphere_normal_equations`).
    """
    sums = np.add.reduceat(D, starts, axis=1)
    k_all = len(sets)
    G = np.empty((k_all, 4, 4))
    h = np.empty((k_all, 4))
    b_norm = np.empty(k_all)
    for i, j in enumerate(sets):
        a, n = int(starts[j]), int(counts[j])
        q = D[:, a : a + n]
        g = G[i]
        if n <= 2000:
            W = np.empty((4, n))
            W[:3] = q
            b = np.einsum("ij,ij->j", q, q, out=W[3])
            M = W @ W.T
            g[:3, :3] = 4.0 * M[:3, :3]
            h[i, :3] = 2.0 * M[:3, 3]
            b_norm[i] = np.sqrt(M[3, 3])
        else:
            b = np.einsum("ij,ij->j", q, q)
            dot = _dot if n <= 10_000 else _einsum_dot
            for r in range(3):
                for c in range(r, 3):
                    g[r, c] = g[c, r] = 4.0 * dot(q[r], q[c])
                h[i, r] = 2.0 * dot(q[r], b)
            b_norm[i] = np.sqrt(dot(b, b))
        g[:3, 3] = g[3, :3] = 2.0 * sums[:, j]
        g[3, 3] = n
        h[i, 3] = b.sum()
    return G, h, b_norm


def _dot(a: np.ndarray, b: np.ndarray) -> float:
    return float(a @ b)


def _einsum_dot(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.einsum("i,i->", a, b))


def _sphere_screen(
    G: np.ndarray,
    h: np.ndarray,
    b_norm: np.ndarray,
    n: np.ndarray,
    mu: np.ndarray,
    top_m: np.ndarray,
    *,
    max_center_offset: float,
    max_height_diff: float,
    max_radius_m: float,
) -> dict[str, np.ndarray]:
    """The sphere fits of K point sets from their normal equations (see
    :func:`_sphere_normal_equations`: ``G`` (K, 4, 4), ``h`` (K, 4), ``b_norm`` (K,), point
    counts ``n`` (K,), centring means ``mu`` (K, 3)), with bounds on their distance to the
    least-squares fits, and whether those certainly fail the radius, centre-height and
    diameter tests of :func:`sphere_footprint` for heights ``top_m`` (K,).

    The bounds hold only where the normal equations are well conditioned (``decided``); there,
    the least-squares centre is within ``dc`` of ``center`` and its radius within
    [``r_lo``, ``r_hi``], and ``rejected`` says that every test fails by more than those
    bounds, so that the decision is the exact fit's. One stacked ``eigvalsh`` and ``solve``
    for all K.

    Returns
    -------
    dict of str to ndarray
        ``decided``, ``rejected`` (K,) bool; ``center`` (K, 3), ``r0``, ``r_lo``, ``r_hi``,
        ``dc`` (K,) float (NaN where not decided).
    """
    k_all = len(G)
    out = {
        "decided": np.zeros(k_all, dtype=bool),
        "rejected": np.zeros(k_all, dtype=bool),
        "center": np.full((k_all, 3), np.nan),
        **{key: np.full(k_all, np.nan) for key in ("r0", "r_lo", "r_hi", "dc")},
    }
    if k_all == 0:
        return out
    finite = np.isfinite(G).all(axis=(1, 2)) & np.isfinite(h).all(axis=1)
    idx = np.flatnonzero(finite)
    if len(idx) == 0:
        return out
    w = np.linalg.eigvalsh(G[idx])
    ok = np.isfinite(w).all(axis=1) & (w[:, 0] > 0) & (w[:, -1] <= 1e8 * w[:, 0])
    idx, w = idx[ok], w[ok]
    if len(idx) == 0:
        return out
    try:
        sol = np.linalg.solve(G[idx], h[idx][:, :, None])[:, :, 0]
    except np.linalg.LinAlgError:  # pragma: no cover - a well-conditioned G is not singular
        return out
    with np.errstate(all="ignore"):
        norm_x = np.sqrt((sol * sol).sum(axis=1))
        # forward error of the normal equations with their residual term, kappa(A)^2 n eps
        # (2 + |b| / (|A| |x|)), times 10 (that also covers lstsq's own, smaller, error)
        kappa2 = w[:, -1] / w[:, 0]
        rel = 10.0 * kappa2 * n[idx] * np.finfo(np.float64).eps
        rel *= 2.0 + b_norm[idx] / (np.sqrt(w[:, -1]) * norm_x)
        dc = rel * norm_x
        c = sol[:, :3]
        r2 = sol[:, 3] + (c * c).sum(axis=1)
        e2 = dc + 2.0 * np.sqrt((c * c).sum(axis=1)) * dc + dc * dc
        r0 = np.sqrt(np.maximum(r2, 0.0))
        r_lo = np.sqrt(np.maximum(r2 - e2, 0.0))
        r_hi = np.sqrt(np.maximum(r2 + e2, 0.0))
        dr = np.maximum(r_hi - r0, r0 - r_lo)
        cz = c[:, 2] + mu[idx, 2]
        top = top_m[idx]
        fails = (
            (r_lo > max_radius_m)
            | (r_hi <= 0.0)
            | (np.abs(cz - r0) - dc - dr > max_center_offset * r_hi)
            | (np.abs(2.0 * r0 - top) - 2.0 * dr > max_height_diff * top)
        )
        decided = np.isfinite(norm_x) & (norm_x != 0) & (dc < 1e-4)
    idx, d = idx[decided], decided
    out["decided"][idx] = True
    out["rejected"][idx] = fails[d]
    out["center"][idx] = c[d] + mu[idx]
    for key, v in (("r0", r0), ("r_lo", r_lo), ("r_hi", r_hi), ("dc", dc)):
        out[key][idx] = v[d]
    return out


def _sphere_shape_surely_rejected(
    cols: tuple[np.ndarray, np.ndarray, np.ndarray],
    center: np.ndarray,
    r0: float,
    r_lo: float,
    r_hi: float,
    dc: float,
    *,
    max_residual: float,
    min_span_rad: float,
) -> bool:
    """Whether the exact sphere fit of points (their x, y, z columns (N,)) certainly fails the
    residual or the angular-span test of :func:`sphere_footprint`, given a fit ``center``
    (3,), ``r0`` whose least-squares fit is within ``dc`` of the centre and within
    [``r_lo``, ``r_hi``] of the radius (see :func:`_sphere_screen`).

    Every point's radial residual moves by at most ``dc`` + the radius bound between the two
    fits, so does every order statistic of them, and the lower median is at most the median;
    seen from a centre ``dc`` away, every point's direction turns by at most
    asin(dc / (its distance - dc)), and points inside a sector of angle w span at most w.
    """
    x, y, z = cols
    dx, dy = x - center[0], y - center[1]
    rho2 = dx * dx
    rho2 += dy * dy
    dz = z - center[2]
    d = dz * dz
    d += rho2
    np.sqrt(d, out=d)
    # rounding of the residuals here and in the exact test: far below a micron
    slack = 1e-12 + 16.0 * np.finfo(np.float64).eps * (float(d.max()) + r_hi)
    d -= r0
    np.abs(d, out=d)
    lower_median = _kth(d, (len(x) - 1) // 2)
    dr = max(r_hi - r0, r0 - r_lo)
    if lower_median - (dc + dr) - slack > max_residual * r_hi:
        return True
    # a sector holding every point's direction, around the direction of their mean
    ax, ay = float(dx.mean()), float(dy.mean())
    if ax == 0.0 and ay == 0.0:
        return False
    rho_min = float(np.sqrt(rho2.min()))
    if not rho_min > 4.0 * dc:
        return False
    turn = float(np.arcsin(dc / (rho_min - dc)))
    phi = np.arctan2(dy * ax - dx * ay, dx * ax + dy * ay)
    width = float(phi.max() - phi.min())
    return width + 2.0 * turn + 1e-9 < min_span_rad


def _spheres_surely_rejected(
    G: np.ndarray,
    h: np.ndarray,
    b_norm: np.ndarray,
    n: np.ndarray,
    mu: np.ndarray,
    top_m: np.ndarray,
    *,
    max_center_offset: float,
    max_height_diff: float,
    max_radius_m: float,
) -> np.ndarray:
    """(K,) bool: ``rejected`` of :func:`_sphere_screen`."""
    return _sphere_screen(
        G,
        h,
        b_norm,
        n,
        mu,
        top_m,
        max_center_offset=max_center_offset,
        max_height_diff=max_height_diff,
        max_radius_m=max_radius_m,
    )["rejected"]


def _sphere_surely_rejected(
    cols: tuple[np.ndarray, np.ndarray, np.ndarray],
    top_m: float,
    *,
    max_center_offset: float,
    max_height_diff: float,
    max_radius_m: float,
) -> bool:
    """Whether the least-squares sphere through points (their x, y, z columns, (N,) each)
    certainly fails the radius, centre-height and diameter tests of :func:`sphere_footprint`
    (False: not certain); :func:`_spheres_surely_rejected` for one point set.
    """
    G, h, b_norm, mu = _sphere_normal_equations(cols)
    return bool(
        _spheres_surely_rejected(
            G[None],
            h[None],
            np.array([b_norm]),
            np.array([len(cols[0])]),
            mu[None],
            np.array([top_m]),
            max_center_offset=max_center_offset,
            max_height_diff=max_height_diff,
            max_radius_m=max_radius_m,
        )[0]
    )


def _angular_span(xy: np.ndarray, center: np.ndarray) -> float:
    """Angle (radians) covered by (N, 2) points seen from ``center`` (2π minus the largest
    empty gap)."""
    a = np.sort(np.arctan2(xy[:, 1] - center[1], xy[:, 0] - center[0]))
    gaps = np.diff(np.r_[a, a[0] + 2 * np.pi])
    return float(2 * np.pi - gaps.max())


def sphere_footprint(
    points_table_m: np.ndarray,
    top_m: float,
    *,
    max_residual: float = 0.07,
    max_center_offset: float = 0.35,
    max_height_diff: float = 0.25,
    min_span_rad: float = np.radians(100.0),
    max_radius_m: float = 0.15,
) -> tuple[np.ndarray, float] | None:
    """Centre and radius of a sphere resting on the table, or None when the points are not one.

    One view sees the front half of a ball; its footprint's extents stop short at the back
    and the sides (grazing points are lost to mixed pixels), so the rectangle's centre is
    pulled ~14 mm towards the camera (simulated Kinect v2, 50 scenes). The visible half still
    fixes the sphere: a least-squares sphere through the points above a quarter of the height
    gives the centre. The points are taken as a sphere resting on the table when the median
    radial residual is at most ``max_residual`` of the radius, the centre's height is within
    ``max_center_offset`` radii of the radius, the diameter within ``max_height_diff`` of the
    height, the points spread over at least ``min_span_rad`` around the centre in the table
    plane and the radius is at most ``max_radius_m`` (no box or upright cylinder of the 50
    simulated scenes passes; there ToF noise makes their faces fit a sphere with residuals
    of 10 % of the radius and more). (A circle fit to an upright cylinder's wall was tried
    too: on those scenes its centre was worse than the rectangle's, 4.8 vs 3.8 mm.)

    Parameters
    ----------
    points_table_m : ndarray, (N, 3) float
        The object's points, table frame, metres.
    top_m : float
        Its height.

    Returns
    -------
    (center_xy (2,), radius) or None
    """
    pts = points_table_m
    if len(pts) < 60 or top_m <= 0:
        return None
    return _sphere_on(
        pts,
        top_m,
        pts[:, 2] >= 0.25 * top_m,
        None,
        max_residual=max_residual,
        max_center_offset=max_center_offset,
        max_height_diff=max_height_diff,
        min_span_rad=min_span_rad,
        max_radius_m=max_radius_m,
    )


def _upper_columns(pts: np.ndarray, sel: np.ndarray) -> tuple[np.ndarray, ...]:
    """The x, y, z columns (N,) of the selected rows of (M, 3) points."""
    return np.compress(sel, pts[:, 0]), np.compress(sel, pts[:, 1]), np.compress(sel, pts[:, 2])


def _sphere_on(
    pts: np.ndarray,
    top_m: float,
    sel: np.ndarray,
    cols: tuple[np.ndarray, ...] | None,
    *,
    max_residual: float = 0.07,
    max_center_offset: float = 0.35,
    max_height_diff: float = 0.25,
    min_span_rad: float = np.radians(100.0),
    max_radius_m: float = 0.15,
) -> tuple[np.ndarray, float] | None:
    """:func:`sphere_footprint` given its points above a quarter of the height (``sel``, and
    their columns ``cols`` when already gathered)."""
    n_sel = int(np.count_nonzero(sel))
    if n_sel < 40:
        return None
    # the screen costs ~60 us, lstsq as much on 500 points and 10x more on 10 000
    if n_sel >= 500 and _sphere_surely_rejected(
        _upper_columns(pts, sel) if cols is None else cols,
        top_m,
        max_center_offset=max_center_offset,
        max_height_diff=max_height_diff,
        max_radius_m=max_radius_m,
    ):
        return None
    return _sphere_accept(
        np.compress(sel, pts, axis=0),
        top_m,
        max_residual=max_residual,
        max_center_offset=max_center_offset,
        max_height_diff=max_height_diff,
        min_span_rad=min_span_rad,
        max_radius_m=max_radius_m,
    )


def _sphere_accept(
    upper: np.ndarray,
    top_m: float,
    *,
    max_residual: float,
    max_center_offset: float,
    max_height_diff: float,
    min_span_rad: float,
    max_radius_m: float,
) -> tuple[np.ndarray, float] | None:
    """The exact tests of :func:`sphere_footprint` on its points above a quarter of the height
    (``upper`` (N, 3), C-contiguous)."""
    c3, rs = _sphere_fit(upper)
    if not (
        0 < rs <= max_radius_m
        and abs(c3[2] - rs) <= max_center_offset * rs
        and abs(2 * rs - top_m) <= max_height_diff * top_m
    ):
        return None
    res = np.abs(np.linalg.norm(upper - c3, axis=1) - rs)
    if np.median(res) > max_residual * rs or _angular_span(upper[:, :2], c3[:2]) < min_span_rad:
        return None
    return c3[:2], rs


def fit_footprint(
    points_table_m: np.ndarray,
    *,
    method: str = "pca",
    trim: float = 0.005,
    square_tol: float = 0.05,
    noise_sigma_m: float = 0.0,
    foot_share: float = 0.25,
    complete_round: bool = True,
) -> Footprint:
    """Fit Rs, El and the box of one object's points.

    Parameters
    ----------
    points_table_m : ndarray, (N, 3) float, N ≥ 3
        The object's points in the table frame (z = height above the table), metres.
    method : {"pca", "min-area"}
        How Rs is oriented: the points' principal axis, or the minimum-area rectangle.
    trim : float
        Share of points ignored at each end of every extent (flying pixels on the rims).
    square_tol : float
        Sides within this relative difference make a near-square footprint (see module doc).
    noise_sigma_m : float
        Depth noise (e.g. the table plane's RMS residual); when given, the height is the
        97.5th percentile of z minus 1.96 sigma instead of the trimmed maximum, which the
        noise's upper tail inflates by 2-3 sigma.
    foot_share : float
        Only points higher than this share of the height shape the footprint (vertical sides
        project onto it anyway; table noise at the object's foot does not).
    complete_round : bool
        A sphere resting on the table (see :func:`sphere_footprint`) gets the square
        circumscribing its fitted circle (side = the larger of the fitted diameter and the
        height; yaw 0: the side along table X) instead of its visible points' extents, so
        that the hidden back half counts.

    Returns
    -------
    Footprint
    """
    pts = np.asarray(points_table_m, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 3:
        raise ValueError(f"need (N>=3, 3) points, got shape {pts.shape}")
    if method not in ("pca", "min-area"):
        raise ValueError(f"method must be 'pca' or 'min-area', got {method!r}")
    if noise_sigma_m > 0 and len(pts) >= 20:
        # The highest points of a flat top are its noise's upper tail: the 97.5th percentile of
        # a flat top is 1.96 sigma above it.
        top = _upper_quantile(pts[:, 2], 0.025) - 1.96 * noise_sigma_m
    elif trim > 0 and len(pts) >= 20:
        top = _upper_quantile(pts[:, 2], trim)
    else:
        top = float(pts[:, 2].max())
    # The footprint comes from the points above ``foot_share`` of the height: the lowest ones
    # include the table's own noise where it touches the object (it links to the object's
    # foot) and would widen the rectangle by a centimetre or more.
    height = max(top, 0.0)
    upper = pts[:, 2] >= foot_share * top
    n_upper = int(np.count_nonzero(upper))
    cols = None  # x, y, z of the points above foot_share of the height, when gathered
    if complete_round and len(pts) >= 60 and top > 0:
        # the sphere test looks at the points above a quarter of the height: with the default
        # foot_share, the footprint's points
        shared = foot_share == 0.25
        sel = upper if shared else pts[:, 2] >= 0.25 * top
        if n_upper >= 40 and shared:
            cols = _upper_columns(pts, upper)
        rnd = _sphere_on(pts, top, sel, cols)
        if rnd is not None:
            return _sphere_box(rnd[0], rnd[1], height)
    if n_upper < 3:
        xy = pts[:, :2]
    elif cols is not None:
        xy = np.stack([cols[0], cols[1]], axis=1)
    else:
        xy = np.compress(upper, pts[:, :2], axis=0)
    yaw = pca_yaw(xy) if method == "pca" else min_area_yaw(xy)
    return _rectangle_box(
        xy[:, 0],
        xy[:, 1],
        lambda: min_area_yaw(xy),
        yaw,
        top,
        method=method,
        trim=trim,
        square_tol=square_tol,
    )


# a footprint's numbers before its arrays: centre x, y, yaw (as given to rectangle_corners),
# length, width, height, semi-axes a, b
_Box = tuple[float, float, float, float, float, float, float, float]


def _sphere_params(c_xy: np.ndarray, r: float, height: float) -> _Box:
    """The footprint of a sphere fitted with centre ``c_xy`` (2,), radius ``r``."""
    # the fitted radius runs short of the true one by the mixed pixels at the silhouette; the
    # height (the sphere's top) is the other estimate of the diameter
    d = max(2.0 * r, height)
    r = d / 2
    return (c_xy[0], c_xy[1], 0.0, d, d, height, SQRT2 * r, SQRT2 * r)


def _sphere_box(c_xy: np.ndarray, r: float, height: float) -> Footprint:
    """The footprint of a sphere fitted with centre ``c_xy`` (2,), radius ``r``."""
    return _footprint(_sphere_params(c_xy, r, height))


def _footprint(b: _Box) -> Footprint:
    cx, cy, yaw, length, width, height, sa, sb = b
    return Footprint(
        center_m=np.array([cx, cy, height / 2]),
        yaw_rad=float(yaw),
        size_m=np.array([length, width, height]),
        corners_m=rectangle_corners(np.array([cx, cy]), yaw, length, width),
        ellipse_semi_axes_m=np.array([sa, sb]),
    )


def _footprints(boxes: list[_Box]) -> list[Footprint]:
    """:func:`_footprint` of each box, the arrays of all made at once (the same numbers: the
    same element-wise operations, and one stacked matmul doing each box's 4x2 by 2x2 one of
    :func:`rectangle_corners`)."""
    k = len(boxes)
    if k == 0:
        return []
    cx = np.array([b[0] for b in boxes], dtype=np.float64)
    cy = np.array([b[1] for b in boxes], dtype=np.float64)
    center = np.empty((k, 3))
    center[:, 0] = cx
    center[:, 1] = cy
    center[:, 2] = [b[5] / 2 for b in boxes]
    size = np.empty((k, 3))
    size[:, 0] = [b[3] for b in boxes]
    size[:, 1] = [b[4] for b in boxes]
    size[:, 2] = [b[5] for b in boxes]
    semi = np.array([[b[6], b[7]] for b in boxes], dtype=np.float64)
    R = np.empty((k, 2, 2))
    R[:, 0, 0] = R[:, 1, 1] = [np.cos(b[2]) for b in boxes]
    R[:, 1, 0] = [np.sin(b[2]) for b in boxes]
    R[:, 0, 1] = -R[:, 1, 0]
    local = np.empty((k, 4, 2))
    local[:] = [[1, -1], [1, 1], [-1, 1], [-1, -1]]
    half = np.empty((k, 1, 2))
    half[:, 0, 0] = [b[3] / 2 for b in boxes]
    half[:, 0, 1] = [b[4] / 2 for b in boxes]
    local *= half
    corners = np.matmul(local, R.transpose(0, 2, 1))
    corners += np.stack([cx, cy], axis=1)[:, None, :]
    return [
        Footprint(
            center_m=center[i],
            yaw_rad=float(b[2]),
            size_m=size[i],
            corners_m=corners[i],
            ellipse_semi_axes_m=semi[i],
        )
        for i, b in enumerate(boxes)
    ]


def _rectangle_box(
    x: np.ndarray,
    y: np.ndarray,
    min_area: Callable[[], float],
    yaw: float,
    top: float,
    *,
    method: str,
    trim: float,
    square_tol: float,
) -> Footprint:
    """Rs and the box of footprint points (their x, y columns (N,)) along the axes at ``yaw``;
    ``min_area()`` is their :func:`min_area_yaw`, for a near-square footprint."""
    return _footprint(
        _rectangle_params(x, y, min_area, yaw, top, method=method, trim=trim, square_tol=square_tol)
    )


def _rectangle_params(
    x: np.ndarray,
    y: np.ndarray,
    min_area: Callable[[], float],
    yaw: float,
    top: float,
    *,
    method: str,
    trim: float,
    square_tol: float,
) -> _Box:
    """The numbers of :func:`_rectangle_box`."""
    u0, u1, v0, v1 = _extents(x, y, yaw, trim)
    length, width = float(u1 - u0), float(v1 - v0)
    if method == "pca" and abs(length - width) <= 2 * square_tol * max(length, width):
        # A near-square footprint has no principal axis: PCA's direction is noise there, and
        # the rectangle along it is too big; the minimum-area rectangle finds the sides.
        yaw = min_area()
        u0, u1, v0, v1 = _extents(x, y, yaw, trim)
        length, width = float(u1 - u0), float(v1 - v0)
    c, s = np.cos(yaw), np.sin(yaw)
    cu, cv = (u0 + u1) / 2, (v0 + v1) / 2
    center_x, center_y = cu * c - cv * s, cu * s + cv * c
    if width > length:
        length, width = width, length
        yaw = canonical_yaw(yaw + np.pi / 2)
    if length - width <= square_tol * length:
        # near-square: the side nearest the table X axis, both sides the longer
        if abs(yaw) > np.pi / 4:
            yaw = canonical_yaw(yaw + np.pi / 2)
        width = length
    height = max(top, 0.0)
    return (center_x, center_y, yaw, length, width, height, SQRT2 * length / 2, SQRT2 * width / 2)


# the sphere test's limits as fit_footprint uses them (sphere_footprint's defaults)
_SPHERE_LIMITS = {
    "max_residual": 0.07,
    "max_center_offset": 0.35,
    "max_height_diff": 0.25,
    "min_span_rad": np.radians(100.0),
    "max_radius_m": 0.15,
}
_SCREEN_LIMITS = {
    k: _SPHERE_LIMITS[k] for k in ("max_center_offset", "max_height_diff", "max_radius_m")
}


def _batch_pca_yaws(
    xu: np.ndarray,
    yu: np.ndarray,
    su: np.ndarray,
    nu: np.ndarray,
    *,
    cell_m: float = 0.003,
    d: np.ndarray | None = None,
) -> list[float]:
    """:func:`pca_yaw` of K point sets at once: rows ``su[k]:su[k] + nu[k]`` of the columns
    ``xu``, ``yu`` (N,) (each set ≥ 1 point, the sets tiling the columns in order).

    The same numbers as K calls: the grid cells of every set are found in one pass over all
    points (one occupancy array, the sets' grids side by side), each set's occupied cells are
    listed in the same order as :func:`pca_yaw` lists them, and their PCA is
    :func:`_points_pca_yaw`'s, step by step: the mean of an (n, 2) array is a sequential sum
    of each column (numpy reduces such an array row by row), the same as a cumulative sum of
    the column; the centred cells are the same (n, 2) arrays and their column products the
    same strided dot products. ``d`` (2, N), when given, holds each point's x and y minus its
    set's minima (the first step of :func:`pca_yaw`).
    """
    if d is None:
        mn = np.stack([np.minimum.reduceat(xu, su), np.minimum.reduceat(yu, su)])
        d = np.stack([xu, yu]) - np.repeat(mn, nu, axis=1)
    f = d[0] / cell_m
    key = f.astype(np.int64)  # pca_yaw's ij[:, 0], then the cell's key
    np.divide(d[1], cell_m, out=f)
    iy = f.astype(np.int64)
    nx = np.maximum.reduceat(key, su) + 1
    ny = np.maximum.reduceat(iy, su) + 1
    size = nx * ny
    grid = size <= 4_000_000  # pca_yaw's limit: beyond it, the points' own PCA
    size_g = np.where(grid, size, 0)
    off = np.cumsum(size_g) - size_g
    total = int(size_g.sum())

    def xy(k: int) -> np.ndarray:
        a = int(su[k])
        return np.stack([xu[a : a + nu[k]], yu[a : a + nu[k]]], axis=1)

    if total > 16_000_000:  # a few huge sparse clouds: one set at a time
        return [pca_yaw(xy(k), cell_m=cell_m) for k in range(len(su))]
    key *= np.repeat(ny, nu)
    key += iy
    key += np.repeat(off, nu)
    if not grid.all():
        key = key[np.repeat(grid, nu)]
    occupied = np.zeros(total, dtype=bool)
    occupied[key] = True
    keys = np.flatnonzero(occupied)
    cs = np.searchsorted(keys, off)
    cn = np.searchsorted(keys, off + size_g) - cs
    keys -= np.repeat(off, cn)
    cx, cy = np.divmod(keys, np.repeat(ny, cn))
    cells = np.empty((len(keys), 2))
    cells[:, 0] = cx
    cells[:, 1] = cy
    cells *= cell_m
    f2 = np.empty((2, len(keys)))  # the cells' columns, as rows
    np.multiply(cx, cell_m, out=f2[0])
    np.multiply(cy, cell_m, out=f2[1])
    out = []
    for k in range(len(su)):
        m = int(cn[k])
        if not grid[k] or m < 3:
            out.append(_points_pca_yaw(xy(k)))
            continue
        a = int(cs[k])
        mean = np.add.accumulate(f2[:, a : a + m], axis=1)[:, m - 1] / m
        q = cells[a : a + m] - mean
        cxx = float(q[:, 0] @ q[:, 0])
        cyy = float(q[:, 1] @ q[:, 1])
        cxy = float(q[:, 0] @ q[:, 1])
        out.append(canonical_yaw(0.5 * np.arctan2(2.0 * cxy, cxx - cyy)))
    return out


def fit_footprints(
    points_table_m: np.ndarray,
    starts: np.ndarray,
    ends: np.ndarray,
    *,
    method: str = "pca",
    trim: float = 0.005,
    square_tol: float = 0.05,
    noise_sigma_m: float = 0.0,
    foot_share: float = 0.25,
    complete_round: bool = True,
) -> list[Footprint]:
    """:func:`fit_footprint` of many objects at once, with the same results.

    Object k is rows ``starts[k]:ends[k]`` of ``points_table_m``. The per-point work of all
    objects is done in a few passes over all points (the height thresholds, the selection
    of the points above ``foot_share`` of the height, the footprint grid of :func:`pca_yaw`),
    and the sphere test's screen is decided for all objects by one stacked solve, for every
    object with 40 points and more (:func:`fit_footprint` screens from 500 on, where it saves
    time one object at a time); what decides each object's numbers (order statistics, the
    exact sphere fit, the PCA of its cells, the rectangle) is the same code on the same
    arrays as in :func:`fit_footprint`. Objects whose upper points are fewer than 3, and all
    objects when ``foot_share`` is not 0.25, go through :func:`fit_footprint` itself.

    Parameters
    ----------
    points_table_m : ndarray, (M, 3) float
        Points of all objects, table frame, metres.
    starts, ends : ndarray, (K,) int
        Each object's rows; every object needs at least 3 points.
    method, trim, square_tol, noise_sigma_m, foot_share, complete_round
        As for :func:`fit_footprint`.

    Returns
    -------
    list of Footprint
        One per object, in order.
    """
    pts = np.asarray(points_table_m)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"need (M, 3) points, got shape {pts.shape}")
    if method not in ("pca", "min-area"):
        raise ValueError(f"method must be 'pca' or 'min-area', got {method!r}")
    starts = np.asarray(starts, dtype=np.int64)
    ends = np.asarray(ends, dtype=np.int64)
    n = ends - starts
    if len(n) == 0:
        return []
    if n.min() < 3:
        raise ValueError(f"every object needs at least 3 points, got {int(n.min())}")
    tiled = starts[0] == 0 and ends[-1] == len(pts) and np.array_equal(starts[1:], ends[:-1])
    if not tiled:  # gather the objects' rows next to each other
        lo = np.cumsum(n) - n
        pts = pts[np.arange(int(n.sum())) + np.repeat(starts - lo, n)]
        starts, ends = lo, lo + n
    K = len(n)
    if pts.dtype != np.float32:  # float32 points stay so: every step converts what it reads
        pts = np.asarray(pts, dtype=np.float64)

    def reference(k: int) -> Footprint:
        return fit_footprint(
            np.asarray(pts[starts[k] : ends[k]], dtype=np.float64),
            method=method,
            trim=trim,
            square_tol=square_tol,
            noise_sigma_m=noise_sigma_m,
            foot_share=foot_share,
            complete_round=complete_round,
        )

    if foot_share != 0.25:
        return [reference(k) for k in range(K)]
    tops = []
    upper = np.empty(len(pts), dtype=bool)
    n_upper = np.empty(K, dtype=np.int64)
    zc = np.ascontiguousarray(pts[:, 2])
    for k in range(K):
        z = zc[starts[k] : ends[k]]
        if noise_sigma_m > 0 and n[k] >= 20:
            top = _upper_quantile(z, 0.025) - 1.96 * noise_sigma_m
        elif trim > 0 and n[k] >= 20:
            top = _upper_quantile(z, trim)
        else:
            top = float(z.max())
        tops.append(top)
        # compared in float64, as fit_footprint does
        up = np.greater_equal(z, np.float64(foot_share * top), out=upper[starts[k] : ends[k]])
        n_upper[k] = np.count_nonzero(up)
    batch = n_upper >= 3
    fits: list[Footprint | _Box | None] = [None] * K
    for k in np.flatnonzero(~batch):
        fits[k] = reference(int(k))
        upper[starts[k] : ends[k]] = False
    ib = np.flatnonzero(batch)
    if len(ib) == 0:
        return fits  # type: ignore[return-value]
    nu = n_upper[ib]
    su = np.cumsum(nu) - nu
    U = np.empty((3, int(nu.sum())))  # x, y, z of the points above foot_share of the height
    for c in range(2):
        U[c] = pts[:, c][upper]
    U[2] = zc[upper]
    xu, yu = U[0], U[1]
    # each point minus its object's minima: pca_yaw's first step, and the sphere screen's
    # centring (any centre will do there)
    mn = np.minimum.reduceat(U, su, axis=1)
    D = np.empty_like(U)
    for j in range(len(ib)):
        r = slice(int(su[j]), int(su[j] + nu[j]))
        np.subtract(U[:, r], mn[:, j : j + 1], out=D[:, r])

    def rows(j: int) -> slice:
        return slice(int(su[j]), int(su[j] + nu[j]))

    if complete_round:
        cand = [j for j, k in enumerate(ib) if n[k] >= 60 and tops[k] > 0 and nu[j] >= 40]
        if cand:
            G, h, b_norm = _centred_sphere_normal_equations(D, su, nu, cand)
            scr = _sphere_screen(
                G,
                h,
                b_norm,
                nu[cand].astype(np.float64),
                np.ascontiguousarray(mn[:, cand].T),
                np.array([tops[ib[j]] for j in cand], dtype=np.float64),
                **_SCREEN_LIMITS,
            )
            for i, j in enumerate(cand):
                if scr["rejected"][i]:
                    continue
                r = rows(j)
                if scr["decided"][i] and _sphere_shape_surely_rejected(
                    U[:, r],
                    scr["center"][i],
                    float(scr["r0"][i]),
                    float(scr["r_lo"][i]),
                    float(scr["r_hi"][i]),
                    float(scr["dc"][i]),
                    max_residual=_SPHERE_LIMITS["max_residual"],
                    min_span_rad=_SPHERE_LIMITS["min_span_rad"],
                ):
                    continue
                top = tops[ib[j]]
                rnd = _sphere_accept(np.ascontiguousarray(U[:, r].T), top, **_SPHERE_LIMITS)
                if rnd is not None:
                    fits[ib[j]] = _sphere_params(rnd[0], rnd[1], max(top, 0.0))
    left = [j for j, k in enumerate(ib) if fits[k] is None]
    if method == "pca":
        if len(left) == len(ib):
            yaws = _batch_pca_yaws(xu, yu, su, nu, d=D[:2])
        else:
            keep = np.repeat(np.isin(np.arange(len(ib)), left), nu)
            nl = nu[left]
            yl = _batch_pca_yaws(xu[keep], yu[keep], np.cumsum(nl) - nl, nl, d=D[:2][:, keep])
            yaws = dict(zip(left, yl, strict=True))
    for j in left:
        r = rows(j)
        x, y = xu[r], yu[r]

        def min_area(x=x, y=y) -> float:
            return _min_area_yaw_cols(x, y)

        yaw = yaws[j] if method == "pca" else min_area()
        fits[ib[j]] = _rectangle_params(
            x, y, min_area, yaw, tops[ib[j]], method=method, trim=trim, square_tol=square_tol
        )
    boxes = _footprints([fits[k] for k in ib])  # type: ignore[misc]
    for k, f in zip(ib, boxes, strict=True):
        fits[k] = f
    return fits  # type: ignore[return-value]
