"""Bounding boxes of the labels of a 2-D label image (what ``scipy.ndimage.find_objects`` gives).

In numpy, so that segmenting a frame does not import ``scipy.ndimage``: importing it costs a
cold ``ecgrasp place`` 0.2-0.5 s here (its array-API layer), more than the plan itself. The
boxes come from two presence tables, which rows and which columns each label occupies, made by
one ``bincount`` each over the labelled pixels; a label's first and last row (column) is the
first and last True of its column of the table.
"""

from __future__ import annotations

import numpy as np


def find_objects(
    labels: np.ndarray, max_label: int | None = None
) -> list[tuple[slice, slice] | None]:
    """The bounding box of each label 1..max_label of a 2-D label image.

    Parameters
    ----------
    labels : ndarray, (H, W) int
        Label image: 0 = background, k > 0 = label k (negative values are ignored).
    max_label : int, optional
        Labels 1..max_label are reported (default, or < 1: ``labels.max()``, as scipy); larger
        ones are ignored.

    Returns
    -------
    list of (slice, slice) or None
        Entry k - 1: the (rows, columns) slices of label k's bounding box, end exclusive, or
        None when no pixel carries k: exactly ``scipy.ndimage.find_objects(labels, max_label)``.
    """
    lab = np.asarray(labels)
    if lab.ndim != 2:
        raise ValueError(f"labels must be 2-D, got shape {lab.shape}")
    h, w = lab.shape
    if max_label is None or int(max_label) < 1:
        n = int(lab.max()) if lab.size else 0
    else:
        n = int(max_label)
    if n <= 0:
        return []
    flat = lab.ravel()
    idx = np.flatnonzero(flat > 0)
    v = flat[idx].astype(np.int64, copy=False)
    if len(v) and v.max() > n:
        keep = v <= n
        idx, v = idx[keep], v[keep]
    m = n + 1
    ys, xs = np.divmod(idx, w)
    rows = np.bincount(ys * m + v, minlength=h * m).reshape(h, m) > 0
    cols = np.bincount(xs * m + v, minlength=w * m).reshape(w, m) > 0
    present = rows.any(axis=0)
    y0 = np.argmax(rows, axis=0)
    y1 = h - np.argmax(rows[::-1], axis=0)
    x0 = np.argmax(cols, axis=0)
    x1 = w - np.argmax(cols[::-1], axis=0)
    return [
        (slice(int(y0[k]), int(y1[k])), slice(int(x0[k]), int(x1[k]))) if present[k] else None
        for k in range(1, m)
    ]
