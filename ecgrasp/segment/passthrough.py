"""The straight-pass (pass-through) filter: points above the table, inside the workspace."""

from __future__ import annotations

import numpy as np

#: the raster cell of the hull test, metres: a point within about a cell of the hull's edge
#: may land on either side of it
POLYGON_CELL_M = 0.004


def table_extent(
    points_table: np.ndarray, table_mask: np.ndarray, *, trim: float = 0.005
) -> np.ndarray:
    """The table's extent in the table frame: trimmed XY bounds of its inlier points.

    Parameters
    ----------
    points_table : ndarray, (H, W, 3) float
        Organized cloud in the table frame, metres.
    table_mask : ndarray, (H, W) bool
        Pixels on the table plane.
    trim : float
        Share of points ignored at each end (stray inliers far away on the plane).

    Returns
    -------
    ndarray, (4,) float64
        ``[xmin, ymin, xmax, ymax]`` in metres; NaN when the mask is empty.
    """
    xy = points_table[table_mask][:, :2].astype(np.float64)
    if len(xy) == 0:
        return np.full(4, np.nan)
    lo = np.quantile(xy, trim, axis=0)
    hi = np.quantile(xy, 1.0 - trim, axis=0)
    return np.array([lo[0], lo[1], hi[0], hi[1]])


def table_hull(
    points_table: np.ndarray,
    table_mask: np.ndarray,
    *,
    stride: int = 4,
    open_px: int = 5,
    min_share: float = 0.2,
) -> np.ndarray:
    """The table's extent as the convex hull of its inlier points, in the table frame.

    The inlier mask is first opened (``open_px`` square) so that thin strips and stray pixels
    that happen to lie on the plane (a far floor line, a shelf edge) do not widen it. The table
    is one surface: only the opened mask's 8-connected pieces of at least ``min_share`` of the
    largest one's pixels count, so another table, a chair seat or a floor patch that happens to
    be coplanar (an office, where furniture has one height) does not widen it either.

    Parameters
    ----------
    points_table : ndarray, (H, W, 3) float
        Organized cloud in the table frame, metres.
    table_mask : ndarray, (H, W) bool
        Pixels on the table plane.
    stride : int
        Every ``stride``-th pixel in each direction feeds the hull.
    open_px : int
        Side of the opening's square (pixels); 1 or less: no opening.
    min_share : float
        Smallest piece kept, as a share of the largest (0 keeps all).

    Returns
    -------
    ndarray, (K, 2) float64
        Hull vertices (x, y) in metres, counter-clockwise; (0, 2) when the mask is empty.
    """
    import cv2

    m = table_mask.astype(np.uint8)
    if open_px > 1:
        m = cv2.morphologyEx(m, cv2.MORPH_OPEN, np.ones((open_px, open_px), np.uint8))
    # the pieces on every 2nd row and column (4x cheaper; a piece joined by a strip under
    # 2 pixels wide counts apart), the hull on every stride-th
    half = max(1, stride // 2)
    m = np.ascontiguousarray(m[::half, ::half])
    if min_share > 0:
        n, lab, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
        if n > 2:
            area = stats[1:, cv2.CC_STAT_AREA]
            keep = np.zeros(n, dtype=np.uint8)
            keep[1:] = area >= min_share * area.max()
            m = keep.take(lab)
    step = max(1, stride // half)
    sub = np.ascontiguousarray(m[::step, ::step])
    # the mask's border pixels only: an inner pixel is no hull vertex (the image of the
    # table plane is a homography of it)
    inner = cv2.erode(sub, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_CONSTANT, borderValue=0)
    border = sub.astype(bool) & ~inner.astype(bool)
    xy = points_table[:: half * step, :: half * step, :2][border].astype(np.float32)
    if len(xy) < 3:
        return np.zeros((0, 2))
    hull = cv2.convexHull(xy, clockwise=False).reshape(-1, 2).astype(np.float64)
    # cv2's orientation flag is for a y-down image; make it counter-clockwise in x-right/y-up
    area2 = np.sum(hull[:, 0] * np.roll(hull[:, 1], -1) - np.roll(hull[:, 0], -1) * hull[:, 1])
    return hull if area2 >= 0 else hull[::-1].copy()


def inside_polygon(
    xy_m: np.ndarray, polygon_m: np.ndarray, *, cell_m: float = POLYGON_CELL_M
) -> np.ndarray:
    """Which points lie inside a polygon, by rasterising it on a ``cell_m`` grid.

    Parameters
    ----------
    xy_m : ndarray, (..., 2) float
        Points, metres (NaN = outside).
    polygon_m : ndarray, (K, 2) float
        Polygon vertices in the same frame.

    Returns
    -------
    ndarray, (...) bool
    """
    xy = np.asarray(xy_m)
    if len(polygon_m) < 3:
        return np.zeros(xy.shape[:-1], dtype=bool)
    flat = xy.reshape(-1, xy.shape[-1])
    return _inside_polygon_xy(flat[:, 0], flat[:, 1], polygon_m, cell_m).reshape(xy.shape[:-1])


def _inside_polygon_xy(
    x: np.ndarray, y: np.ndarray, polygon_m: np.ndarray, cell_m: float
) -> np.ndarray:
    """:func:`inside_polygon` on (N,) coordinate arrays (polygon of at least 3 vertices)."""
    import cv2

    polygon_m = np.asarray(polygon_m)
    lo = polygon_m.min(axis=0)
    hi = polygon_m.max(axis=0)
    nx, ny = (np.ceil((hi - lo) / cell_m).astype(int) + 2).tolist()
    grid = np.zeros((ny, nx), dtype=np.uint8)
    verts = np.round((polygon_m - lo) / cell_m).astype(np.int32)
    cv2.fillPoly(grid, [verts.reshape(-1, 1, 2)], 1)
    # the cell of each point, in the arithmetic of ``floor((xy - lo) / cell_m + 0.5)`` on
    # (N, 2) arrays (float64 since ``lo`` is), one coordinate at a time
    res_dtype = np.result_type(x.dtype, lo.dtype)
    with np.errstate(invalid="ignore"):
        fi = np.subtract(x, lo[0], dtype=res_dtype)
        fi /= cell_m
        fi += 0.5
        np.floor(fi, out=fi)
        fj = np.subtract(y, lo[1], dtype=res_dtype)
        fj /= cell_m
        fj += 0.5
        np.floor(fj, out=fj)
        ok = np.isfinite(fi) & np.isfinite(fj)
        ok &= (fi >= 0) & (fi < nx) & (fj >= 0) & (fj < ny)
    if ok.all():  # the usual case (the points passed the hull's bounding box): no masking
        # the flat cell index fj * nx + fi (whole numbers, exact in float64): one gather
        fj *= nx
        fj += fi
        return grid.ravel().take(fj.astype(np.int64)).view(bool)
    out = np.zeros(len(x), dtype=bool)
    out[ok] = grid[fj[ok].astype(np.int64), fi[ok].astype(np.int64)].astype(bool)
    return out


def passthrough_mask(
    points_table: np.ndarray,
    *,
    height_min_m: float,
    height_max_m: float,
    workspace_m: np.ndarray | None = None,
    xy_m: np.ndarray | None = None,
    polygon_m: np.ndarray | None = None,
) -> np.ndarray:
    """Pixels whose point lies ``height_min_m ≤ z ≤ height_max_m`` above the table, in the
    workspace.

    Parameters
    ----------
    points_table : ndarray, (H, W, 3) float
        Organized cloud in the table frame (z = height above the table), metres; NaN = none.
    workspace_m : array-like, (4,), optional
        ``[xmin, ymin, xmax, ymax]``, metres, tested against ``xy_m``.
    xy_m : ndarray, (H, W, 2), optional
        The coordinates tested against the workspace (e.g. base-frame x, y); default the
        table-frame x, y.
    polygon_m : ndarray, (K, 2), optional
        A table-frame polygon (the table's hull) the points must also lie in.

    Returns
    -------
    ndarray, (H, W) bool
    """
    z = points_table[..., 2]
    with np.errstate(invalid="ignore"):
        keep = (z >= height_min_m) & (z <= height_max_m)
        if workspace_m is not None:
            xmin, ymin, xmax, ymax = (float(v) for v in workspace_m)
            xy = points_table[..., :2] if xy_m is None else xy_m
            x, y = xy[..., 0], xy[..., 1]
            keep &= (x >= xmin) & (x <= xmax) & (y >= ymin) & (y <= ymax)
    if polygon_m is not None:
        if len(polygon_m) < 3:
            keep[:] = False
        else:
            # the kept pixels' x, y as (N,) arrays (contiguous planes of planar storage)
            idx = np.flatnonzero(keep)
            xs = points_table[..., 0].ravel().take(idx)
            ys = points_table[..., 1].ravel().take(idx)
            inside = _inside_polygon_xy(xs, ys, polygon_m, POLYGON_CELL_M)
            if keep.flags.c_contiguous:
                keep.ravel()[idx] = inside  # (np.put, 2x faster)
            else:
                np.put(keep, idx, inside)
    return keep
