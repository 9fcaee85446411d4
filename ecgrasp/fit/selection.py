"""Order statistics by selection (``np.partition``: O(N), where ``np.quantile`` sorts)."""

from __future__ import annotations

import numpy as np


def kth_smallest(a: np.ndarray, k: int) -> float:
    """``np.partition(a, k)[k]``, the k-th smallest value of ``a`` (N,) (exact: a selection).

    Asks for a pair of order statistics: numpy's partition for one ``kth`` is several times
    slower than its partition for a sequence of them (120 vs 35 us on 20 000 points)."""
    n = len(a)
    b = np.array(a)  # a copy, partitioned in place
    b.partition(k if n < 2 else (k, k + 1) if k + 1 < n else (k - 1, k))
    return float(b[k])


def upper_quantile(z: np.ndarray, share: float) -> float:
    """The value with ``share`` of ``z`` above it (np.partition: O(N), unlike np.quantile)."""
    return kth_smallest(z, len(z) - 1 - int(share * len(z)))
