"""The table plane: seeded, vectorised RANSAC on a subsample, then a robust (Tukey) fit.

The table is the dominant *supporting* plane: among the large planes of the scene that are
parallel to the largest one (table, floor beyond it, box tops), the one closest to the camera
that still has a sizeable share of the points; planes that are not parallel to it (walls, box
sides) are never chosen. With extrinsics, a plane must also face the base +Z axis.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import numpy as np

from ecgrasp.segment.plane_refine import (
    PatchGrid,
    patch_grid,
    patch_labels,
    plane_distance,
    table_plane_fit,
)


@dataclass(frozen=True)
class PlaneFit:
    """A fitted plane ``n·p + d = 0`` in the camera frame.

    Attributes
    ----------
    status : str
        ``"ok"`` or ``"failed"``.
    reason : str or None
        Why the fit failed (``None`` when ok).
    plane : ndarray, (4,) float64
        ``[nx, ny, nz, d]``, unit normal pointing towards the camera (``d > 0``); NaN if failed.
    inlier_count : int
        Points within the threshold of the refined plane.
    rms_m : float
        RMS distance of those inliers to the plane, metres.
    """

    status: str
    reason: str | None
    plane: np.ndarray
    inlier_count: int = 0
    rms_m: float = float("nan")


def _failed(reason: str) -> PlaneFit:
    return PlaneFit("failed", reason, np.full(4, np.nan))


def _column_means(p: np.ndarray) -> np.ndarray:
    """``p.mean(axis=0)`` of a float64 (N, K) array, bit for bit, ~2x faster.

    On a C-contiguous array numpy sums along axis 0 row after row (no pairwise summation):
    a cumulative sum of each column adds in the same order.
    """
    if p.ndim != 2 or len(p) == 0 or p.dtype != np.float64 or not p.flags.c_contiguous:
        return p.mean(axis=0)
    return np.array([np.cumsum(p[:, k])[-1] for k in range(p.shape[1])]) / len(p)


def refine_plane(points: np.ndarray) -> np.ndarray:
    """Least-squares plane through ``points`` ((N, 3), N ≥ 3): smallest principal axis.

    Returns ``[nx, ny, nz, d]`` (float64) with the normal towards the origin (the camera).
    """
    p = np.asarray(points, dtype=np.float64)
    c = _column_means(p)
    q = p - c
    cov = q.T @ q
    _, vecs = np.linalg.eigh(cov)
    n = vecs[:, 0]
    d = -float(n @ c)
    if d < 0:  # orient towards the camera: the camera (origin) has n·0 + d > 0
        n, d = -n, -d
    return np.array([n[0], n[1], n[2], d])


def _ransac(
    pts: np.ndarray,
    *,
    threshold_m: float,
    n_hypotheses: int,
    rng: np.random.Generator,
    preview: int = 300,
    keep: int = 8,
) -> np.ndarray | None:
    """Best plane of ``n_hypotheses`` random triplets, all scored at once on ``pts``."""
    n = len(pts)
    if n < 3:
        return None
    idx = rng.integers(0, n, size=(n_hypotheses, 3))
    a, b, c = pts[idx[:, 0]], pts[idx[:, 1]], pts[idx[:, 2]]
    u, w = b - a, c - a
    # np.cross(u, w), the same float32 products and differences without its overhead
    normals = np.empty_like(u)
    normals[:, 0] = u[:, 1] * w[:, 2] - u[:, 2] * w[:, 1]
    normals[:, 1] = u[:, 2] * w[:, 0] - u[:, 0] * w[:, 2]
    normals[:, 2] = u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]
    norm = np.linalg.norm(normals, axis=1)
    good = norm > 1e-9
    if not good.any():
        return None
    normals = (normals[good] / norm[good, None]).astype(np.float32)
    ds = -(normals * a[good]).sum(axis=1)
    # Preemptive scoring: every hypothesis on the first ``preview`` points (in random order),
    # the best ``keep`` of them on all points. Broadcast sums, not a matrix product: BLAS with
    # an inner dimension of 3 is slow, and slower still on a busy machine.
    prev = pts[:preview]
    scores = _count_inliers(prev, normals, ds, threshold_m)
    top = np.argsort(-scores, kind="stable")[:keep]
    scores = _count_inliers(pts, normals[top], ds[top], threshold_m)
    k = int(top[int(np.argmax(scores))])
    return np.array([*normals[k], ds[k]], dtype=np.float64)


def _count_inliers(pts: np.ndarray, normals: np.ndarray, ds: np.ndarray, thr: float) -> np.ndarray:
    dist = pts[:, 0:1] * normals[:, 0]
    dist += pts[:, 1:2] * normals[:, 1]
    dist += pts[:, 2:3] * normals[:, 2]
    dist += ds
    return (np.abs(dist) < thr).sum(axis=0)


def _contiguous_support(
    cand: np.ndarray,
    pts: np.ndarray,
    grid: PatchGrid,
    threshold_m: float,
    n_sub: int,
    away_from: np.ndarray,
    gap_m: float,
) -> float:
    """Inliers (scaled to the subsample size) of the largest 8-connected patch of a plane's
    inlier pixels, on a grid 4x coarser than the image or more (``plane_refine.patch_labels``),
    of the points at least ``gap_m`` from the plane ``away_from`` (4,) only."""
    keep = np.abs(plane_distance(pts, away_from[:4])) >= gap_m
    _, per = patch_labels(pts, grid, cand[:4], threshold_m, keep=keep)
    if len(per) <= 1:
        return 0.0
    return float(per.max()) * n_sub / max(len(pts), 1)


def _extent(points: np.ndarray, plane: np.ndarray) -> tuple[float, float]:
    """Trimmed (5-95 %) spans of plane inliers along their two in-plane principal axes, sorted
    (larger first), metres."""
    if len(points) < 10:
        return 0.0, 0.0
    q = points.astype(np.float64) - points.mean(axis=0)
    n = plane[:3]
    q -= np.outer(q @ n, n)
    _, vecs = np.linalg.eigh(q.T @ q)
    spans = []
    for k in (2, 1):
        t = q @ vecs[:, k]
        i, j = int(0.05 * len(t)), int(0.95 * len(t))
        part = np.partition(t, (i, j))
        spans.append(float(part[j] - part[i]))
    return spans[0], spans[1]


def _sequential_planes(
    sub: np.ndarray,
    rng: np.random.Generator,
    threshold_m: float,
    n_hypotheses: int,
    max_planes: int,
    min_share: float,
) -> list[np.ndarray]:
    """Table candidates: up to ``max_planes`` planes found in sequence in the (N, 3) float32
    subsample ``sub`` (camera frame, metres), each removing its inliers (``threshold_m``) from
    the next one's search; stops when fewer than ``0.5 min_share`` of the points are left.

    Each candidate is a (7,) float64 row ``[nx, ny, nz, d, inliers, span_1, span_2]``: the
    refined plane, its inliers in what was left of the subsample, and its spans (metres,
    :func:`_extent`).
    """
    remaining = sub
    candidates: list[np.ndarray] = []
    for _ in range(max_planes):
        if len(remaining) < 0.5 * min_share * len(sub) or len(remaining) < 10:
            break
        plane = _ransac(remaining, threshold_m=threshold_m, n_hypotheses=n_hypotheses, rng=rng)
        if plane is None:
            break
        dist = np.abs(plane_distance(remaining, plane))
        inl = dist < threshold_m
        if inl.sum() < 3:
            break
        # refine on the subsample's inliers, then count on the subsample
        plane = refine_plane(remaining[inl])
        dist = np.abs(plane_distance(remaining, plane))
        inl = dist < threshold_m
        candidates.append(np.array([*plane, inl.sum(), *_extent(remaining[inl], plane)]))
        remaining = remaining[~inl]
    return candidates


def _upright_and_large(
    candidates: list[np.ndarray],
    up_base_cam: np.ndarray | None,
    max_tilt_deg: float,
    min_inliers: float,
) -> list[np.ndarray]:
    """The candidates (:func:`_sequential_planes`) within ``max_tilt_deg`` of the base +Z
    axis ``up_base_cam`` (3,) in the camera frame (None: any), holding at least
    ``min_inliers`` inliers of the subsample."""
    if up_base_cam is not None:
        up = np.asarray(up_base_cam, dtype=np.float64)
        up = up / np.linalg.norm(up)
        cos_max = np.cos(np.radians(max_tilt_deg))
        candidates = [c for c in candidates if abs(float(c[:3] @ up)) >= cos_max]
    return [c for c in candidates if c[4] >= min_inliers]


def _support(
    pts: np.ndarray,
    grid: PatchGrid | None,
    threshold_m: float,
    n_sub: int,
    cand: np.ndarray,
    away_from: np.ndarray,
    gap_m: float,
) -> float:
    """A candidate's support, in inliers of the subsample of ``n_sub`` points: with pixel
    positions (the points' ``grid``) its largest contiguous patch of the points at least
    ``gap_m`` from the plane ``away_from`` it would replace (:func:`_contiguous_support`),
    else its inliers (found once ``away_from``'s were removed)."""
    if grid is None:
        return cand[4]
    return _contiguous_support(cand, pts, grid, threshold_m, n_sub, away_from, gap_m)


def _table_among(
    candidates: list[np.ndarray],
    support: Callable[[np.ndarray, np.ndarray, float], float],
    parallel_deg: float,
    support_ratio: float,
    min_gap_m: float,
    min_table_extent_m: tuple[float, float],
) -> np.ndarray:
    """The table among the candidates (:func:`_sequential_planes`): the largest, unless a
    parallel one closer to the camera, as wide as a table, has ``support_ratio`` of its
    inliers as its ``support`` (:func:`_support`); as :func:`fit_table_plane` documents."""
    best = max(candidates, key=lambda c: c[4])
    cos_par = np.cos(np.radians(parallel_deg))
    chosen = best
    for c in candidates:
        parallel = abs(float(c[:3] @ best[:3])) >= cos_par
        # d is the camera's distance from the plane: a smaller d is a plane closer to the
        # camera (a table above the floor); min_gap_m apart at least, so that a warped or
        # noisy table's second band is never taken for another plane; and a box top is not a
        # table: the candidate must span min_table_extent_m.
        if not (
            parallel
            and c[3] < chosen[3] - min_gap_m
            and c[5] >= min_table_extent_m[0]
            and c[6] >= min_table_extent_m[1]
        ):
            continue
        # Its support: with pixel positions, only its largest contiguous patch in the image
        # counts (a table is one surface; the tops of several objects standing at one height
        # are as many small patches), of its points min_gap_m or more from the largest plane
        # (a table above the floor shares none of the floor's points; a plane tilted a few
        # degrees through the table and some objects' tops shares a band of the table's,
        # D435 scenes 1219 and 1251: then no object stood on the plane taken).
        if support(c, best, min_gap_m) >= support_ratio * best[4]:
            chosen = c
    return chosen


def _refined_fit(
    pts: np.ndarray,
    plane: np.ndarray,
    threshold_m: float,
    refine_size: int,
    grid: PatchGrid | None,
) -> PlaneFit:
    """The chosen ``plane`` (4,) refined on the (N, 3) float32 cloud ``pts`` (camera frame,
    metres; ``plane_refine.table_plane_fit``: Tukey's M-estimate of the table's largest patch,
    the same points for every seed), with its inlier count and RMS on the whole cloud."""
    plane = table_plane_fit(
        pts,
        plane,
        threshold_m=threshold_m,
        max_points=refine_size,
        grid=grid,
    )
    dist = plane_distance(pts, plane)
    inl = np.abs(dist) < threshold_m
    if int(inl.sum()) < 3:
        return _failed("the plane's inliers vanished during refinement")
    rms = float(np.sqrt(np.mean(dist[inl].astype(np.float64) ** 2)))
    return PlaneFit("ok", None, plane, inlier_count=int(inl.sum()), rms_m=rms)


def fit_table_plane(
    points_cam: np.ndarray,
    *,
    threshold_m: float = 0.01,
    n_hypotheses: int = 256,
    sample_size: int = 2000,
    max_planes: int = 3,
    min_share: float = 0.08,
    parallel_deg: float = 15.0,
    support_ratio: float = 0.25,
    min_gap_m: float = 0.03,
    min_table_extent_m: tuple[float, float] = (0.3, 0.2),
    up_base_cam: np.ndarray | None = None,
    max_tilt_deg: float = 45.0,
    refine_size: int = 10000,
    pixel_index: np.ndarray | None = None,
    image_shape: tuple[int, int] | None = None,
    rng: np.random.Generator | int | None = None,
) -> PlaneFit:
    """Find the table plane in a cloud.

    Parameters
    ----------
    points_cam : ndarray, (N, 3) float
        Finite points in the camera frame, metres (a component-major array viewed as (N, 3),
        e.g. ``planar.T`` for a (3, N) array, is fastest).
    threshold_m : float
        RANSAC inlier distance.
    n_hypotheses, sample_size : int
        RANSAC triplets, scored on a random subsample of ``sample_size`` points.
    max_planes : int
        Planes extracted in sequence (each removes its inliers) as table candidates.
    min_share : float
        A candidate must hold at least this share of the points.
    parallel_deg, support_ratio, min_gap_m, min_table_extent_m : float, float, float, (2,)
        A candidate within ``parallel_deg`` of the largest plane's normal, at least
        ``min_gap_m`` closer to the camera (a noisy table's second band is no other plane),
        whose inliers span ``min_table_extent_m`` (larger, smaller in-plane axis, 5-95 % of
        them: a box top is no table) and whose support holds ``support_ratio`` of the largest
        plane's inliers replaces it (a table above the floor; box tops hold less).
    up_base_cam : ndarray, (3,), optional
        The base +Z axis in the camera frame (with extrinsics): candidates tilted more than
        ``max_tilt_deg`` from it (walls) are ignored.
    refine_size : int
        The final fit (Tukey's M-estimate of the table's largest patch, ``plane_refine.py``)
        reads every k-th point, at most this many.
    pixel_index, image_shape : ndarray (N,) int and (H, W), optional
        Flat image index of each point: then a closer parallel candidate's support is its
        largest contiguous patch (on a 4x or coarser grid), not its inlier count.
    rng : Generator, int or None
        Seeds the RANSAC sampling.

    Returns
    -------
    PlaneFit
        ``status="failed"`` with a reason when no plane holds enough points.
    """
    rng = np.random.default_rng(rng)
    pts = np.asarray(points_cam, dtype=np.float32)
    if pts.ndim != 2 or pts.shape[-1] != 3:
        raise ValueError(f"points_cam must have shape (N, 3), got {pts.shape}")
    n_all = len(pts)
    if n_all < 100:
        return _failed(f"only {n_all} valid depth points (need at least 100)")
    sub = pts[rng.integers(0, n_all, size=min(sample_size, n_all))]
    candidates = _sequential_planes(sub, rng, threshold_m, n_hypotheses, max_planes, min_share)
    candidates = _upright_and_large(candidates, up_base_cam, max_tilt_deg, min_share * len(sub))
    if not candidates:
        return _failed(
            "no plane holds enough depth points"
            + (" and faces the base +Z axis" if up_base_cam is not None else "")
        )
    # where each point falls on the patch grid: once, for every candidate and the final fit
    grid = None if pixel_index is None else patch_grid(pixel_index, image_shape)
    support = partial(_support, pts, grid, threshold_m, len(sub))
    chosen = _table_among(
        candidates, support, parallel_deg, support_ratio, min_gap_m, min_table_extent_m
    )
    return _refined_fit(pts, chosen[:4], threshold_m, refine_size, grid)
