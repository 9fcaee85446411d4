"""The order statistics of ecgrasp.stats give numpy's numbers bit for bit (same value
and dtype) on float32 and float64 arrays: ties, tiny spreads, odd and even lengths, NaN."""

import numpy as np
import pytest

from ecgrasp.stats import (
    MAD_TO_SIGMA,
    kth_smallest,
    median,
    median_columns,
    percentile,
    robust_sigma,
    robust_sigma_columns,
)


def _arrays(seed, count=600):
    g = np.random.default_rng(seed)
    for i in range(count):
        n = int(g.integers(1, 40)) if i % 2 else int(g.integers(40, 5000))
        kind = i % 5
        if kind == 0:
            x = g.normal(size=n)
        elif kind == 1:
            x = g.integers(0, 5, n).astype(float)  # many ties
        elif kind == 2:
            x = 0.7 + 1e-3 * g.normal(size=n)  # depths: a tiny spread around a large value
        elif kind == 3:
            x = np.round(g.normal(size=n), 2)
        else:
            x = g.exponential(size=n)
        x = x.astype(np.float32 if i % 3 else np.float64)
        if i % 53 == 0:
            x[int(g.integers(0, n))] = np.nan
        yield x


def _same(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b, equal_nan=True)


@pytest.mark.parametrize("seed", [0, 1])
def test_percentile_is_numpys(seed):
    g = np.random.default_rng(seed + 10)
    for x in _arrays(seed):
        for q in (97.5, 95, 5, 2.0, 0, 100, 50, float(g.uniform(0, 100))):
            assert _same(percentile(x, q), np.percentile(x, q)), (len(x), x.dtype, q)
        for qs in ([97.5, 2.0], [5, 95], (0, 100)):
            assert _same(percentile(x, qs), np.percentile(x, qs)), (len(x), x.dtype, qs)


def test_percentile_passes_other_inputs_to_numpy():
    x = np.arange(10, dtype=np.float32)
    assert _same(percentile(x, np.float64(97.5)), np.percentile(x, np.float64(97.5)))
    assert _same(percentile(np.arange(10), 40), np.percentile(np.arange(10), 40))
    with pytest.raises(ValueError):
        percentile(x, 101.0)


@pytest.mark.parametrize("seed", [0, 1])
def test_median_is_numpys(seed):
    for x in _arrays(seed):
        assert _same(median(x), np.median(x)), (len(x), x.dtype)
        m = x[: len(x) // 2 * 2].reshape(-1, 2)
        assert _same(median_columns(m), np.median(m, axis=0))
        assert _same(median_columns(m.T.copy().T), np.median(m, axis=0))


def test_kth_smallest_is_a_selection():
    for x in _arrays(2, 100):
        for k in (0, len(x) - 1, len(x) // 3):
            assert kth_smallest(x, k) == float(np.partition(x, k)[k]) or np.isnan(
                kth_smallest(x, k)
            )


def test_sorted_unique_is_np_unique_of_integers_and_booleans():
    from ecgrasp.stats import sorted_unique

    rng = np.random.default_rng(3)
    for dtype in (np.int32, np.int64, np.uint8, np.uint16, bool):
        for n in (0, 1, 2, 7, 1000):
            a = rng.integers(0, 2 if dtype is bool else 50, size=(n, 2)).astype(dtype)
            got = sorted_unique(a)
            want = np.unique(a)
            assert got.dtype == want.dtype and np.array_equal(got, want)


def test_low_and_top_are_the_2nd_and_975th_percentiles_by_rank():
    from ecgrasp.stats import low_and_top

    z = np.random.default_rng(0).permutation(np.arange(201, dtype=np.float64))
    lo, hi = low_and_top(z)
    assert (lo, hi) == (4.0, 195.0)  # ranks int(0.02 * 200), int(0.975 * 200)
    assert low_and_top(np.array([3.0])) == (3.0, 3.0)


def test_robust_sigma_estimates_a_normal_sigma_and_ignores_outliers():
    g = np.random.default_rng(3)
    x = g.normal(0.5, 0.002, 20000)
    assert robust_sigma(x) == pytest.approx(0.002, rel=0.03)
    x[:2000] = 10.0  # a tenth of gross outliers moves it by little
    assert robust_sigma(x) == pytest.approx(0.002, rel=0.2)
    assert np.isnan(robust_sigma(np.zeros(0)))
    # the definition: 1.4826 x the median absolute deviation
    y = np.array([1.0, 2.0, 4.0, 8.0, 9.0])
    assert robust_sigma(y) == MAD_TO_SIGMA * 3.0


def test_robust_sigma_columns_is_each_columns_robust_sigma():
    g = np.random.default_rng(4)
    a = g.normal(size=(501, 3)).astype(np.float32) * np.array([1.0, 5.0, 0.1], np.float32)
    cols = robust_sigma_columns(a)
    assert cols.dtype == np.float32 and cols.shape == (3,)
    for j in range(3):
        assert cols[j] == pytest.approx(robust_sigma(a[:, j]), rel=1e-6)
    # the transpose of a C-ordered (K, N) gives the same numbers
    assert np.array_equal(robust_sigma_columns(np.ascontiguousarray(a.T).T), cols)
