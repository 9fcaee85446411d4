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

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ecgrasp.fit.hidden_ball import CameraView, hidden_ball_of_fit
from ecgrasp.fit.sphere import (
    _centred_sphere_normal_equations,
    _sphere_accept,
    _sphere_on,
    _sphere_screen,
    _sphere_shape_surely_rejected,
    _upper_columns,
    resting_look,
)
from ecgrasp.stats import upper_quantile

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
    round_ : bool
        Fitted as a sphere (round from every side): a gripper's width across it is its
        diameter at every yaw.
    """

    center_m: np.ndarray
    yaw_rad: float
    size_m: np.ndarray
    corners_m: np.ndarray
    ellipse_semi_axes_m: np.ndarray
    round_: bool = False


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
        top = upper_quantile(pts[:, 2], 0.025) - 1.96 * noise_sigma_m
    elif trim > 0 and len(pts) >= 20:
        top = upper_quantile(pts[:, 2], trim)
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
    # (the radius is the resting fit's, within a millimetre of the ball's: the height, the
    # other estimate of the diameter that the free fit's short radius once needed, rises with
    # the noise of the top and is the diameter only of a ball on the table)
    d = 2.0 * r
    return (c_xy[0], c_xy[1], 0.0, d, d, height, SQRT2 * r, SQRT2 * r)


def _sphere_box(c_xy: np.ndarray, r: float, height: float) -> Footprint:
    """The footprint of a sphere fitted with centre ``c_xy`` (2,), radius ``r``."""
    return dataclasses.replace(_footprint(_sphere_params(c_xy, r, height)), round_=True)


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
    view: CameraView | None = None,
    object_ids: np.ndarray | None = None,
) -> list[Footprint]:
    """:func:`fit_footprint` of many objects at once, with the same results (and, given the
    ``view`` they were seen in, a third look at what the two looks at a ball reject: a ball
    hidden in part, ``hidden_ball.py``).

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
    view : CameraView, optional
        The frame the objects were seen in, with ``object_ids`` (K,) int, their labels in
        it: an object that both looks at a ball reject after the resting fit settled is
        judged as a ball hidden in part (:func:`ecgrasp.fit.hidden_ball.hidden_ball_of_fit`;
        not the few that go through :func:`fit_footprint` itself, with under 3 points above a
        quarter of their height).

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
            top = upper_quantile(z, 0.025) - 1.96 * noise_sigma_m
        elif trim > 0 and n[k] >= 20:
            top = upper_quantile(z, trim)
        else:
            top = float(z.max())
        tops.append(top)
        # compared in float64, as fit_footprint does
        up = np.greater_equal(z, np.float64(foot_share * top), out=upper[starts[k] : ends[k]])
        n_upper[k] = np.count_nonzero(up)
    batch = n_upper >= 3
    fits: list[Footprint | _Box | None] = [None] * K
    spheres: set[int] = set()  # the rows fitted as spheres (round: Footprint.round_)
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
                r = rows(j)
                top = tops[ib[j]]
                free_fails = bool(scr["rejected"][i]) or bool(
                    scr["decided"][i]
                    and _sphere_shape_surely_rejected(
                        U[:, r],
                        scr["center"][i],
                        float(scr["r0"][i]),
                        float(scr["r_lo"][i]),
                        float(scr["r_hi"][i]),
                        float(scr["dc"][i]),
                        max_residual=_SPHERE_LIMITS["max_residual"],
                        min_span_rad=_SPHERE_LIMITS["min_span_rad"],
                    )
                )
                upper_j = np.ascontiguousarray(U[:, r].T)
                rnd = None if free_fails else _sphere_accept(upper_j, top, **_SPHERE_LIMITS)
                height = max(top, 0.0)
                if rnd is None:  # the second look: the resting sphere (a ball partly seen)
                    rnd, fitted = resting_look(upper_j, top, **_SPHERE_LIMITS)
                    if rnd is None and view is not None and fitted is not None:
                        # the third: a ball hidden in part behind nearer objects, as tall as
                        # its diameter (its crown may be hidden too)
                        k_id = int(object_ids[ib[j]])  # type: ignore[index]
                        rnd = hidden_ball_of_fit(upper_j, *fitted, top, k_id, view)
                        if rnd is not None:
                            height = max(height, 2.0 * rnd[1])
                if rnd is not None:
                    fits[ib[j]] = _sphere_params(rnd[0], rnd[1], height)
                    spheres.add(ib[j])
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
        fits[k] = dataclasses.replace(f, round_=True) if k in spheres else f
    return fits  # type: ignore[return-value]
