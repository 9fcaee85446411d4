"""The support surface ("the board"): the part of the table plane that the objects stand on.

The fitted plane reaches wherever the scene happens to be coplanar with the table (a floor seen
past it, another table, a strip of the far edge); its hull is not the table. The board is the
densely observed, connected part of the plane's inliers: the inliers binned on a ``cell_m`` grid
of the table frame, cells holding at least one (subsampled) inlier, opened (stray coplanar
pixels) and closed (the gaps between sparse far samples and under thin objects) by squares,
its holes filled (what the objects hide and shadow inside it), and of the pieces the largest.
Its boundary is where the plane's inliers end: the board's edge, a depth jump off it, or the
border of the image.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np


@dataclass(frozen=True)
class Board:
    """The support surface on a grid of the table frame.

    Attributes
    ----------
    mask : ndarray, (NY, NX) bool
        Cells of the board; cell ``[j, i]`` covers ``origin_m + ([i, j] + [0, 1)) * cell_m``.
    origin_m : ndarray, (2,) float64
        Table-frame (x, y) of the grid's corner, metres.
    cell_m : float
    outline_m : ndarray, (K, 2) float64
        The board's outline (its outer boundary, simplified), counter-clockwise, table frame.
    extent_m : ndarray, (4,) float64
        ``[xmin, ymin, xmax, ymax]``: the largest axis-aligned rectangle of board cells (on
        2 x 2 cells), one cell in from each side.
    """

    mask: np.ndarray
    origin_m: np.ndarray
    cell_m: float
    outline_m: np.ndarray
    extent_m: np.ndarray

    def cells_of(self, xy_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(rows, cols, inside-grid) of (N, 2) table-frame points."""
        ij = np.floor((np.asarray(xy_m, dtype=np.float64) - self.origin_m) / self.cell_m)
        ij = np.nan_to_num(ij, nan=-1.0).astype(np.int64)
        ny, nx = self.mask.shape
        ok = (ij[:, 0] >= 0) & (ij[:, 0] < nx) & (ij[:, 1] >= 0) & (ij[:, 1] < ny)
        return np.where(ok, ij[:, 1], 0), np.where(ok, ij[:, 0], 0), ok

    def distance_outside(self, xy_m: np.ndarray) -> np.ndarray:
        """(N,) float64: each point's distance to the board, metres (0 on it; cell accuracy)."""
        return self.distances(xy_m)[0]

    def distance_inside(self, xy_m: np.ndarray) -> np.ndarray:
        """(N,) float64: each point's distance to the board's boundary when on it, else 0."""
        return self.distances(xy_m)[1]

    def distances(self, xy_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(:meth:`distance_outside`, :meth:`distance_inside`) of (N, 2) table-frame points,
        their cells looked up once."""
        r, c, ok = self.cells_of(xy_m)
        d_out, beyond = self._dist_out
        outside = np.where(ok, d_out[r, c], beyond)
        return outside, np.where(ok, self._dist_in[r, c], 0.0)

    # (each distance transform once per board: the board's rules ask for distances twice)
    @cached_property
    def _dist_out(self) -> tuple[np.ndarray, float]:
        """Each cell's distance to the board, and the distance given to points off the grid."""
        d = _distance(~self.mask, self.cell_m, border=1)
        return d, float(d.max()) + self.cell_m

    @cached_property
    def _dist_in(self) -> np.ndarray:
        return _distance(self.mask, self.cell_m, border=0)


def _distance(mask: np.ndarray, cell_m: float, *, border: int) -> np.ndarray:
    """Distance (m) of each True cell to the nearest False cell; the cells around the grid
    are ``border`` (1: True, as the mask goes on; 0: False)."""
    import cv2

    m = np.pad(mask.astype(np.uint8), 1, constant_values=border)
    d = cv2.distanceTransform(m, cv2.DIST_L2, 3)[1:-1, 1:-1]
    return d.astype(np.float64) * cell_m


def largest_rectangle(mask: np.ndarray) -> tuple[int, int, int, int]:
    """The largest axis-aligned rectangle of True cells: ``(row0, col0, row1, col1)``,
    exclusive ends; all zero when the mask is empty.

    The histogram method for every row at once: ``h[r, c]`` is the run of True cells ending at
    row ``r`` in column ``c``; the widest rectangle of height ``h[r, c]`` with its bottom on row
    ``r`` spans from the nearest column to its left that is lower (``L``, exclusive) to the
    nearest to its right that is no higher (``R``, exclusive), the bounds a row-by-row stack
    scan pops it with. Both are found for all cells together by binary lifting on a table of
    range minima (``min h[j : j + 2^k]``): O(rows x cols x log cols) in numpy. Of equal areas
    the one the stack scan meets first wins: lowest ``r``, then lowest ``R``, then highest
    ``c``.
    """
    m = np.asarray(mask, dtype=bool)
    nx = m.shape[1]
    if not m.any():
        return (0, 0, 0, 0)
    # heights: runs of True down each column (cumulative count minus its value at the last False)
    csum = np.cumsum(m, axis=0, dtype=np.int32)
    h = csum - np.maximum.accumulate(np.where(m, 0, csum), axis=0)
    # padded with a column of -1 on each side (lower than any cell: every search ends there)
    width = nx + 2
    hp = np.pad(h, ((0, 0), (1, 1)), constant_values=-1).ravel()
    # minima[k][i] = min(hp[i : i + 2^k]) along a row (windows past the row's end: -1)
    minima = [hp]
    while (1 << len(minima)) <= width:
        prev, step = minima[-1], 1 << (len(minima) - 1)
        nxt = np.full_like(prev, -1)
        nxt[:-step] = np.minimum(prev[:-step], prev[step:])
        minima.append(nxt)
    # only cells that may hold the best: h times the run of True cells through it in its row
    # bounds its area, and each run's lowest height times its length is an area one can have
    hf = h.ravel()
    cells = np.flatnonzero(m.ravel())
    r_of, c_of = np.divmod(cells, nx)
    new_run = np.ones(len(cells), dtype=bool)
    new_run[1:] = (cells[1:] != cells[:-1] + 1) | (c_of[1:] == 0)
    run_start = np.flatnonzero(new_run)
    run_len = np.diff(np.append(run_start, len(cells)))
    run_of = np.cumsum(new_run) - 1
    h_cells = hf[cells]
    floor = int((np.minimum.reduceat(h_cells, run_start) * run_len).max())
    cand = np.flatnonzero(h_cells * run_len[run_of] >= floor)
    r_c, c_c, h_c = r_of[cand], c_of[cand], h_cells[cand]
    # flat indices into the padded rows of each candidate's right and left search positions
    first = r_c * width
    end = first + width  # one past its row's last padded column
    right = first + c_c + 2  # padded column c + 1
    left = first + c_c  # padded column c - 1
    for k in range(len(minima) - 1, -1, -1):
        step = 1 << k
        # right: skip a window wholly higher than the cell (it stays inside the row: the
        # sentinel at the row's end is lower than anything)
        win = minima[k].take(np.minimum(right, end - 1))
        right += step * ((win > h_c) & (right + step <= end))
        # left: skip a window (left - step, left] wholly as high as the cell or higher
        start = left - (step - 1)
        win = minima[k].take(np.maximum(start, first))
        left -= step * ((win >= h_c) & (start >= first))
    # back to unpadded columns: L in -1 .. nx - 1, R in 0 .. nx
    left, right = left - first - 1, right - first - 1
    area = h_c * (right - left - 1)
    best = int(area.max())
    if best <= 0:
        return (0, 0, 0, 0)
    # of equal areas, the stack scan's first: lowest row, then lowest R, then highest column
    top = np.flatnonzero(area == best)
    i = top[np.lexsort((-c_c[top], right[top], r_c[top]))[0]]
    r, hh = int(r_c[i]), int(h_c[i])
    return (r + 1 - hh, int(left[i]) + 1, r + 1, int(right[i]))


def _inlier_grid(
    x: np.ndarray, y: np.ndarray, *, cell_m: float, close_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """(NY, NX) uint8 grid, 1 on the cells holding an inlier (table-frame ``x``, ``y`` (N,),
    metres), with a margin of the closing's size around them, and its corner (2,) float64,
    metres (cells of ``cell_m``)."""
    pad = int(np.ceil(close_m / cell_m)) + 1
    lo = (
        np.array([np.floor(float(x.min()) / cell_m) - pad, np.floor(float(y.min()) / cell_m) - pad])
        * cell_m
    )
    ci = ((x - lo[0]) / cell_m).astype(np.int64)
    cj = ((y - lo[1]) / cell_m).astype(np.int64)
    nx, ny = int(ci.max()) + pad + 1, int(cj.max()) + pad + 1
    grid = np.zeros((ny, nx), dtype=np.uint8)
    grid[cj, ci] = 1
    return grid, lo


def _outline(outer: np.ndarray, lo: np.ndarray, cell_m: float) -> np.ndarray:
    """(K, 2) float64, counter-clockwise, table frame: the board's outline from its outer
    contour ``outer`` (OpenCV, cells) on the grid of corner ``lo`` (metres)."""
    import cv2

    # the outline through the cells' centres, simplified to within half a cell
    poly = cv2.approxPolyDP(outer, 0.5, True).reshape(-1, 2).astype(np.float64)
    outline = lo + (poly + 0.5) * cell_m
    area2 = np.sum(
        outline[:, 0] * np.roll(outline[:, 1], -1) - np.roll(outline[:, 0], -1) * outline[:, 1]
    )
    if area2 < 0:
        outline = outline[::-1].copy()
    return outline


def _inner_extent(mask: np.ndarray, lo: np.ndarray, cell_m: float) -> np.ndarray:
    """(4,) float64 ``[xmin, ymin, xmax, ymax]``, table frame: the largest axis-aligned
    rectangle of board cells (``mask`` (NY, NX) bool, grid corner ``lo``), on 2 x 2 cells, one
    cell in from each side."""
    # the rectangle on cells of 2 x 2 (a coarse cell is the board's when all four are; the
    # Python scan is 4x shorter)
    ny2, nx2 = mask.shape[0] // 2, mask.shape[1] // 2
    m = mask[: 2 * ny2, : 2 * nx2]
    # (four strided ANDs: 20x faster than ``.reshape(ny2, 2, nx2, 2).all(axis=(1, 3))``)
    coarse = m[0::2, 0::2] & m[1::2, 0::2] & m[0::2, 1::2] & m[1::2, 1::2]
    r0, c0, r1, c1 = (2 * v for v in largest_rectangle(coarse))
    # a cell on the border is the board's when any inlier falls in it: one cell in from each
    # side, the rectangle lies on the board (an empty or 2-cell rectangle: its centre)
    if r1 - r0 > 2 and c1 - c0 > 2:
        r0, c0, r1, c1 = r0 + 1, c0 + 1, r1 - 1, c1 - 1
    extent = np.array(
        [lo[0] + c0 * cell_m, lo[1] + r0 * cell_m, lo[0] + c1 * cell_m, lo[1] + r1 * cell_m]
    )
    return extent


def support_surface(
    points_table: np.ndarray,
    table_mask: np.ndarray,
    *,
    cell_m: float = 0.01,
    stride: int = 2,
    open_cells: int = 3,
    close_m: float = 0.05,
) -> Board | None:
    """The board: the connected, densely observed part of the table plane's inliers.

    Parameters
    ----------
    points_table : ndarray, (H, W, 3) float
        Organized cloud in the table frame, metres (NaN = none).
    table_mask : ndarray, (H, W) bool
        Pixels on the table plane.
    cell_m : float
        Grid cell (1 cm: a VGA camera at 1.5 m still puts a few inliers in each).
    stride : int
        Every ``stride``-th pixel in each direction is binned.
    open_cells : int
        Side (cells, odd) of the opening's square: coplanar specks and strips thinner than it
        go (3 cm: a far floor line, a shelf edge).
    close_m : float
        Side of the closing's square, metres (odd in cells): the board stays one piece across
        gaps and notches narrower than it (sparse far rows, thin objects, shadows at its edge).

    Returns
    -------
    Board or None
        ``None`` when the plane has no inliers.
    """
    import cv2

    m = table_mask[::stride, ::stride]
    # x and y apart (each a contiguous plane of component-major storage)
    x = points_table[::stride, ::stride, 0][m]
    y = points_table[::stride, ::stride, 1][m]
    ok = np.isfinite(x) & np.isfinite(y)
    if not ok.all():
        x, y = x[ok], y[ok]
    if len(x) < 3:
        return None
    grid, lo = _inlier_grid(x, y, cell_m=cell_m, close_m=close_m)
    # odd squares (centred: an even one shifts the board by a cell); closed first, so that
    # the sparse far rows are whole before the opening
    k = max(1, round(close_m / cell_m)) | 1
    if k > 1:
        grid = cv2.morphologyEx(grid, cv2.MORPH_CLOSE, np.ones((k, k), np.uint8))
    if open_cells > 1:
        o = open_cells | 1
        grid = cv2.morphologyEx(grid, cv2.MORPH_OPEN, np.ones((o, o), np.uint8))
    n, lab, stats, _ = cv2.connectedComponentsWithStats(grid, connectivity=8)
    if n < 2:
        return None
    big = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    piece = (lab == big).astype(np.uint8)
    contours, _ = cv2.findContours(piece, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    outer = max(contours, key=cv2.contourArea)
    filled = np.zeros_like(piece)
    cv2.drawContours(filled, [outer], -1, 1, thickness=cv2.FILLED)
    mask = filled.astype(bool)
    outline = _outline(outer, lo, cell_m)
    extent = _inner_extent(mask, lo, cell_m)
    return Board(mask=mask, origin_m=lo, cell_m=float(cell_m), outline_m=outline, extent_m=extent)


def workspace_of(board: Board, *, clearance_m: float) -> np.ndarray:
    """(4,) float64 ``[xmin, ymin, xmax, ymax]``: the board's extent shrunk by ``clearance_m``
    on every side (a footprint inside it keeps that clearance to the board's edge)."""
    x0, y0, x1, y1 = (float(v) for v in board.extent_m)
    c = float(clearance_m)
    if x1 - x0 <= 2 * c or y1 - y0 <= 2 * c:
        cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        return np.array([cx, cy, cx, cy])
    return np.array([x0 + c, y0 + c, x1 - c, y1 - c])


def erode_polygon(
    polygon_m: np.ndarray, distance_m: float, *, cell_m: float = 0.002
) -> np.ndarray | None:
    """A simple polygon shrunk by ``distance_m``: the largest piece of the points at least that
    far inside it, outlined and simplified, counter-clockwise.

    Rasterised on a ``cell_m`` grid: the polygon is filled, each cell's distance to the nearest
    cell outside it measured (exact Euclidean distance transform), the cells at least
    ``distance_m + cell_m`` inside kept (a cell's measured distance may exceed its centre's true
    one by up to a cell) and their outline through the cell centres simplified to within half a
    cell. So every point of the result is at least ``distance_m`` inside the polygon, and the
    result falls short of the exact erosion by at most about two cells (4 mm at 2 mm cells).

    Parameters
    ----------
    polygon_m : ndarray, (K, 2) float
        Simple polygon, either orientation, metres.
    distance_m : float
        How far to shrink it, metres (≥ 0).
    cell_m : float
        Raster cell, metres.

    Returns
    -------
    ndarray, (M, 2) float64, or None
        None when nothing of the polygon is that far inside.
    """
    import cv2

    P = np.asarray(polygon_m, dtype=np.float64).reshape(-1, 2)
    if len(P) < 3:
        return None
    pad = 2
    lo = P.min(axis=0) - pad * cell_m
    ij = (P - lo) / cell_m - 0.5  # pixel (i, j) has its centre at lo + ([i, j] + 0.5) * cell
    nx, ny = np.ceil((P.max(axis=0) - lo) / cell_m).astype(np.int64) + pad + 1
    raster = np.zeros((int(ny), int(nx)), np.uint8)
    # fillPoly in 1/256 sub-pixel units: the fill follows the polygon to a sub-cell
    shift = 8
    pts = np.round(ij * (1 << shift)).astype(np.int32).reshape(-1, 1, 2)
    cv2.fillPoly(raster, [pts], 1, lineType=cv2.LINE_8, shift=shift)
    # ``distanceTransform(raster, DIST_L2, DIST_MASK_PRECISE) * cell_m >= thr`` (a cell's exact
    # distance to the nearest empty cell) as an erosion by the disk of the offsets whose
    # length, in the same float32 arithmetic, falls short of thr: a cell is kept when no
    # empty cell lies at such an offset (the same cells, in half the time)
    keep = cv2.erode(raster, _disk_short_of(float(distance_m) + 2 * cell_m, cell_m), borderValue=0)
    if not keep.any():
        return None
    contours, _ = cv2.findContours(keep, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    outer = max(contours, key=cv2.contourArea)
    if cv2.contourArea(outer) <= 0:
        return None
    poly = cv2.approxPolyDP(outer, 1.0, True).reshape(-1, 2).astype(np.float64)
    if len(poly) < 3:
        return None
    out = lo + (poly + 0.5) * cell_m
    area2 = np.sum(out[:, 0] * np.roll(out[:, 1], -1) - np.roll(out[:, 0], -1) * out[:, 1])
    return out if area2 > 0 else out[::-1].copy()


def _disk_short_of(threshold_m: float, cell_m: float) -> np.ndarray:
    """(2r+1, 2r+1) uint8: the cell offsets (i, j) whose length ``float32(sqrt(i^2 + j^2)) *
    cell_m`` (float32, as the distance transform's) is under ``threshold_m``."""
    r = max(0, int(np.ceil(threshold_m / cell_m)))
    i = np.arange(-r, r + 1, dtype=np.float32)
    length = np.sqrt(i[:, None] ** 2 + i[None, :] ** 2) * np.float32(cell_m)
    return (length < np.float32(threshold_m)).astype(np.uint8)


def workspace_polygon_of(board: Board, *, clearance_m: float) -> np.ndarray | None:
    """(K, 2) float64, counter-clockwise: the default workspace, the board's outline shrunk by
    ``clearance_m`` plus half a cell (:func:`erode_polygon`); None when nothing is left.

    The outline runs through the centres of the border cells, and a border cell is the board's
    when any inlier falls in it: the board's true edge may lie up to half a cell inside that
    centre. Shrunk by the extra half cell, a footprint inside the polygon keeps about
    ``clearance_m`` to the board's edge (the axis-aligned ``extent_m`` goes a cell in instead).
    """
    return erode_polygon(board.outline_m, float(clearance_m) + 0.5 * board.cell_m)
