"""A ball hidden in part behind nearer objects: the resting sphere that the view explains.

A ball standing behind a nearer object shows the camera a strip of its front: a footprint
far narrower than the ball (a 79 mm apple seen as a 47 x 23 mm strip). The roundness tests of
``sphere.py`` rightly refuse such a strip (a ball seen whole is as long as it is wide), and
the gripper is then opened for the strip: the fingers come down into the apple (simulated
D435 scenes 800-999: 5 of the 11 plans that failed where the true boxes plan validly).

The strip itself still fits the sphere resting on the table (radius within a few millimetres
of the ball's). What tells the ball from an object that merely fits a sphere as well (the side
of an upright can or bottle fits a resting sphere of half its height) is what the camera saw
where that sphere would be (:func:`view_shares`). Projected into the image, the sphere's
silhouette (its rim's pixels left out, where mixed readings and trimmed edges lie) must be
either the object's own pixels or pixels that read nearer than the sphere's surface there
(the occluder), and never pixels that read farther (the table, or an object behind, seen
through where the ball would have hidden them). And a good part of it must lie behind nearer
objects: otherwise the ball is not hidden and ``sphere.py``'s tests, which see its whole
footprint, have already judged it.

:func:`hidden_ball` is the look, on objects that ``sphere.py`` took for no ball. Its tests and
their data are in :data:`HIDDEN_LIMITS`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ecgrasp.circle_fit import kasa_circle
from ecgrasp.fit.sphere import _flat_topped, resting_sphere, second_look_fit
from ecgrasp.stats import kth_smallest, median


@dataclass(frozen=True)
class CameraView:
    """What the camera saw in one frame, for the test of a hypothesised object.

    ``labels`` (H, W) int: the segment's objects 1..n, 0 = none; ``depth_mm`` (H, W) uint16:
    the registered depth in whole millimetres, 0 = no reading (as the segment artifact holds
    it, ``camera.depth_mm_of``); the intrinsics ``fx``, ``fy``, ``cx``, ``cy`` (pixels) of
    both; ``T_camera_from_table`` (4, 4): the table frame's pose.
    """

    labels: np.ndarray
    depth_mm: np.ndarray
    fx: float
    fy: float
    cx: float
    cy: float
    T_camera_from_table: np.ndarray


class ViewShares(NamedTuple):
    """Of a sphere's silhouette pixels (``n``, its rim left out): the shares that are the
    object's own, that read nearer than the sphere there (``hidden``), that are another
    object's but not nearer (``behind``), that are no object's and read farther (``seen``:
    the table or what stands behind, seen through), and no object's without a reading or as
    near (``unknown``: mixed and trimmed edge pixels, shadows). They sum to 1."""

    n: int
    own: float
    hidden: float
    behind: float
    seen: float
    unknown: float


@dataclass(frozen=True)
class HiddenLimits:
    """The tests of :func:`hidden_ball` (the defaults are :data:`HIDDEN_LIMITS`).

    ``max_radius_m``, ``max_residual`` (median radial residual / radius) and ``max_q90`` (its
    90th percentile / radius) as for a ball seen whole, but for ``max_residual``: 0.06 where
    ``sphere.py`` allows 0.07; the diameter may exceed the height by ``max_rise`` of it (the
    crown can be hidden too) and fall short of it by ``max_height_diff``; the footprint's
    length at most ``max_extent`` of the diameter. The silhouette (``rim_px`` pixels in from
    its rim; a reading counts as nearer or farther ``near_m`` from the sphere) must be at least
    ``min_hidden`` behind nearer objects, and at most ``max_seen`` seen through and
    ``max_behind`` another object's behind it.

    Data (simulated scenes 150-299 D435 ``near``, 150-249 D435 at the Kinect's stand-off and
    Kinect v2 ``sd``; the 2106 objects ``sphere.py`` took for no ball): of the 68 balls among
    them, the look takes 19 (11 of them targets), their diameters -5.8 to +10.4 mm off (the
    strips they were fitted as: 33-76 mm too narrow), centres 0.6-11 mm; of the others it takes
    one upright cup (D435 at the Kinect's stand-off, scene 197, three quarters hidden: a
    112 mm ball for an 81 mm cup). The balls' silhouettes: 0.55-0.89 hidden, none seen
    through (the cans, bottles and boxes that fit a resting sphere as well: up to 0.82 seen
    through, those passing being hidden so far that nothing is seen either way); median
    residuals up to 0.054 (a hidden box: 0.064, hence 0.06); their diameter up to 0.36 of
    their height above it (crowns hidden). The balls left are seen whole but noisy (Kinect's
    stand-off), or so little of them is seen that no resting fit settles.
    """

    max_radius_m: float = 0.15
    max_residual: float = 0.06
    max_q90: float = 0.18
    max_rise: float = 0.4
    max_height_diff: float = 0.25
    max_extent: float = 1.25
    rim_px: float = 2.0
    near_m: float = 0.01
    min_hidden: float = 0.2
    max_seen: float = 0.02
    max_behind: float = 0.02


HIDDEN_LIMITS = HiddenLimits()


def sphere_pixels(
    center_table_m: np.ndarray, radius_m: float, view: CameraView, *, rim_px: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pixels whose rays meet the sphere at least ``rim_px`` pixels inside its outline:
    their rows, columns (K,) int and the depth (K,) float64, metres (camera z) of the sphere's
    near surface along them. Empty when the sphere is behind the camera or off the image.

    A ray of unit direction ``d`` from the camera centre meets the sphere of centre ``C``
    (camera frame) and radius ``r`` where its distance from ``C``, ``|C - (C.d) d|``, is under
    ``r``; the near surface lies ``C.d - sqrt(r^2 - dist^2)`` along it. ``rim_px`` pixels at the
    centre's range are ``rim_px |C| / fx`` metres: the rays within that of the rim are left out.
    """
    T = np.asarray(view.T_camera_from_table, dtype=np.float64)
    C = T[:3, :3] @ np.asarray(center_table_m, dtype=np.float64) + T[:3, 3]
    rng_m = float(np.linalg.norm(C))
    empty = (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0))
    if not C[2] > radius_m or not rng_m > radius_m:
        return empty
    h, w = np.shape(view.labels)
    # the silhouette lies within the cone of half-angle asin(r / |C|) about C's ray: a box
    # around C's pixel of that angle's tangent times fx over the ray's slant, and a pixel more
    half = math.tan(math.asin(radius_m / rng_m)) * rng_m / C[2]
    u0 = view.fx * C[0] / C[2] + view.cx
    v0 = view.fy * C[1] / C[2] + view.cy
    du = view.fx * half * (1.0 + abs(C[0]) / C[2]) + 2.0
    dv = view.fy * half * (1.0 + abs(C[1]) / C[2]) + 2.0
    c0, c1 = max(0, int(u0 - du)), min(w, int(u0 + du) + 1)
    r0, r1 = max(0, int(v0 - dv)), min(h, int(v0 + dv) + 1)
    if c0 >= c1 or r0 >= r1:
        return empty
    cols = np.arange(c0, c1)
    rows = np.arange(r0, r1)
    x = ((cols - view.cx) / view.fx)[None, :]
    y = ((rows - view.cy) / view.fy)[:, None]
    norm = np.sqrt(x * x + y * y + 1.0)
    t = (C[0] * x + C[1] * y + C[2]) / norm  # C.d
    dist2 = rng_m * rng_m - t * t
    r_in = radius_m - rim_px * rng_m / view.fx
    inside = dist2 < r_in * r_in if r_in > 0 else np.zeros(dist2.shape, dtype=bool)
    rr, cc = np.nonzero(inside)
    along = t[rr, cc] - np.sqrt(np.maximum(radius_m * radius_m - dist2[rr, cc], 0.0))
    return rr + r0, cc + c0, along / norm[rr, cc]


def view_shares(
    object_id: int,
    center_table_m: np.ndarray,
    radius_m: float,
    view: CameraView,
    *,
    rim_px: float = HIDDEN_LIMITS.rim_px,
    near_m: float = HIDDEN_LIMITS.near_m,
) -> ViewShares | None:
    """What the camera saw within the silhouette of the sphere of centre ``center_table_m``
    (3,) (table frame, metres) and ``radius_m`` that object ``object_id`` would be
    (:class:`ViewShares`); None when no pixel of it lies in the image."""
    rr, cc, z_sphere = sphere_pixels(center_table_m, radius_m, view, rim_px=rim_px)
    n = len(rr)
    if n == 0:
        return None
    lab = np.asarray(view.labels)[rr, cc]
    z = np.asarray(view.depth_mm)[rr, cc] * 1e-3
    read = z > 0
    own = lab == object_id
    other = ~own & (lab > 0)
    nearer = read & (z < z_sphere - near_m)
    farther = read & (z > z_sphere + near_m)
    free = lab == 0
    counts = (
        np.count_nonzero(own),
        np.count_nonzero(other & nearer),
        np.count_nonzero(other & ~nearer),
        np.count_nonzero(free & farther),
        np.count_nonzero(free & ~farther),
    )
    return ViewShares(n, *(c / n for c in counts))


def _side_fits_sphere_better(
    points: np.ndarray, center: np.ndarray, radius_m: float, top_m: float
) -> bool:
    """Whether the points (N, 3) below 80 % of ``top_m`` (at least 20) lie closer to the
    sphere (median radial residual) than to the upright cylinder that fits them best (the
    algebraic circle through their footprint): the side of a ball curves over its height, the
    side of a can or a bottle does not (and fits a resting sphere of half its height)."""
    side = points[points[:, 2] < 0.8 * top_m]
    if len(side) < 20:
        return False
    d = side - center
    sphere = median(np.abs(np.sqrt(np.einsum("ij,ij->i", d, d)) - radius_m))
    c, rc = kasa_circle(side[:, :2])
    cylinder = median(np.abs(np.hypot(side[:, 0] - c[0], side[:, 1] - c[1]) - rc))
    return sphere <= cylinder


def hidden_ball(
    points_table_m: np.ndarray,
    top_m: float,
    object_id: int,
    view: CameraView,
    *,
    limits: HiddenLimits = HIDDEN_LIMITS,
) -> tuple[np.ndarray, float] | None:
    """The ball, hidden in part, that object ``object_id`` is, or None (the module docstring).

    Parameters
    ----------
    points_table_m : ndarray, (N, 3) float
        The object's points, table frame, metres.
    top_m : float
        Its height, metres.
    object_id : int
        Its label in ``view.labels``.
    view : CameraView
        The frame it was seen in.
    limits : HiddenLimits

    Returns
    -------
    (center_xy (2,) float64, radius float), metres, or None
    """
    pts = np.asarray(points_table_m)
    if len(pts) < 60 or not top_m > 0:
        return None
    upper = np.ascontiguousarray(pts[pts[:, 2] >= 0.25 * top_m], dtype=np.float64)
    if len(upper) < 40:
        return None
    # a footprint longer than the largest ball's within the height's limits is none
    fitted = second_look_fit(
        upper, top_m, max_span_m=limits.max_extent * (1.0 + limits.max_rise) * top_m
    )
    if fitted is None:
        return None
    return hidden_ball_of_fit(upper, *fitted, top_m, object_id, view, limits=limits)


def hidden_ball_of_fit(
    upper: np.ndarray,
    q: np.ndarray,
    x: np.ndarray,
    top_m: float,
    object_id: int,
    view: CameraView,
    *,
    limits: HiddenLimits = HIDDEN_LIMITS,
) -> tuple[np.ndarray, float] | None:
    """:func:`hidden_ball`'s tests on a resting fit already made: ``x`` = (cx, cy, r) settled
    on the points ``q`` (K, 3), every k-th of the object's points above a quarter of its
    height ``upper`` (N, 3) (``sphere.resting_look``'s fit, which ``fit_footprints`` hands on
    rather than fitting twice)."""
    r = float(x[2])
    rise = (2.0 * r - top_m) / top_m
    if not (r <= limits.max_radius_m and -limits.max_height_diff <= rise <= limits.max_rise):
        return None
    res = np.abs(np.sqrt(np.einsum("ij,ij->i", q - x, q - x)) - r)
    if median(res) > limits.max_residual * r:
        return None
    if kth_smallest(res, int(0.9 * (len(res) - 1))) > limits.max_q90 * r:
        return None
    span = q[:, :2].max(axis=0) - q[:, :2].min(axis=0)
    if float(span.max()) > limits.max_extent * 2.0 * r:
        return None
    if _flat_topped(q, x[:2], r) or not _side_fits_sphere_better(q, x, r, top_m):
        return None
    seen = view_shares(object_id, x, r, view, rim_px=limits.rim_px, near_m=limits.near_m)
    if seen is None or seen.hidden < limits.min_hidden:
        return None
    if seen.seen > limits.max_seen or seen.behind > limits.max_behind:
        return None
    if len(q) == len(upper):
        return np.asarray(x[:2], dtype=np.float64).copy(), r
    return resting_sphere(upper, x[:2], r)
