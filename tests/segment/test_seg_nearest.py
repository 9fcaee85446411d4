"""Bounded nearest distances in numpy: exactly scipy's cKDTree query."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from ecgrasp.segment.nearest import nearest_distances, within_distance


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("seed", range(8))
def test_the_distances_are_the_k_d_trees(dim, seed):
    rng = np.random.default_rng(seed)
    ref = rng.normal(0, 0.05, (int(rng.integers(1, 400)), dim))
    q = rng.normal(0, 0.06, (int(rng.integers(1, 300)), dim))
    if seed % 2:  # points on a 2 mm grid: many exact ties and distances equal to the bound
        ref, q = np.round(ref / 0.002) * 0.002, np.round(q / 0.002) * 0.002
    for bound in (0.0, 0.002, 0.006, 0.02, 1.0):
        want, _ = cKDTree(ref).query(q, k=1, distance_upper_bound=bound)
        got = nearest_distances(ref, q, upper_bound=bound)
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(
            within_distance(ref, q, distance=bound), np.isfinite(want), strict=True
        )


def test_empty_sets_and_bad_input():
    assert (
        nearest_distances(np.zeros((0, 2)), np.zeros((3, 2)), upper_bound=1.0).tolist()
        == [np.inf] * 3
    )
    assert nearest_distances(np.zeros((3, 2)), np.zeros((0, 2)), upper_bound=1.0).shape == (0,)
    with pytest.raises(ValueError, match="must be"):
        nearest_distances(np.zeros((3, 2)), np.zeros((3, 3)), upper_bound=1.0)


def test_within_distance_of_empty_sets_and_bad_input():
    assert within_distance(np.zeros((0, 2)), np.zeros((3, 2)), distance=1.0).tolist() == [False] * 3
    assert within_distance(np.zeros((3, 2)), np.zeros((0, 2)), distance=1.0).dtype == bool
    with pytest.raises(ValueError, match="distance must be >= 0"):
        within_distance(np.zeros((3, 2)), np.zeros((3, 2)), distance=-1.0)
