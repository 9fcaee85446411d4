"""The clusters that are no objects: which pixels, why, and which rule said so."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ecgrasp.stats import low_and_top


@dataclass(frozen=True)
class Rejected:
    """The clusters that are not objects.

    Attributes
    ----------
    labels : ndarray, (H, W) int32
        0 = not rejected, k = rejected cluster k (1..N).
    reasons : ndarray, (N,) str
        Why each was dropped, e.g. ``"hanging: lowest point 9.0 cm above the table"``.
    low_m, top_m : ndarray, (N,) float64
        Its lowest (2nd percentile) and highest (97.5th percentile) height above the table.
    points_table_m : ndarray, (M, 3) float32
        Their points in the table frame, metres.
    point_id : ndarray, (M,) int32
        The rejected cluster (1..N) of each point.
    rules : ndarray, (N,) str
        The reject pass that dropped each (its name: ``reject_hanging``, ``reject_small``...,
        ``segment/passes/``). Empty when not recorded.
    """

    labels: np.ndarray
    reasons: np.ndarray
    low_m: np.ndarray
    top_m: np.ndarray
    points_table_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.float32))
    point_id: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    rules: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype="<U1"))


def _strings(values: list[str]) -> np.ndarray:
    return np.asarray(values, dtype=str) if values else np.zeros(0, dtype="<U1")


def rejected_of(
    pixels: tuple[np.ndarray, np.ndarray],
    dropped: dict[int, tuple[str, str]],
    points_table_m: np.ndarray,
) -> Rejected:
    """The record of the clusters ``dropped`` ({k: (rule, reason)}), numbered 1..N in the
    order of k: ``pixels`` are (flat indices, ascending, (M,) int; their cluster labels (M,)
    int) of every pixel of the clusters (those of others may be among them), their points
    read from the organized table-frame cloud ``points_table_m`` (H, W, 3)."""
    flat, ids = pixels
    ks = sorted(dropped)
    h, w = points_table_m.shape[:2]
    out = np.zeros((h, w), dtype=np.int32)
    lut = np.zeros(int(ids.max(initial=0)) + 1, dtype=np.int32)
    lut[ks] = np.arange(1, len(ks) + 1, dtype=np.int32)
    mine = lut.take(ids) if ks else np.zeros(0, np.int32)
    sel = np.flatnonzero(mine)
    at = flat.take(sel)  # (ascending: row-major, as a mask reads)
    point_id = mine.take(sel).astype(np.int32)
    out.ravel()[at] = point_id
    pts = np.stack([points_table_m[..., i].ravel().take(at) for i in range(3)], axis=1)
    z = pts[:, 2].astype(np.float64)
    order = np.argsort(point_id, kind="stable")
    counts = np.bincount(point_id, minlength=len(ks) + 1)[1:]
    starts = np.concatenate([[0], np.cumsum(counts)])
    low, top = np.empty(len(ks)), np.empty(len(ks))
    for i in range(len(ks)):
        low[i], top[i] = low_and_top(z[order[starts[i] : starts[i + 1]]])
    return Rejected(
        out,
        _strings([dropped[k][1] for k in ks]),
        low,
        top,
        pts.astype(np.float32).reshape(-1, 3),
        point_id,
        _strings([dropped[k][0] for k in ks]),
    )


def joined(first: Rejected | None, then: Rejected) -> Rejected:
    """The two records as one: ``then``'s clusters numbered after ``first``'s (their pixels
    do not overlap)."""
    if first is None:
        return then
    n = len(first.reasons)
    labels = np.where(then.labels > 0, then.labels + n, first.labels).astype(np.int32)
    rules = first.rules if len(first.rules) == n else np.full(n, "")
    m = len(then.reasons)
    then_rules = then.rules if len(then.rules) == m else np.full(m, "")
    return Rejected(
        labels,
        _strings([*map(str, first.reasons), *map(str, then.reasons)]),
        np.concatenate([first.low_m, then.low_m]).astype(np.float64),
        np.concatenate([first.top_m, then.top_m]).astype(np.float64),
        np.concatenate([first.points_table_m, then.points_table_m]).astype(np.float32),
        np.concatenate([first.point_id, then.point_id + n]).astype(np.int32),
        _strings([*map(str, rules), *map(str, then_rules)]),
    )
