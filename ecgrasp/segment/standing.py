"""Which connected clusters stand on the board, and why the others are no objects.

An object stands on the support surface (ecgrasp/segment/board.py): its lowest points lie near
the table plane, over the board. The rule is applied to the connected clusters of the
pass-through's points, before any split or merge, so that an object standing on another
(stacked, one connected cluster until ``split_stacked`` cuts it) counts with the one it stands
on. Its *foot* is its points within ``foot_band_m`` of its lowest (2nd percentile of its
heights); the *ring* the valid pixels within ``ring_px`` of the foot's pixels, not its own. A
cluster that fails the rule is dropped with a reason:

- ``hanging``: its lowest point is more than ``max_foot_m`` above the table, nothing nearer to
  the camera hides its foot (``occluded_share`` of the ring: a tall object behind a nearer
  one is kept) and it rests on no standing cluster (none seen in the ring rises to within
  ``support_gap_m`` of its lowest point: the top face of a box cut off its sides is kept);
  an arm, a gripper over the board;
- ``beyond the board's edge: it stands below the board's plane``: it reaches down to the
  plane, but the ring shows a lower surface (``below_share`` of it below the plane, more than
  on it): a depth jump, an object on the floor beside a raised board;
- ``beyond the board's edge``: it reaches down to the plane and its foot lies more than
  ``beyond_m`` outside the board (the median point): another coplanar table;
- ``the board's rim``: it stays low (97.5th percentile of its heights under ``rim_top_m``) and
  lies along the board's boundary (at least ``rim_share`` of its points within ``rim_m`` of it
  or outside the board).

The board itself is built from the table's readings and the footprints of the clusters that
reach down to the plane (the table's far part, read 1-6 cm off the fitted plane in the
``uois`` frames, comes as such clusters or with the objects standing on it).
"""

from __future__ import annotations

import numpy as np

from ecgrasp.segment.board import Board, support_surface
from ecgrasp.segment.rejected import Rejected
from ecgrasp.stats import median, sorted_unique


def _ring_box(
    foot_rows: np.ndarray, foot_cols: np.ndarray, shape: tuple[int, int], ring_px: int
) -> tuple[int, int, int, int]:
    """(row0, row1, col0, col1), exclusive ends: the foot pixels' box grown by ``ring_px``,
    clipped to the image."""
    h, w = shape
    r0, r1 = max(int(foot_rows.min()) - ring_px, 0), min(int(foot_rows.max()) + ring_px + 1, h)
    c0, c1 = max(int(foot_cols.min()) - ring_px, 0), min(int(foot_cols.max()) + ring_px + 1, w)
    return r0, r1, c0, c1


def _around_foot(
    foot_rows: np.ndarray,
    foot_cols: np.ndarray,
    comps: np.ndarray,
    k: int,
    depth_m: np.ndarray,
    z_table: np.ndarray,
    *,
    box: tuple[int, int, int, int],
    ring_px: int,
    height_min_m: float,
    plane_threshold_m: float,
    support_from_m: float,
    min_gap_m: float = 0.02,
) -> tuple[float, float, float, set[int]]:
    """What the camera sees next to a cluster's foot: of the valid pixels within ``ring_px``
    of its foot pixels (not its own), the shares (nearer, on, below) that are nearer to the
    camera than the foot by ``min_gap_m`` and above the table (an occluder), on the table
    plane (within ``plane_threshold_m``), and below it (a lower surface beyond a depth jump);
    and the other clusters seen there at least ``support_from_m`` high (what it may rest on).
    ``box`` is :func:`_ring_box` of the foot."""
    import cv2

    r0, r1, c0, c1 = box
    f = np.zeros((r1 - r0, c1 - c0), dtype=np.uint8)
    f[foot_rows - r0, foot_cols - c0] = 1
    k2 = 2 * ring_px + 1
    ring = cv2.dilate(f, np.ones((k2, k2), np.uint8)).astype(bool)
    ring &= comps[r0:r1, c0:c1] != k
    d = depth_m[r0:r1, c0:c1]
    zt = z_table[r0:r1, c0:c1]
    with np.errstate(invalid="ignore"):
        ring &= np.isfinite(d)
        n = int(ring.sum())
        if n == 0:
            return 0.0, 0.0, 0.0, set()
        d_foot = float(median(depth_m[foot_rows, foot_cols]))
        nearer = int((ring & (d < d_foot - min_gap_m) & (zt > height_min_m)).sum())
        on = int((ring & (np.abs(zt) <= plane_threshold_m)).sum())
        below = int((ring & (zt < -plane_threshold_m)).sum())
        under = sorted_unique(comps[r0:r1, c0:c1][ring & (zt >= support_from_m)])
    return nearer / n, on / n, below / n, set(under.tolist()) - {0, k}


def not_standing(
    comps: np.ndarray,
    pts_table: np.ndarray,
    depth_m: np.ndarray,
    surface: np.ndarray,
    *,
    max_foot_m: float,
    beyond_m: float,
    rim_top_m: float,
    plane_threshold_m: float,
    min_points: int,
    height_min_m: float,
    foot_band_m: float = 0.01,
    rim_m: float = 0.02,
    rim_share: float = 0.8,
    occluded_share: float = 0.2,
    below_share: float = 0.3,
    support_gap_m: float = 0.02,
    ring_px: int = 4,
) -> tuple[Rejected, Board | None]:
    """The board, and the connected clusters of ``comps`` (at least ``min_points`` pixels)
    that do not stand on it (see the module docstring).

    The board (:func:`ecgrasp.segment.board.support_surface`) is built from ``surface`` and
    the pixels of the clusters whose lowest points lie within ``max_foot_m`` of the plane (what
    stands on the table hides it; the table's far part, read 1-6 cm off the fitted plane in
    the ``uois`` frames, comes as such clusters): a cluster that stands on the table out of
    the board's one piece stands beyond its edge.

    Parameters
    ----------
    comps : ndarray, (H, W) int
        Connected clusters, 0 = none.
    pts_table : ndarray, (H, W, 3) float
        Organized cloud in the table frame, metres.
    depth_m : ndarray, (H, W) float
        Camera-frame depth, metres (NaN = none).
    surface : ndarray, (H, W) bool
        The readings of the table itself (near its plane).
    min_points : int
        Smaller clusters are left alone (the size filter drops them).
    height_min_m : float
        The pass-through's height threshold (what counts as above the table).

    Returns
    -------
    Rejected
    Board or None
        None when there is no surface at all.
    """
    shape = comps.shape
    out = np.zeros(shape, dtype=np.int32)
    none = Rejected(out, np.zeros(0, dtype="<U1"), np.zeros(0), np.zeros(0))
    sel = comps > 0
    if not sel.any():
        return none, support_surface(pts_table, surface)
    # the big clusters' pixels only, found from the flat indices of all cluster pixels
    flat = np.flatnonzero(sel.ravel())
    r = comps.ravel().take(flat)
    n = int(r.max())
    counts = np.bincount(r, minlength=n + 1)
    counts[0] = 0
    counts[counts < max(min_points, 1)] = 0
    big_lut = counts > 0
    if not big_lut.any():
        return none, support_surface(pts_table, surface)
    keep = big_lut.take(r)
    flat, r = flat[keep], r[keep]
    z = pts_table[..., 2].ravel().take(flat).astype(np.float64)
    # grouped by cluster (a stable sort of 16-bit labels is a radix sort)
    order = np.argsort(r.astype(np.uint16) if n < 65536 else r, kind="stable")
    starts = np.concatenate([[0], np.cumsum(counts)])[:-1]
    big = np.flatnonzero(counts >= max(min_points, 1))
    big = big[big > 0]
    if len(big) == 0:
        return none, support_surface(pts_table, surface)
    # each cluster's 2nd and 97.5th height percentiles (by rank)
    low = np.empty(len(big))
    top = np.empty(len(big))
    for i, k in enumerate(big.tolist()):
        zk = z[order[starts[k] : starts[k] + counts[k]]]
        ranks = [int(0.02 * (counts[k] - 1)), int(0.975 * (counts[k] - 1))]
        low[i], top[i] = np.partition(zk, ranks)[ranks]
    rows_all, cols_all = np.divmod(flat, shape[1])
    by_label = order  # indices into the selected pixels, grouped by label
    z_table = pts_table[..., 2]
    reason_of: dict[int, str] = {}
    feet: dict[int, np.ndarray] = {}
    # the small clusters (pieces the size filter or the merges handle later) count as standing
    standing = counts == 0
    standing[0] = False
    resting: dict[int, set[int]] = {}
    # readings below the board's plane: where there are none near a foot on the plane, it
    # stands (its ring shows no lower surface: "below" is 0), and its ring need not be looked at
    with np.errstate(invalid="ignore"):
        lower = z_table < -plane_threshold_m
    for k, lo in zip(big.tolist(), low.tolist(), strict=True):
        idx = by_label[starts[k] : starts[k] + counts[k]]
        foot_idx = idx[z[idx] <= lo + foot_band_m]
        feet[k] = foot_idx
        fr, fc = rows_all[foot_idx], cols_all[foot_idx]
        box = _ring_box(fr, fc, shape, ring_px)
        if lo <= max_foot_m and not lower[box[0] : box[1], box[2] : box[3]].any():
            standing[k] = True
            continue
        nearer, on, below, under = _around_foot(
            fr,
            fc,
            comps,
            k,
            depth_m,
            z_table,
            box=box,
            ring_px=ring_px,
            height_min_m=height_min_m,
            plane_threshold_m=plane_threshold_m,
            support_from_m=lo - support_gap_m,
        )
        if lo <= max_foot_m:
            if below >= below_share and below > on and nearer < occluded_share:
                # next to its foot the camera sees a surface below the board's plane: it
                # stands on that lower surface, beyond the board's edge (a depth jump)
                reason_of[k] = "beyond the board's edge: it stands below the board's plane"
            else:
                standing[k] = True
        elif nearer < occluded_share:
            reason_of[k] = f"hanging: lowest point {100 * lo:.1f} cm above the table"
            resting[k] = under
        else:
            standing[k] = True  # its foot is hidden behind something nearer
    # a high cluster next to whose foot a standing cluster rises to within support_gap_m of
    # it rests on that one (stacked, or a top cut off its sides): standing too, in turn
    changed = True
    while changed:
        changed = False
        for k, under in resting.items():
            if k in reason_of and any(standing[j] for j in under):
                del reason_of[k]
                standing[k] = True
                changed = True
    # the board: the table's readings and the footprints of what stands on the table
    standing[counts == 0] = False  # (the board takes the big ones only)
    on_board = surface.copy()
    on_board.ravel()[flat[standing[r]]] = True
    board = support_surface(pts_table, on_board)
    if board is None:
        return none, None
    # the board's distances only where a rule reads them: the feet of the clusters that
    # reach down to the plane (beyond its edge?), all points of the low ones (its rim?)
    foot_of = [k for k, lo in zip(big.tolist(), low.tolist(), strict=True) if lo <= max_foot_m]
    low_of = [k for k, hi in zip(big.tolist(), top.tolist(), strict=True) if hi < rim_top_m]
    need = [feet[k] for k in foot_of if k not in reason_of]
    need += [by_label[starts[k] : starts[k] + counts[k]] for k in low_of]
    dist_out = np.zeros(len(flat))
    dist_in = np.zeros(len(flat))
    if need:
        mark = np.zeros(len(flat), dtype=bool)
        for at in need:
            mark[at] = True
        at = np.flatnonzero(mark)
        xy = np.stack(
            [pts_table[..., 0].ravel().take(flat[at]), pts_table[..., 1].ravel().take(flat[at])],
            axis=1,
        ).astype(np.float64)
        dist_out[at], dist_in[at] = board.distances(xy)
    reasons: list[str] = []
    lows: list[float] = []
    tops: list[float] = []
    for k, lo, hi in zip(big.tolist(), low.tolist(), top.tolist(), strict=True):
        idx = by_label[starts[k] : starts[k] + counts[k]]
        reason = reason_of.get(k)
        if (
            reason is None
            and lo <= max_foot_m  # (a foot hidden or on another object: where it is unknown)
            and float(median(dist_out[feet[k]])) > beyond_m
        ):
            reason = "beyond the board's edge"
        elif reason is None and hi < rim_top_m and np.mean(dist_in[idx] < rim_m) >= rim_share:
            reason = "the board's rim"
        if reason is None:
            continue
        reasons.append(reason)
        lows.append(lo)
        tops.append(hi)
        out[rows_all[idx], cols_all[idx]] = len(reasons)
    gone = out > 0
    pts = np.stack([pts_table[..., k][gone] for k in range(3)], axis=1).astype(np.float32)
    rejected = Rejected(
        out,
        np.asarray(reasons, dtype=str) if reasons else np.zeros(0, dtype="<U1"),
        np.asarray(lows, dtype=np.float64),
        np.asarray(tops, dtype=np.float64),
        pts.reshape(-1, 3),
        out[gone].astype(np.int32),
        np.full(len(reasons), "board") if reasons else np.zeros(0, dtype="<U1"),
    )
    return rejected, board
