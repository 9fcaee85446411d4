"""Colour of a cluster's parts: their mean CIELAB chroma, and that of their saturated pixels.

``split_touching`` joins adjacent parts of one colour and ``split_stacked`` keeps an object on a
face apart only when its colour differs; both compare parts by this chroma (a*, b*; lightness,
which shading changes most, is left out).
"""

from __future__ import annotations

import numpy as np

from ecgrasp.stats import median_columns

# the saturated pixels' medians are taken on every k-th pixel of a cluster, at most about this
# many in all (for speed: a part's median chroma is settled long before)
_MAX_SAT_PIXELS = 16000
# and of each part's saturated pixels on at most about this many (chroma comes in whole
# 8-bit steps: more pixels hardly move the median)
_MAX_MEDIAN_PIXELS = 2000


def part_chroma(
    lab: np.ndarray, pid: np.ndarray, n: int, *, hue_sat: float, sat_share: float = 0.25
) -> tuple[np.ndarray, np.ndarray]:
    """Each part's mean CIELAB chroma, and the median chroma of its saturated pixels.

    The median of the saturated pixels (chroma ``hue_sat`` or more) stands for a
    multi-coloured part whose mean the grey pixels pull towards grey (a drill's orange shell
    with its black grip); it is NaN for a part with fewer than ``sat_share`` (a quarter) of
    its pixels saturated (or when ``hue_sat`` is 0).

    Parameters
    ----------
    lab : ndarray, (M, 3) uint8
        CIELAB colours (OpenCV's 8-bit encoding: a*, b* offset by 128) of the pixels.
    pid : ndarray, (M,) int
        Each pixel's part, 0..n-1.
    n : int
    hue_sat : float
        Chroma (CIELAB units) from which a pixel counts as saturated.
    sat_share : float
        Share (0-1) of a part's pixels that must be saturated for it to have a median.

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
        # the saturated pixels' medians on every k-th pixel (_MAX_SAT_PIXELS or so in all)
        every = max(1, len(pid) // _MAX_SAT_PIXELS)
        ab = lab[::every, 1:].astype(np.float32) - np.float32(128.0)
        t_pid = pid[::every]
        sat = np.hypot(ab[:, 0], ab[:, 1]) >= hue_sat
        t_cnt = np.bincount(t_pid, minlength=n)
        s_ab, s_pid = ab[sat], t_pid[sat]
        n_sat = np.bincount(s_pid, minlength=n)
        order = np.argsort(s_pid, kind="stable")
        bounds = np.searchsorted(s_pid[order], np.arange(n + 1))
        for q in np.flatnonzero((n_sat >= sat_share * t_cnt) & (n_sat > 0)):
            # (on every k-th of its saturated pixels, _MAX_MEDIAN_PIXELS or so)
            mine = order[bounds[q] : bounds[q + 1]]
            med[q] = median_columns(s_ab[mine[:: max(1, len(mine) // _MAX_MEDIAN_PIXELS)]])
    return mean, med
