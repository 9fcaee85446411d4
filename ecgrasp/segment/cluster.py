"""Euclidean clustering on the organized pixel grid.

Two selected pixels that are 8-neighbours in the image are linked when their 3-D points are
closer than a tolerance; the clusters are the connected components of that graph
. Working on the grid instead of a k-d tree makes it linear in the
number of selected pixels, and it separates objects that touch in the image but not in space
(a nearer object's edge in front of a farther one: a depth jump larger than the tolerance).
(``scipy.sparse.csgraph.connected_components`` on the links; every array operation is
vectorised over the image).
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

# Right, down, down-right, down-left: with their opposites, the 8-neighbourhood.
_OFFSETS = ((0, 1), (1, 0), (1, 1), (1, -1))


def grid_components(
    points: np.ndarray, mask: np.ndarray, *, tolerance_m: float
) -> tuple[np.ndarray, int]:
    """Connected components of the selected pixels under the 3-D distance tolerance.

    Parameters
    ----------
    points : ndarray, (H, W, 3) float
        Organized cloud (any metric frame), metres.
    mask : ndarray, (H, W) bool
        Selected pixels (their points must be finite).
    tolerance_m : float
        Neighbouring pixels closer than this in 3-D are linked.

    Returns
    -------
    labels : ndarray, (H, W) int32
        0 for unselected pixels, else 1..n (arbitrary order).
    n : int
        Number of components.
    """
    h, w = mask.shape
    out = np.zeros((h, w), dtype=np.int32)
    if not mask.any():
        return out, 0
    # work on the bounding box of the selection only, one contiguous array per coordinate
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    m = np.ascontiguousarray(mask[r0:r1, c0:c1])
    coords = [
        np.ascontiguousarray(points[r0:r1, c0:c1, k], dtype=np.float32).ravel() for k in range(3)
    ]
    hh, ww = m.shape
    node = np.full(hh * ww, -1, dtype=np.int32)
    flat = np.flatnonzero(m.ravel())
    node[flat] = np.arange(len(flat), dtype=np.int32)
    tol2 = np.float32(tolerance_m**2)
    src, dst = [], []
    for dy, dx in _OFFSETS:
        a = (slice(0, hh - dy), slice(max(0, -dx), ww - max(0, dx)))
        b = (slice(dy, hh), slice(max(0, dx), ww - max(0, -dx)))
        ia = np.flatnonzero(m[a] & m[b])
        wa = ww - abs(dx)
        fa = (ia // wa) * ww + (ia % wa) + max(0, -dx)  # flat index of a in the box
        fb = fa + dy * ww + dx
        d2 = np.zeros(len(fa), dtype=np.float32)
        for c in coords:
            e = c[fa] - c[fb]
            d2 += e * e
        near = d2 < tol2
        src.append(node[fa[near]])
        dst.append(node[fb[near]])
    s = np.concatenate(src)
    t = np.concatenate(dst)
    n_nodes = len(flat)
    graph = csr_matrix((np.ones(len(s), dtype=np.int8), (s, t)), shape=(n_nodes, n_nodes))
    n, comp = connected_components(graph, directed=False)
    lab = np.zeros(hh * ww, dtype=np.int32)
    lab[flat] = comp.astype(np.int32) + 1
    out[r0:r1, c0:c1] = lab.reshape(hh, ww)
    return out, int(n)


def relabel_by_size(
    labels: np.ndarray, *, min_points: int, max_points: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Keep components with ``min_points ≤ size ≤ max_points``, renumbered 1..k by size.

    Parameters
    ----------
    labels : ndarray, (H, W) int
        Component labels, 0 = none.

    Returns
    -------
    labels : ndarray, (H, W) int32
        Kept components numbered from the largest (1) down; dropped pixels are 0.
    sizes : ndarray, (k,) int64
        Pixel count of each kept component (``sizes[i]`` for label ``i + 1``).
    """
    counts = np.bincount(labels.ravel())
    counts[0] = 0
    keep = counts >= max(1, min_points)
    if max_points is not None:
        keep &= counts <= max_points
    keep[0] = False
    order = np.flatnonzero(keep)
    order = order[np.argsort(-counts[order], kind="stable")]
    lut = np.zeros(len(counts), dtype=np.int32)
    lut[order] = np.arange(1, len(order) + 1, dtype=np.int32)
    return lut[labels], counts[order]
