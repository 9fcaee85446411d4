"""Colours for the recordings: a scalar colour map for field heatmaps and one colour per id.

Pure numpy (no rerun import), so it is usable and testable on its own.
"""

from __future__ import annotations

import numpy as np

# Viridis (matplotlib's perceptually uniform map) sampled at 9 evenly spaced stops, sRGB 0..255;
# linear interpolation between them is visually indistinguishable from the 256-entry table.
_VIRIDIS_STOPS = np.array(
    [
        [68, 1, 84],
        [72, 40, 120],
        [62, 73, 137],
        [49, 104, 142],
        [38, 130, 142],
        [31, 158, 137],
        [53, 183, 121],
        [110, 206, 88],
        [253, 231, 37],
    ],
    dtype=np.float64,
)


def colormap_viridis(
    values: np.ndarray, *, vmin: float | None = None, vmax: float | None = None
) -> np.ndarray:
    """Map scalars to viridis colours.

    Parameters
    ----------
    values : ndarray, (...) float
        Any shape; NaN and ±inf become transparent black.
    vmin, vmax : float, optional
        The values mapped to the two ends; default the finite minimum and maximum.

    Returns
    -------
    ndarray, (..., 4) uint8
        RGBA, alpha 255 where the value is finite, 0 elsewhere.
    """
    v = np.asarray(values, dtype=np.float64)
    finite = np.isfinite(v)
    out = np.zeros((*v.shape, 4), dtype=np.uint8)
    if not finite.any():
        return out
    lo = float(np.min(v[finite])) if vmin is None else float(vmin)
    hi = float(np.max(v[finite])) if vmax is None else float(vmax)
    span = hi - lo if hi > lo else 1.0
    t = np.clip((np.where(finite, v, lo) - lo) / span, 0.0, 1.0)
    pos = t * (len(_VIRIDIS_STOPS) - 1)
    i0 = np.minimum(np.floor(pos).astype(np.int64), len(_VIRIDIS_STOPS) - 2)
    frac = (pos - i0)[..., None]
    rgb = _VIRIDIS_STOPS[i0] * (1.0 - frac) + _VIRIDIS_STOPS[i0 + 1] * frac
    out[..., :3] = np.round(rgb).astype(np.uint8)
    out[..., 3] = np.where(finite, 255, 0).astype(np.uint8)
    return out


def id_color(ids: np.ndarray | int) -> np.ndarray:
    """A distinct, stable colour per integer id (golden-ratio hue steps, full saturation).

    Parameters
    ----------
    ids : int or ndarray, (N,) int

    Returns
    -------
    ndarray, (3,) or (N, 3) uint8
        sRGB; id 0 (background) is grey.
    """
    arr = np.atleast_1d(np.asarray(ids, dtype=np.int64))
    hue = (arr * 0.618033988749895) % 1.0
    s, v = 0.75, 0.95
    h6 = hue * 6.0
    k = np.floor(h6).astype(np.int64) % 6
    f = h6 - np.floor(h6)
    p, q, t = v * (1 - s), v * (1 - s * f), v * (1 - s * (1 - f))
    vv = np.full_like(hue, v)
    pp = np.full_like(hue, p)
    table = np.stack(
        [
            np.stack([vv, t, pp], -1),
            np.stack([q, vv, pp], -1),
            np.stack([pp, vv, t], -1),
            np.stack([pp, q, vv], -1),
            np.stack([t, pp, vv], -1),
            np.stack([vv, pp, q], -1),
        ],
        axis=0,
    )
    rgb = table[k, np.arange(len(arr))]
    out = np.round(rgb * 255).astype(np.uint8)
    out[arr == 0] = (128, 128, 128)
    return out[0] if np.ndim(ids) == 0 else out
