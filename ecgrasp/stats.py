"""Statistics shared by the segmentation and the fit: order statistics by selection
(``np.partition``: O(N), where ``np.quantile`` sorts), the robust noise scale (the one place it
is computed), and the sorted
distinct values of labels. Besides their speed, these keep ``numpy.ma`` out of a cold start:
numpy's plain ``np.unique``, ``np.median(..., axis=...)`` and ``np.percentile`` of a list of
percentages import it (30-45 ms here)."""

from __future__ import annotations

import numpy as np

#: A normal distribution's standard deviation per median absolute deviation: 1 / Φ⁻¹(3/4),
#: so that ``MAD_TO_SIGMA * MAD`` estimates σ robustly
MAD_TO_SIGMA = 1.4826


def kth_smallest(a: np.ndarray, k: int) -> float:
    """``np.partition(a, k)[k]``, the k-th smallest value of ``a`` (N,) (exact: a selection).

    Asks for a pair of order statistics: numpy's partition for one ``kth`` is several times
    slower than its partition for a sequence of them (120 vs 35 us on 20 000 points)."""
    n = len(a)
    b = np.array(a)  # a copy, partitioned in place
    b.partition(k if n < 2 else (k, k + 1) if k + 1 < n else (k - 1, k))
    return float(b[k])


def low_and_top(z: np.ndarray) -> tuple[np.floating, np.floating]:
    """A cluster's lowest and highest height, by rank: the 2nd and 97.5th percentiles of ``z``
    (N,) (ranks ``int(0.02 (N - 1))`` and ``int(0.975 (N - 1))``; one selection)."""
    ranks = [int(0.02 * (len(z) - 1)), int(0.975 * (len(z) - 1))]
    lo, hi = np.partition(z, ranks)[ranks]
    return lo, hi


def upper_quantile(z: np.ndarray, share: float) -> float:
    """The value with ``share`` of ``z`` above it (np.partition: O(N), unlike np.quantile)."""
    return kth_smallest(z, len(z) - 1 - int(share * len(z)))


def median(a: np.ndarray) -> np.floating:
    """``np.median(a)`` of a 1-D float array, bit for bit (the same order statistics and mean
    of the middle two, in ``a``'s dtype), at about half its cost on a few thousand values.

    NaN when ``a`` holds a NaN; other inputs (empty, integer, n-D) go to ``np.median``.
    """
    a = np.asarray(a)
    n = a.size
    if a.ndim != 1 or n < 2 or a.dtype.kind != "f":
        return np.median(a)
    h = n // 2
    # the last rank too: after the selection a NaN (sorted last) shows there
    part = np.partition(a, (h - 1, h, n - 1) if n % 2 == 0 else (h, n - 1))
    if np.isnan(part[-1]):
        return np.median(a)
    if n % 2:
        return part[h]
    return (part[h - 1] + part[h]) / 2


def median_columns(a: np.ndarray) -> np.ndarray:
    """``np.median(a, axis=0)`` of an (N, K) float array (N >= 2), bit for bit: the median of
    each column by :func:`median`."""
    a = np.asarray(a)
    if a.ndim != 2 or len(a) < 2 or a.dtype.kind != "f":
        return np.median(a, axis=0)
    return np.array([median(a[:, j]) for j in range(a.shape[1])], dtype=a.dtype)


def robust_sigma(x: np.ndarray) -> float:
    """The robust noise scale of ``x`` (N,) float (finite values): ``MAD_TO_SIGMA`` x its
    median absolute deviation; NaN when ``x`` is empty."""
    if len(x) == 0:
        return float("nan")
    return MAD_TO_SIGMA * float(median(np.abs(x - median(x))))


def robust_sigma_columns(a: np.ndarray) -> np.ndarray:
    """:func:`robust_sigma` of each column of ``a`` (N, K) float (N >= 2), (K,) of its dtype
    (a column-contiguous ``a``, the transpose of a C-ordered (K, N), reads fastest)."""
    return MAD_TO_SIGMA * median_columns(np.abs(a - median_columns(a)))


def percentile(a: np.ndarray, q: float | list[float] | tuple[float, ...]):
    """``np.percentile(a, q)`` (method ``"linear"``) of a 1-D float32 or float64 array, bit
    for bit as numpy ≥ 2.4.1 computes it (the project's lower bound: older numpy's float32
    results differ by a few units in the last place; numpy's virtual index, weight and two-sided
    interpolation; a Python float or int ``q`` in [0, 100] gives a scalar of ``a``'s dtype, a
    list or tuple of them a float64 array, as numpy's promotion does), without its overheads
    (3-4x faster on 4000 values).

    A NaN in ``a``, an empty or other ``a`` and any other ``q`` go to ``np.percentile``.
    """
    a = np.asarray(a)
    n = a.size
    many = isinstance(q, (list, tuple))
    qs = list(q) if many else [q]
    if (
        a.ndim != 1
        or n < 2
        or a.dtype not in (np.float32, np.float64)
        or not qs
        or any(type(v) not in (int, float) or not (0 <= v <= 100) for v in qs)
    ):
        return np.percentile(a, q)
    ranks = []
    for v in qs:
        vi = float((n - 1) * np.true_divide(v, 100))
        lo = float(np.floor(vi))
        if vi >= n - 1:  # numpy's index of the last value (-1), and its weight from it
            ranks.append((vi, -1.0, n - 1, n - 1))
        else:
            ranks.append((vi, lo, int(lo), int(lo) + 1))
    part = np.partition(a, sorted({0, n - 1, *(r[2] for r in ranks), *(r[3] for r in ranks)}))
    if np.isnan(part[-1]):
        return np.percentile(a, q)
    out = []
    for vi, lo, i, j in ranks:
        t = vi - lo
        x, y = part[i], part[j]
        d = y - x  # in a's dtype
        if many:  # a float64 weight array: the interpolation in float64
            x, y, d = np.float64(x), np.float64(y), np.float64(d)
        out.append(y - d * (1 - t) if t >= 0.5 else x + d * t)
    return np.array(out, dtype=np.float64) if many else out[0]


def sorted_unique(a: np.ndarray) -> np.ndarray:
    """``np.unique(a)`` of an integer or boolean array: its distinct values, sorted, (K,).

    numpy's ``np.unique`` looks up ``np.ma`` on its plain path, which imports ``numpy.ma`` on
    first use: 30-45 ms of a cold ``ecgrasp place`` here, for a few label lists.
    """
    v = np.sort(np.asarray(a).ravel())
    if v.size < 2:
        return v
    keep = np.empty(v.size, dtype=bool)
    keep[0] = True
    np.not_equal(v[1:], v[:-1], out=keep[1:])
    return v[keep]
