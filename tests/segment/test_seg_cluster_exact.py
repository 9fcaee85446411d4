"""The fast grid clustering gives exactly the labels of the plain graph formulation.

Reference: every link of the 8-neighbourhood as an edge of a sparse graph, components by
``scipy.sparse.csgraph.connected_components`` (numbered in the raster order of their first
pixel), which is what ``grid_components`` computed before it joined runs of pixels instead.
"""

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from ecgrasp.segment.cluster import grid_components

OFFSETS = ((0, 1), (1, 0), (1, 1), (1, -1))


def reference_components(points, mask, tolerance_m):
    h, w = mask.shape
    node = np.full((h, w), -1, dtype=np.int64)
    flat = np.flatnonzero(mask.ravel())
    node.ravel()[flat] = np.arange(len(flat))
    src, dst = [], []
    p = points.astype(np.float32)
    for dy, dx in OFFSETS:
        for i in range(h - dy):
            for j in range(max(0, -dx), w - max(0, dx)):
                a, b = (i, j), (i + dy, j + dx)
                if mask[a] and mask[b]:
                    e = p[a] - p[b]
                    if float(np.float32(e @ e)) < np.float32(tolerance_m**2):
                        src.append(node[a])
                        dst.append(node[b])
    g = csr_matrix((np.ones(len(src)), (src, dst)), shape=(len(flat), len(flat)))
    n, comp = connected_components(g, directed=False)
    out = np.zeros((h, w), dtype=np.int32)
    out.ravel()[flat] = comp + 1
    return out, n


@pytest.mark.parametrize("seed", range(40))
def test_random_grids_match_the_sparse_graph_components(seed):
    rng = np.random.default_rng(seed)
    h, w = rng.integers(1, 14, size=2)
    # coarse depth levels: many links cut, diagonal-only links, crossing diagonals
    pts = np.zeros((h, w, 3), np.float32)
    pts[..., 0] = np.arange(w) * 0.002
    pts[..., 1] = np.arange(h)[:, None] * 0.002
    pts[..., 2] = rng.integers(0, 3, size=(h, w)) * 0.02 * rng.random()
    mask = rng.random((h, w)) < rng.uniform(0.3, 1.0)
    ref, n_ref = reference_components(pts, mask, 0.01)
    got, n = grid_components(pts, mask, tolerance_m=0.01)
    assert n == n_ref
    np.testing.assert_array_equal(got, ref)


def test_crossing_diagonals_stay_two_components():
    # (0,0)-(1,1) near each other, (0,1)-(1,0) near each other, the two pairs 5 cm apart
    pts = np.zeros((2, 2, 3), np.float32)
    pts[0, 0] = pts[1, 1] = (0.0, 0.0, 0.0)
    pts[0, 1] = pts[1, 0] = (0.0, 0.0, 0.05)
    labels, n = grid_components(pts, np.ones((2, 2), bool), tolerance_m=0.01)
    assert n == 2
    assert labels.tolist() == [[1, 2], [2, 1]]


def test_a_diagonal_link_does_not_pull_in_the_blocks_other_pixel():
    # (0,0)-(1,1) linked diagonally; (0,1) is selected but far from both; (1,0) unselected
    pts = np.zeros((2, 2, 3), np.float32)
    pts[0, 1, 2] = 0.05
    mask = np.array([[True, True], [False, True]])
    labels, n = grid_components(pts, mask, tolerance_m=0.01)
    assert n == 2
    assert labels.tolist() == [[1, 2], [0, 1]]


def reference_flying_pixels(depth_m, edge_m=0.015, share=0.25):
    z = np.asarray(depth_m, dtype=np.float32)
    out = np.zeros(z.shape, dtype=bool)
    c = z[1:-1, 1:-1]
    pairs = (
        (z[1:-1, :-2], z[1:-1, 2:]),
        (z[:-2, 1:-1], z[2:, 1:-1]),
        (z[:-2, :-2], z[2:, 2:]),
        (z[:-2, 2:], z[2:, :-2]),
    )
    with np.errstate(invalid="ignore"):
        for a, b in pairs:
            jump = np.abs(b - a)
            margin = share * jump
            lo, hi = np.minimum(a, b), np.maximum(a, b)
            out[1:-1, 1:-1] |= (jump > edge_m) & (c > lo + margin) & (c < hi - margin)
    return out


@pytest.mark.parametrize("seed", range(10))
def test_flying_pixels_match_the_whole_image_formula(seed):
    from ecgrasp.segment.flying import flying_pixels

    rng = np.random.default_rng(seed)
    h, w = rng.integers(1, 40, size=2)
    z = rng.choice([0.5, 0.52, 0.6], size=(h, w)) + rng.normal(0, 0.01, size=(h, w))
    z[rng.random((h, w)) < 0.1] = np.nan
    np.testing.assert_array_equal(flying_pixels(z), reference_flying_pixels(z))
    assert flying_pixels(z).sum() == reference_flying_pixels(z).sum()


@pytest.mark.parametrize("seed", range(5))
def test_pixels_by_label_groups_pixels_in_raster_order(seed):
    from ecgrasp.segment.cluster import pixels_by_label

    rng = np.random.default_rng(seed)
    for _ in range(50):
        h, w = rng.integers(1, 30, size=2)
        n = int(rng.integers(1, 12))
        # labels 0..n, some missing, some beyond n (left after the last bound)
        labels = rng.integers(0, n + 2, size=(h, w)).astype(np.int32)
        labels[labels == rng.integers(1, n + 1)] = 0
        flat = labels.ravel()
        order, bounds = pixels_by_label(labels, n)
        ref = np.concatenate(
            [np.flatnonzero(flat == k) for k in range(1, n + 1)] + [np.flatnonzero(flat > n)]
        )
        np.testing.assert_array_equal(order, ref)
        np.testing.assert_array_equal(bounds, np.searchsorted(flat[order], np.arange(1, n + 2)))


def test_merge_by_roots_with_the_callers_sizes_gives_the_same_labels():
    from ecgrasp.segment.cluster import merge_by_roots

    rng = np.random.default_rng(3)
    for _ in range(50):
        n = int(rng.integers(2, 15))
        labels = rng.integers(0, n + 1, size=(20, 30)).astype(np.int32)
        labels.ravel()[:n] = np.arange(1, n + 1)  # every cluster has a pixel
        roots = np.minimum(np.arange(n), rng.integers(0, n, size=n))
        sizes = np.bincount(labels.ravel(), minlength=n + 1)[1:]
        a, ka = merge_by_roots(labels, roots)
        b, kb = merge_by_roots(labels, roots, sizes_px=sizes)
        assert ka == kb and a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)


def _same_runs(a, b):
    for f in ("bounds", "x", "y", "z", "boxes", "order"):
        u, v = getattr(a, f), getattr(b, f)
        assert u.dtype == v.dtype and u.shape == v.shape and np.array_equal(u, v), f


@pytest.mark.parametrize("seed", range(4))
def test_merged_runs_are_the_label_runs_of_the_merged_labels(seed):
    """After a merge (and renumbering), the runs regrouped from the old runs are label_runs of
    the new labels, the cached tops and hulls of the untouched clusters as recomputed; any
    other change of the labels gives None (label_runs is called instead)."""
    from ecgrasp.segment.label_runs import label_runs, merged_runs

    g = np.random.default_rng(seed)
    for _ in range(40):
        h, w = g.integers(8, 40, size=2)
        n = int(g.integers(2, 9))
        old = g.integers(0, n + 1, size=(h, w)).astype(np.int32)
        old.ravel()[:n] = np.arange(1, n + 1)
        pts = g.normal(size=(h, w, 3)).astype(np.float32)
        runs = label_runs(old, pts)
        for k in range(n):
            runs.top(k)
            runs.hull_mm(k)
        # a merge of random groups, numbered in a random order
        group = g.integers(0, int(g.integers(2, n + 1)), size=n)
        _, dense = np.unique(group, return_inverse=True)
        perm = g.permutation(dense.max() + 1) + 1
        lut = np.zeros(n + 1, np.int32)
        lut[1:] = perm[dense]
        new = lut[old]
        got, ref = merged_runs(runs, old, new), label_runs(new, pts)
        if ref is None:
            assert got is None
            continue
        _same_runs(got, ref)
        for key, val in got.cache.items():
            fresh = ref.top(key[1]) if key[0] == "top" else ref.hull_mm(key[1], max_points=key[2])
            assert np.array_equal(np.asarray(val), np.asarray(fresh))
        # not a merge: a pixel moved to another cluster, a cluster dropped, a pixel added
        moved = new.copy()
        i = int(np.flatnonzero(new.ravel())[0])
        moved.ravel()[i] = new.max() + 1
        assert merged_runs(runs, old, moved) is None
        dropped = np.where(old == 1, 0, new)
        assert merged_runs(runs, old, dropped) is None
        if (old == 0).any():
            added = new.copy()
            added.ravel()[int(np.flatnonzero(old.ravel() == 0)[0])] = 1
            assert merged_runs(runs, old, added) is None
    assert merged_runs(None, old, new) is None
