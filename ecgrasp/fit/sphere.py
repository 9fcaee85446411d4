"""A sphere resting on the table, from the points one view sees of it (its front half).

:func:`sphere_footprint` is the exact test; the screens (:func:`_sphere_screen` and the
others) bound the least-squares fit from the normal equations, so that they reject only what
the exact test would reject, for many objects at once (``fit_footprints``). What they and
the free fit's tests reject gets a second look by the sphere resting on the table
(:func:`_resting_accept`); what either accepts is footprinted by :func:`resting_sphere`. What
both reject once the resting fit has settled gets a third look, given the frame it was seen
in: a ball hidden in part behind nearer objects (``hidden_ball.py``).
"""

from __future__ import annotations

import math

import numpy as np

from ecgrasp.stats import kth_smallest, median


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
    q = U - mu[:, None]
    G = np.empty((4, 4))
    h = np.empty(4)
    b_norm, b_sum = _centred_products(q, G, h)
    G[:3, 3] = G[3, :3] = 2.0 * q.sum(axis=1)
    G[3, 3] = n
    h[3] = b_sum
    return G, h, b_norm, mu


def _centred_products(q: np.ndarray, g: np.ndarray, h: np.ndarray) -> tuple[float, float]:
    """The point products of the normal equations of a point set ``q`` (3, n), already centred:
    writes ``g[:3, :3]`` (4 qqᵀ) and ``h[:3]`` (2 q b) for b = |q|^2, returns ``|b|`` and the sum
    of b (see :func:`_sphere_normal_equations`)."""
    n = q.shape[1]
    if n <= 2000:  # small: one 4x4 matmul of [q; b] is quicker than ten dot products
        W = np.empty((4, n))
        W[:3] = q
        b = np.einsum("ij,ij->j", q, q, out=W[3])
        M = W @ W.T
        g[:3, :3] = 4.0 * M[:3, :3]
        h[:3] = 2.0 * M[:3, 3]
        return float(np.sqrt(M[3, 3])), float(b.sum())
    b = np.einsum("ij,ij->j", q, q)
    dot = _dot if n <= 10_000 else _einsum_dot
    for r in range(3):
        for c in range(r, 3):
            g[r, c] = g[c, r] = 4.0 * dot(q[r], q[c])
        h[r] = 2.0 * dot(q[r], b)
    return float(np.sqrt(dot(b, b))), float(b.sum())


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
        b_norm[i], b_sum = _centred_products(D[:, a : a + n], G[i], h[i])
        G[i, :3, 3] = G[i, 3, :3] = 2.0 * sums[:, j]
        G[i, 3, 3] = n
        h[i, 3] = b_sum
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
    lower_median = kth_smallest(d, (len(x) - 1) // 2)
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

    A ball is round in every view, and so must the points be (:func:`_round_in_every_view`):
    their footprint as long as the fitted diameter (0.65-1.25 of it) and at most 2.2 times as
    long as wide, and 90 % of them within 18 % of the radius of the sphere. Real sensors
    smooth flat faces far more than the simulated ToF noise: without these tests the upright
    mustard bottle of the real ``uois`` frame 1 (its front face fits a 0.166 m sphere with a
    6 % median residual, the face 0.091 m wide) and a tapered cup of frame 7 were spheres.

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
    limits = {
        "max_residual": max_residual,
        "max_center_offset": max_center_offset,
        "max_height_diff": max_height_diff,
        "min_span_rad": min_span_rad,
        "max_radius_m": max_radius_m,
    }
    upper = np.compress(sel, pts, axis=0)
    if n_sel >= 500 and _sphere_surely_rejected(
        _upper_columns(pts, sel) if cols is None else cols,
        top_m,
        max_center_offset=max_center_offset,
        max_height_diff=max_height_diff,
        max_radius_m=max_radius_m,
    ):
        return _resting_accept(upper, top_m, **limits)
    found = _sphere_accept(upper, top_m, **limits)
    return found if found is not None else _resting_accept(upper, top_m, **limits)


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
    if median(res) > max_residual * rs or _angular_span(upper[:, :2], c3[:2]) < min_span_rad:
        return None
    if not _round_in_every_view(upper, res, rs):
        return None
    centre, r = resting_sphere(upper, c3[:2], rs)
    if _flat_topped(upper, centre, r):
        return None
    return centre, r


#: Gauss-Newton steps of :func:`resting_sphere` at most, and the step (metres) that ends it
RESTING_MAX_STEPS = 20
RESTING_TOLERANCE_M = 1e-7
#: a resting fit whose radius leaves the free fit's by more than this share is not taken
RESTING_MAX_CHANGE = 0.25
#: the second look (:func:`_resting_accept`) judges every k-th point, at most this many
SECOND_LOOK_POINTS = 600
#: ... in at most this many Gauss-Newton steps (the balls of simulated scenes 150-199 settle in
#: 4-7; what is no ball often does not settle at all)
SECOND_LOOK_STEPS = 10


def resting_sphere(
    points_table_m: np.ndarray, center_xy_m: np.ndarray, radius_m: float
) -> tuple[np.ndarray, float]:
    """The sphere that rests on the table (its centre ``radius`` above the plane z = 0) and
    best fits the points: the least-squares geometric fit of ``(cx, cy, r)``, minimising
    ``sum((|p - (cx, cy, r)| - r)^2)`` by Gauss-Newton steps from the free fit's centre and
    radius.

    Why: one view sees the front half of a ball, and on half a sphere the radius and the
    centre's distance along the line of sight trade off against each other, so a free fit's
    radius follows the noise and runs short where the silhouette's mixed pixels pull the rim
    in. A ball on the table touches it, and fixing the centre's height by that removes the
    trade-off. Measured on the found balls of simulated scenes 150-199 (``bench``'s
    ``random_layout``, 8 objects, gaps 1-3 cm), diameter error median / p10 / p90 / mean
    absolute, mm: D435 ``near`` (85 balls) free fit -0.4 / -3.4 / +1.5 / 1.5, resting +0.2 /
    -0.5 / +1.1 / 0.5; D435 at the Kinect's stand-off (70) -1.8 / -6.0 / +1.1 / 2.7 against
    +0.5 / -0.8 / +2.0 / 1.0; Kinect v2 ``sd`` (56) -6.8 / -9.8 / -4.3 / 6.8 against
    +0.1 / -0.3 / +0.4 / 0.2. (The algebraic fit with the same constraint is biased by
    +0.8 to +7.6 mm: not used.)

    Parameters
    ----------
    points_table_m : ndarray, (N, 3) float
        The ball's points (those the sphere test took), table frame, metres.
    center_xy_m : ndarray, (2,) float
        The free fit's centre in the table plane, metres (the start).
    radius_m : float
        The free fit's radius, metres (the start).

    Returns
    -------
    (center_xy (2,) float64, radius float)
        The resting fit; the start when the steps do not settle, leave the numbers finite or
        move the radius by more than ``RESTING_MAX_CHANGE`` of it (no resting ball there).
    """
    x = _resting_fit(points_table_m, center_xy_m, radius_m)
    if x is not None and abs(x[2] - radius_m) <= RESTING_MAX_CHANGE * radius_m:
        return x[:2].copy(), float(x[2])
    return np.asarray(center_xy_m, dtype=np.float64)[:2].copy(), float(radius_m)


def _resting_fit(
    points_table_m: np.ndarray,
    center_xy_m: np.ndarray,
    radius_m: float,
    *,
    max_steps: int = RESTING_MAX_STEPS,
) -> np.ndarray | None:
    """(cx, cy, r) of :func:`resting_sphere`'s Gauss-Newton steps from the given start, or None
    when they do not settle within ``max_steps``, or leave the numbers finite and r > 0."""
    p = np.asarray(points_table_m, dtype=np.float64)
    x = np.array([center_xy_m[0], center_xy_m[1], radius_m], dtype=np.float64)
    for _ in range(max_steps):
        d = p - x  # (the centre is (cx, cy, r): x itself)
        dist = np.sqrt(np.einsum("ij,ij->i", d, d))
        if not float(dist.min()) > 0:
            return None
        res = dist - x[2]
        # d res / d (cx, cy, r) = (-dx / |d|, -dy / |d|, -dz / |d| - 1)
        J = -d / dist[:, None]
        J[:, 2] -= 1.0
        step = _solve3(J.T @ J, -(J.T @ res))
        if step is None:
            return None
        x += step
        if not all(math.isfinite(v) for v in x):
            return None
        if float(np.abs(step).max()) < RESTING_TOLERANCE_M:
            return x if x[2] > 0 else None
    return None


def _solve3(a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    """``a^-1 b`` for a (3, 3) ``a`` by its adjugate (a few microseconds where numpy's solve
    takes tens on so small a system); None when ``a`` is singular."""
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = a.tolist()
    c00, c01, c02 = a11 * a22 - a12 * a21, a12 * a20 - a10 * a22, a10 * a21 - a11 * a20
    det = a00 * c00 + a01 * c01 + a02 * c02
    if not (math.isfinite(det) and det != 0.0):
        return None
    inv = np.array(
        [
            [c00, a02 * a21 - a01 * a22, a01 * a12 - a02 * a11],
            [c01, a00 * a22 - a02 * a20, a02 * a10 - a00 * a12],
            [c02, a01 * a20 - a00 * a21, a00 * a11 - a01 * a10],
        ]
    )
    return (inv @ b) / det


def _upright_cylinder_residual(upper: np.ndarray, center_xy_m: np.ndarray, top_m: float) -> float:
    """The median distance of points (N, 3) to the upright cylinder about ``center_xy_m`` that
    they would be the side and top of (its radius the median distance from the axis of the
    points below 80 % of ``top_m``, its top at ``top_m``), over that radius: outside it, their
    distance from its side; inside, from its side or its top, the nearer."""
    rho = np.hypot(upper[:, 0] - center_xy_m[0], upper[:, 1] - center_xy_m[1])
    side = upper[:, 2] < 0.8 * top_m
    radius = float(np.median(rho[side] if np.count_nonzero(side) > 10 else rho))
    if not radius > 0:
        return float("inf")
    d = np.abs(rho - radius)
    inside = rho <= radius
    d[inside] = np.minimum(d[inside], np.abs(upper[inside, 2] - top_m))
    return float(np.median(d)) / radius


#: a ball's top is no flatter than this share of its sphere's fit there (:func:`_flat_topped`)
FLAT_TOP_RATIO = 0.5
#: ... judged on the points within this share of the radius from the axis, above the centre
FLAT_TOP_REACH = 0.6


def _flat_topped(points_table_m: np.ndarray, center_xy_m: np.ndarray, radius_m: float) -> bool:
    """Whether points (N, 3) taken for the resting sphere at ``center_xy_m`` of ``radius_m``
    have a flat top: where the sphere's crown would be (within :data:`FLAT_TOP_REACH` radii of
    its axis, above its centre), their heights' median deviation from their median is under
    :data:`FLAT_TOP_RATIO` of their median distance from the sphere (fewer than 10 points
    there: not judged).

    Why: the flat top and the side of an upright cup fit a sphere 20-30 mm wider than the cup
    well enough for the other tests (cups of 78-87 mm as balls of 97-120 mm: 2-3 in 100
    simulated scenes). Over its crown a ball's surface falls away (by 0.2 radii at 0.6 radii
    out) and a cup's top does not. Data (simulated scenes 150-299, D435 at both stand-offs,
    Kinect ``sd``; what the roundness tests pass): balls 0.38-5.8, 5th percentile 0.98 (the
    free fit's 518) and 0.59-2.1 (the second look's 47); cups 0.15-0.68, median 0.4 (26). Cups
    taken for balls, before → after: scenes 150-299 D435 ``near`` 3 → 0, 150-249 D435 at the
    Kinect's stand-off 2 → 2, ``sd`` 0 → 0; held out, scenes 500-599, 1 → 0, 3 → 1, 2 → 2;
    balls taken 261 → 259 of 271 (two oranges), 152 and 153 of 181 and 180 unchanged, and 139,
    124, 132 held out unchanged. The real frames: the tapered cup of ``uois`` frame 7 without
    colour, taken for a ball by the second look, 0.41: no ball now.
    """
    cx, cy = float(center_xy_m[0]), float(center_xy_m[1])
    p = points_table_m
    rho = np.hypot(p[:, 0] - cx, p[:, 1] - cy)
    crown = (rho < FLAT_TOP_REACH * radius_m) & (p[:, 2] > radius_m)
    if np.count_nonzero(crown) < 10:
        return False
    q = p[crown]
    z = q[:, 2]
    flat = median(np.abs(z - median(z)))
    d = q - [cx, cy, radius_m]
    on_sphere = median(np.abs(np.sqrt(np.einsum("ij,ij->i", d, d)) - radius_m))
    return flat < FLAT_TOP_RATIO * on_sphere


def second_look_fit(
    upper: np.ndarray, top_m: float, *, max_span_m: float
) -> tuple[np.ndarray, np.ndarray] | None:
    """The resting fit a second look judges: ``(q, x)``, every k-th of the points ``upper``
    (N, 3) (at most :data:`SECOND_LOOK_POINTS`: the statistics are settled by then) and the
    ``(cx, cy, r)`` that :func:`_resting_fit` settles on from their mean and half of ``top_m``
    in at most :data:`SECOND_LOOK_STEPS`; None when their footprint spans more than
    ``max_span_m`` along x or y (no ball that long, and not fitted) or no fit settles."""
    q = upper[:: max(1, -(-len(upper) // SECOND_LOOK_POINTS))]
    span = q[:, :2].max(axis=0) - q[:, :2].min(axis=0)
    if float(span.max()) > max_span_m:
        return None
    x = _resting_fit(q, q[:, :2].mean(axis=0), 0.5 * top_m, max_steps=SECOND_LOOK_STEPS)
    return None if x is None else (q, x)


def _resting_accept(
    upper: np.ndarray,
    top_m: float,
    **limits,
) -> tuple[np.ndarray, float] | None:
    """:func:`resting_look`'s verdict only."""
    return resting_look(upper, top_m, **limits)[0]


def resting_look(
    upper: np.ndarray,
    top_m: float,
    *,
    max_residual: float,
    max_height_diff: float,
    min_span_rad: float,
    max_radius_m: float,
    **_,
) -> tuple[tuple[np.ndarray, float] | None, tuple[np.ndarray, np.ndarray] | None]:
    """The second look at points (N, 3) whose free sphere failed the tests: the sphere resting
    on the table from a start of the height's radius, judged by the same tests (its radius, its
    diameter against the height, its median residual, the points' span around its centre and
    :func:`_round_in_every_view`; the centre's height is the radius by construction), and it
    must explain them better than an upright cylinder does (:func:`_upright_cylinder_residual`
    above the sphere's median residual, both over the radius).

    Why: a ball partly hidden behind another object, or far from a time-of-flight camera, shows
    a cap too small or too noisy for the free fit, whose radius and centre then follow the
    noise (Kinect v2 at 1.1-1.7 m: 64 mm for a 75 mm apple, its centre 1.36 radii up, the
    median residual 0.069 of the radius) while the resting fit gives the ball (75.4 mm). An
    upright cup's flat top and side fit a resting sphere 20-30 mm wider than the cup as well
    as such a cap by the tests alone; the cylinder explains them better.

    Returns the verdict (centre (2,), radius, or None) and the fit it judged, ``(q, x)``: the
    points judged (K, 3) and the settled ``(cx, cy, r)`` (None when none settled), which the
    look at a ball hidden in part judges again (``hidden_ball.py``).
    """
    if len(upper) < 40 or not top_m > 0:
        return None, None
    # judged on every k-th point (the look runs on most objects, which are no balls), then
    # fitted on all of them; a ball's footprint is at most ROUND_MAX_EXTENT of a diameter
    # within max_height_diff of the height: a longer one is no ball, and is not fitted
    fitted = second_look_fit(
        upper, top_m, max_span_m=ROUND_MAX_EXTENT * top_m / (1.0 - max_height_diff)
    )
    if fitted is None:
        return None, None
    q, x = fitted
    c_xy, r = x[:2].copy(), float(x[2])
    if not (r <= max_radius_m and abs(2 * r - top_m) <= max_height_diff * top_m):
        return None, fitted
    res = np.abs(np.linalg.norm(q - x, axis=1) - r)
    med = median(res)
    if med > max_residual * r:
        return None, fitted
    span = _angular_span(q[:, :2], c_xy)
    if span < min_span_rad and not (span >= ROUND_TIGHT_MIN_SPAN_RAD and _fits_tightly(res, r)):
        return None, fitted
    if not _round_in_every_view(q, res, r):
        return None, fitted
    if _upright_cylinder_residual(q, c_xy, top_m) <= med / r:
        return None, fitted
    if _flat_topped(q, c_xy, r):
        return None, fitted
    if len(q) == len(upper):
        return (c_xy, r), fitted
    return resting_sphere(upper, c_xy, r), fitted


#: The roundness tests of :func:`_round_in_every_view` (see :func:`sphere_footprint`).
#: Data: (1) the tests' own forward model (``tests/fit/viewed_objects.py``: 60 seeded views
#: each, 5 camera poses, mask points with their flying pixels): the balls (6-14 cm) that the
#: tests above accept, 56 of 60, have a visible footprint 0.77-1.11 of the fitted diameter long
#: (the fit runs short of the true radius by the rim's mixed pixels), 1.01-1.41 times as long
#: as wide, and 90 % of their points within 0.05-0.14 radii of the sphere; lying cylinders
#: 1.0-3.5 diameters long, boxes, cubes and upright cylinders never pass the tests above.
#: (2) The 60 balls the tests above accept in the segmented simulated scenes 0-49 (the
#: benchmark's): length 0.74-1.05, aspect up to 2.13 (a ball partly hidden behind another
#: object), 90th percentile up to 0.173 radii; all 60 still pass. (3) The real objects the tests
#: above accepted although no ball: the upright mustard bottle of ``uois`` frame 1 (length
#: 0.55 of the fitted diameter; aspect 1.94), a tapered cup in frame 7 (90th percentile 0.186
#: radii: rejected, with little margin; its completed square was close to its footprint
#: anyway); the mustard bottles of ``uois`` frames 0, 2, 3 and the ``6dof-graspnet`` frame
#: have length 0.47-0.52, aspect 2.3-2.9.
ROUND_MIN_EXTENT = 0.65  # visible footprint's length / fitted diameter, at least
ROUND_MAX_EXTENT = 1.25  # ... and at most: a longer object is no ball of that radius
ROUND_MAX_ASPECT = 2.2  # visible footprint's length / width, at most (a half disc is 2:1)
#: ... or at most this where the points fit the sphere tightly (90 % within ROUND_TIGHT_Q90 and
#: half within ROUND_TIGHT_MEDIAN radii): a ball partly hidden behind a nearer object shows a
#: strip of its front half. Data (simulated scenes 150-299, D435 at both stand-offs, Kinect v2
#: ``sd``): of the balls failing the roundness tests by their aspect alone, those hidden in part
#: read aspects 2.4-2.5 at 90th percentiles 0.038-0.067 and medians 0.016-0.019 radii (scenes
#: 260 and 268: the target apple, 27 mm of it seen across, so the gripper opened for a 27 mm
#: sliver); the boxes and cups failing by their aspect alone fit no closer than 0.099 / 0.056
#: radii; what fits as tightly and is no ball (upright cans and bottles, 0.018-0.070 /
#: 0.008-0.030 radii) is 0.26-0.50 of its sphere's diameter long, which the length test
#: rejects (ROUND_MIN_EXTENT_TIGHT below).
ROUND_MAX_ASPECT_TIGHT = 3.0
ROUND_TIGHT_Q90 = 0.07
ROUND_TIGHT_MEDIAN = 0.03
#: ... and, fitting so tightly, may be as short as this share of the diameter, and (the second
#: look) span as little as this angle around the centre: a ball hidden but for a cap at its
#: side. Data (the same scenes and 300-399): such balls are 0.58-0.64 of their diameter long,
#: 84-116° of span; the upright cans and bottles that fit as tightly 0.27-0.48.
ROUND_MIN_EXTENT_TIGHT = 0.55
ROUND_TIGHT_MIN_SPAN_RAD = math.radians(80.0)
ROUND_MAX_RESIDUAL_Q90 = 0.18  # 90th percentile of the radial residuals / radius, at most
ROUND_TRIM = 0.005  # share of points left out at each end of an extent (flying pixels)


def _round_in_every_view(upper: np.ndarray, residuals_m: np.ndarray, radius_m: float) -> bool:
    """Whether points (N, 3) that fit a sphere of ``radius_m`` (their radial residuals (N,))
    are round as a ball is, whichever way it is looked at.

    - Their footprint (the points projected on the table, extents along its principal axes,
      0.5 % trimmed at each end) spans at least :data:`ROUND_MIN_EXTENT` and at most
      :data:`ROUND_MAX_EXTENT` of the fitted diameter along its longer axis: one view of a ball
      shows its whole width across the line of sight; the front face of a bottle or a box fits
      a sphere as wide as the object is tall (the upright mustard of ``uois`` frame 1: a
      0.166 m sphere through a face 0.091 m wide). Points that fit the sphere tightly may span
      as little as :data:`ROUND_MIN_EXTENT_TIGHT`: a ball hidden but for a cap at its side.
    - It is at most :data:`ROUND_MAX_ASPECT` times as long as wide: a ball's visible footprint
      is a disc or, seen from low down, the front half of one (2:1 at the horizon); a lying
      bottle's is its length by its diameter, a strip of a sphere's surface (the face of a
      bottle) longer than wide. Points that fit the sphere tightly (:data:`ROUND_TIGHT_Q90`,
      :data:`ROUND_TIGHT_MEDIAN`) may be up to :data:`ROUND_MAX_ASPECT_TIGHT` times as long
      as wide: a ball partly hidden behind a nearer object.
    - 90 % of the points lie within :data:`ROUND_MAX_RESIDUAL_Q90` radii of the sphere (the
      height profile is the sphere's everywhere, not only at the median): a cup's rim and
      inside stand off the sphere through its wall (18.6 % in ``uois`` frame 7).
    """
    n = len(upper)
    k90 = int(0.9 * (n - 1))
    q90 = kth_smallest(residuals_m, k90)
    if q90 > ROUND_MAX_RESIDUAL_Q90 * radius_m:
        return False
    xy = upper[:, :2] - upper[:, :2].mean(axis=0)
    cov = xy.T @ xy
    _, vecs = np.linalg.eigh(cov)
    uv = xy @ vecs  # columns: minor, major axis
    k = int(ROUND_TRIM * n)
    ext = []
    for j in range(2):
        c = np.partition(uv[:, j], (k, n - 1 - k))
        ext.append(float(c[n - 1 - k] - c[k]))
    width, length = min(ext), max(ext)
    diameter = 2.0 * radius_m
    if not ROUND_MIN_EXTENT_TIGHT * diameter <= length <= ROUND_MAX_EXTENT * diameter:
        return False
    if ROUND_MIN_EXTENT * diameter <= length <= ROUND_MAX_ASPECT * width:
        return True
    return length <= ROUND_MAX_ASPECT_TIGHT * width and _fits_tightly(residuals_m, radius_m, q90)


def _fits_tightly(residuals_m: np.ndarray, radius_m: float, q90: float | None = None) -> bool:
    """Whether 90 % of the radial residuals (N,) lie within :data:`ROUND_TIGHT_Q90` and half
    within :data:`ROUND_TIGHT_MEDIAN` of the radius (``q90``: their 90th percentile, when
    known)."""
    if q90 is None:
        q90 = kth_smallest(residuals_m, int(0.9 * (len(residuals_m) - 1)))
    return (
        q90 <= ROUND_TIGHT_Q90 * radius_m and median(residuals_m) <= ROUND_TIGHT_MEDIAN * radius_m
    )
