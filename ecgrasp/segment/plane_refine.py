"""The table plane's final fit: the Tukey-biweight M-estimate of a plane through the table's
largest contiguous patch, by damped Newton steps from RANSAC's plane.

Why not least squares on RANSAC's inliers: a real table is not quite flat (``uois`` frame 8:
~3 mm of warp across the view), so many planes hold nearly as many inliers and RANSAC's best
triplet changes with the seed; a least-squares fit of the points within a band of it keeps
much of that change (frame 8, seeds 0-15: the plane's offset spread over 9.5 mm, the height
threshold over 1.9 mm, the object count over 10-13). The Tukey objective
``sum(rho(r_i))``, ``rho(r) = 1 - (1 - (r/c)^2)^3`` inside ``|r| < c`` and 1 beyond, has on
such a table one minimum within reach of every seed's plane, and Newton's method with a
backtracking line search reaches it to ~1e-10 in 3-13 steps: frame 8's plane is then the same
for all 16 seeds, and so are its objects. Points beyond ``c`` weigh nothing (the objects).

The points are the table's: those of the largest 8-connected patch of the plane's inlier
pixels (on a grid 4x coarser than the image, coarser for a sparser cloud, grown by a cell), not
every point near the plane
(frame 8: the office's other tables, coplanar within a centimetre, pulled a fit of all of them
to a compromise that read the table itself with 6 mm RMS instead of 2.4). The patch depends on
the plane and the plane on the patch: the two are iterated until the patch no longer changes
(3-4 rounds on the real frames), on a fixed every-k-th subsample of the cloud, so the result is
the same from every seed's start.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: image pixels per side of a cell of the patch grid, at least (more when the points are too
#: sparse for it: :func:`patch_cell_px`)
PATCH_CELL_PX = 4
#: rounds of patch and fit at most
MAX_ROUNDS = 6
#: how far the fit may turn RANSAC's normal, degrees; beyond it RANSAC's plane is kept (the
#: real and simulated frames turn it by 1.05 at most, median 0.05; a strip of points a few
#: noise widths wide leaves the loss flat about its axis, and the fit free to swing off it)
MAX_TURN_DEG = 5.0


def plane_distance(points: np.ndarray, plane: np.ndarray) -> np.ndarray:
    """Signed distances ``n·p + d`` of (..., 3) points, computed column by column.

    (A column-wise sum is ~10x faster than ``points @ n`` on an (N, 3) float32 array, and
    fast on planar (component-major) storage viewed as (..., 3).)
    """
    n = np.asarray(plane[:3], dtype=np.float32)
    out = points[..., 0] * n[0]
    out += points[..., 1] * n[1]
    out += points[..., 2] * n[2]
    out += np.float32(plane[3])
    return out


def _tukey_loss(r: np.ndarray, c: float) -> float:
    """``sum(rho(r))`` (without the constant factor c^2 / 6)."""
    u2 = np.minimum((r / c) ** 2, 1.0)
    return float((1.0 - (1.0 - u2) ** 3).sum())


def tukey_plane(
    points: np.ndarray,
    plane: np.ndarray,
    *,
    scale_m: float,
    max_steps: int = 40,
    tolerance: float = 1e-10,
) -> np.ndarray:
    """The plane minimising Tukey's biweight loss of the points' distances, from ``plane``.

    Parameters
    ----------
    points : ndarray, (N, 3) float
        The cloud, metres (any frame; the plane is in it).
    plane : ndarray, (4,) float
        The start ``[nx, ny, nz, d]`` (unit normal; distance ``n . p + d``).
    scale_m : float
        Tukey's ``c``: points farther than this from the plane have no weight.
    max_steps : int
        Newton steps at most.
    tolerance : float
        Stop when a step moves the normal's components and ``d`` by less than this.

    Returns
    -------
    ndarray, (4,) float64
        The plane, ``d >= 0`` (the normal towards the origin); the start (oriented) when
        fewer than 3 points lie within ``scale_m`` of it.

    Each step solves ``H s = -g`` for ``s = (a, b, delta)``, the tilt along two axes ``e1, e2``
    orthogonal to the normal and the shift: ``g = sum(psi(r) J)``, ``H = sum(psi'(r) J J^T)``
    with ``J = (p . e1, p . e2, 1)``, ``psi(r) = r (1 - u^2)^2``,
    ``psi'(r) = (1 - u^2)(1 - 5 u^2)``, ``u = r / c``; where ``H`` is not positive definite
    (far from the minimum) the reweighted least-squares matrix ``sum(w J J^T)``,
    ``w = (1 - u^2)^2``, replaces it. The step is halved until the loss does not rise.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    p = p[np.isfinite(p).all(axis=1)]
    c = float(scale_m)
    n = np.asarray(plane[:3], dtype=np.float64).copy()
    d = float(plane[3])
    r = p @ n + d
    if int((np.abs(r) < c).sum()) >= 3:
        ones = np.ones(len(p))
        loss = _tukey_loss(r, c)
        for _ in range(max_steps):
            u2 = (r / c) ** 2
            inside = u2 < 1.0
            w = np.where(inside, (1.0 - u2) ** 2, 0.0)
            # two unit axes orthogonal to the normal (any, deterministically)
            a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
            e1 = a - (a @ n) * n
            e1 /= np.linalg.norm(e1)
            e2 = np.cross(n, e1)
            J = np.stack([p @ e1, p @ e2, ones], axis=1)
            g = J.T @ (w * r)
            H = (J * np.where(inside, (1.0 - u2) * (1.0 - 5.0 * u2), 0.0)[:, None]).T @ J
            if np.linalg.eigvalsh(H)[0] <= 1e-12 * np.abs(H).max():
                H = (J * w[:, None]).T @ J
            try:
                s = -np.linalg.solve(H, g)
            except np.linalg.LinAlgError:
                break
            t, moved = 1.0, None
            for _ in range(30):  # backtracking: halve the step until the loss does not rise
                n2 = n + t * (s[0] * e1 + s[1] * e2)
                norm = np.linalg.norm(n2)
                n2, d2 = n2 / norm, (d + t * s[2]) / norm
                r2 = p @ n2 + d2
                loss2 = _tukey_loss(r2, c)
                if loss2 <= loss:
                    moved = max(float(np.abs(n2 - n).max()), abs(d2 - d))
                    n, d, loss, r = n2, d2, loss2, r2  # (r: the next step's distances)
                    break
                t *= 0.5
            if moved is None or moved < tolerance:
                break
    if d < 0:  # towards the camera: the origin has n . 0 + d > 0
        n, d = -n, -d
    return np.array([n[0], n[1], n[2], d])


def patch_cell_px(image_shape: tuple[int, int], n_points: int) -> int:
    """The patch grid's cell side, pixels: ``PATCH_CELL_PX``, or more where ``n_points`` over
    the ``image_shape`` image would leave cells empty (two points a cell, were every pixel
    read: a 2 Mpx image's 60 000-point subsample gets 9 px cells, not 4 px ones that no two
    points share)."""
    h, w = image_shape
    need = int(np.ceil(np.sqrt(2.0 * h * w / max(int(n_points), 1))))
    return max(PATCH_CELL_PX, need)


@dataclass(frozen=True)
class PatchGrid:
    """Where a cloud's points fall on the patch grid: ``cells`` (N,) int64, each point's cell
    (flat index into the (``rows``, ``cols``) grid). The same for every plane: built once per
    cloud (:func:`patch_grid`)."""

    cells: np.ndarray
    rows: int
    cols: int


def patch_grid(pixel_index: np.ndarray, image_shape: tuple[int, int]) -> PatchGrid:
    """The :class:`PatchGrid` of the points whose flat image indices are ``pixel_index`` (N,)
    in the ``image_shape`` image: cells :func:`patch_cell_px` pixels a side."""
    h, w = image_shape
    s = patch_cell_px(image_shape, len(pixel_index))
    hs, ws = (h + s - 1) // s, (w + s - 1) // s
    idx = np.asarray(pixel_index)
    return PatchGrid((idx // w // s) * ws + (idx % w) // s, hs, ws)


def patch_labels(
    points: np.ndarray,
    grid: PatchGrid,
    plane: np.ndarray,
    threshold_m: float,
    *,
    keep: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The contiguous patches of a plane's inlier pixels: (each point's patch, 0 = none, (N,)
    int32; each patch's inlier count, index 0 unused).

    The inliers (within ``threshold_m``; of the points ``keep`` (N,) bool only, when given) are
    binned on the points' ``grid``, the occupied cells grown by one cell and labelled
    8-connected.
    """
    import cv2

    inl = np.abs(plane_distance(points, plane[:4])) < threshold_m
    if keep is not None:
        inl &= keep
    count = np.bincount(grid.cells[inl], minlength=grid.rows * grid.cols)
    count = count.reshape(grid.rows, grid.cols)
    occ = cv2.dilate((count > 0).astype(np.uint8), np.ones((3, 3), np.uint8))
    k, lab = cv2.connectedComponents(occ, connectivity=8, ltype=cv2.CV_32S)
    per = np.bincount(lab.ravel(), weights=count.ravel(), minlength=k)
    per[0] = 0
    return lab.ravel()[grid.cells], per


def table_plane_fit(
    points: np.ndarray,
    plane: np.ndarray,
    *,
    threshold_m: float,
    max_points: int,
    grid: PatchGrid | None = None,
) -> np.ndarray:
    """The table plane from RANSAC's ``plane`` (4,): :func:`tukey_plane` (scale ``threshold_m``)
    of the largest patch's points (:func:`patch_labels` of all the (N, 3) ``points`` on their
    ``grid``; every point without one), patch and plane iterated until the patch holds, fitted on
    every k-th point (at most ``max_points``: the same ones whatever the patch). A patch of
    fewer than a tenth of those points (a cloud too sparse for the grid) leaves the fit to all
    of them; a fit that turns RANSAC's normal by more than ``MAX_TURN_DEG`` leaves RANSAC's
    plane. Returns (4,) float64, ``d >= 0``."""
    start = np.asarray(plane, dtype=np.float64)
    step = max(1, -(-len(points) // max_points))
    q = np.asarray(points[::step])
    if grid is None:
        return _kept_near(tukey_plane(q, start, scale_m=threshold_m), start)
    previous = None
    # (a patch that still changes after MAX_ROUNDS, never seen on the real frames, would leave
    # the plane of the last round: then the start could matter again)
    for _ in range(MAX_ROUNDS):
        lab, per = patch_labels(points, grid, plane, threshold_m)
        mine = (lab == int(np.argmax(per)))[::step]
        if previous is not None and np.array_equal(mine, previous):
            break
        if int(mine.sum()) < max(3, len(q) // 10):
            return _kept_near(tukey_plane(q, start, scale_m=threshold_m), start)
        plane = tukey_plane(q[mine], plane, scale_m=threshold_m)
        previous = mine
    return _kept_near(np.asarray(plane, dtype=np.float64), start)


def _kept_near(plane: np.ndarray, start: np.ndarray) -> np.ndarray:
    """``plane``, or the (oriented) ``start`` when the fit turned its normal by more than
    ``MAX_TURN_DEG``."""
    if abs(float(plane[:3] @ start[:3])) >= np.cos(np.radians(MAX_TURN_DEG)):
        return plane
    return -start if start[3] < 0 else start
