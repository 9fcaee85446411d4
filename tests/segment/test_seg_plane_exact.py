"""The plane fit's faster helpers compute numpy's results bit for bit."""

import numpy as np

from ecgrasp.segment.plane import _column_means


def test_column_means_are_numpys_means_bit_for_bit():
    rng = np.random.default_rng(5)
    for n in [1, 2, 3, 7, 8, 9, 100, 1001, 20000, 60000]:
        for k in (2, 3):
            p = (rng.random((n, k)) - 0.3) * rng.choice([1e-3, 1.0, 1e3]) + rng.normal(size=k)
            assert _column_means(p).tobytes() == p.mean(axis=0).tobytes()


def test_other_layouts_and_dtypes_take_numpys_own_path():
    rng = np.random.default_rng(6)
    f = np.asfortranarray(rng.random((50, 3)))
    assert _column_means(f).tobytes() == f.mean(axis=0).tobytes()
    s = rng.random((50, 3)).astype(np.float32)
    assert _column_means(s).tobytes() == s.mean(axis=0).tobytes()
