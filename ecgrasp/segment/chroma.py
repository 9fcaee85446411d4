"""Colour of a cluster's parts: their mean CIELAB chroma, and that of their saturated pixels.

``split_touching`` joins adjacent parts of one colour and ``split_stacked`` keeps an object on a
face apart only when its colour differs; both compare parts by this chroma (a*, b*; lightness,
which shading changes most, is left out).
"""

from __future__ import annotations

import numpy as np

from ecgrasp.stats import median_columns


def part_chroma(
    lab: np.ndarray, pid: np.ndarray, n: int, *, hue_sat: float
) -> tuple[np.ndarray, np.ndarray]:
    """Each part's mean CIELAB chroma, and the median chroma of its saturated pixels.

    The median of the saturated pixels (chroma ``hue_sat`` or more) stands for a
    multi-coloured part whose mean the grey pixels pull towards grey (a drill's orange shell
    with its black grip); it is NaN for a part with fewer than a quarter of its pixels
    saturated (or when ``hue_sat`` is 0).

    Parameters
    ----------
    lab : ndarray, (M, 3) uint8
        CIELAB colours (OpenCV's 8-bit encoding: a*, b* offset by 128) of the pixels.
    pid : ndarray, (M,) int
        Each pixel's part, 0..n-1.
    n : int
    hue_sat : float

    Returns
    -------
    mean, median : ndarray, (n, 2) float64
        (a*, b*); a part without pixels has mean 0.
    """
    cnt = np.bincount(pid, minlength=n).astype(np.float64)
    mean = np.stack(
        [np.bincount(pid, weights=lab[:, c].astype(np.float64), minlength=n) for c in (1, 2)], 1
    )
    mean = mean / np.maximum(cnt, 1)[:, None] - 128.0 * (cnt > 0)[:, None]
    med = np.full((n, 2), np.nan)
    if hue_sat > 0:
        # the saturated pixels' medians on every k-th pixel (at most ~16000 in all)
        every = max(1, len(pid) // 16000)
        ab = lab[::every, 1:].astype(np.float32) - np.float32(128.0)
        t_pid = pid[::every]
        sat = np.hypot(ab[:, 0], ab[:, 1]) >= hue_sat
        t_cnt = np.bincount(t_pid, minlength=n)
        s_ab, s_pid = ab[sat], t_pid[sat]
        n_sat = np.bincount(s_pid, minlength=n)
        order = np.argsort(s_pid, kind="stable")
        bounds = np.searchsorted(s_pid[order], np.arange(n + 1))
        for q in np.flatnonzero((n_sat >= 0.25 * t_cnt) & (n_sat > 0)):
            # (every k-th of at most ~2000 of them: chroma comes in whole 8-bit steps)
            mine = order[bounds[q] : bounds[q + 1]]
            med[q] = median_columns(s_ab[mine[:: max(1, len(mine) // 2000)]])
    return mean, med
