"""Objects of their own hue that the depth left in pieces: small, far, or seen past an occluder.

A small object standing behind a nearer one shows a few hundred pixels, often in two parts
(left and right of the occluder), and reads depth on a fraction of them; the readings it
has are noisy (mixed with the occluder's edge and the table behind) and scatter by
centimetres, so the clustering links them into groups smaller than ``min_points``, which
are dropped. The colour image still shows it: a region of a hue that neither the table nor
any object next to it has. Each such region that holds enough readings well above the
table, which no object took and which are not an object's fringe, is an object, and parts
of one hue on both sides of one nearer object are one object.

A hue is compared, not a colour: the shaded side of an object keeps its hue under a white
light but not its lightness (a cereal box's dark face differs from its lit face by 20-35 in
CIELAB but by under 20 degrees of hue), so a region next to an object of a hue within
``min_hue_deg`` of its own is that object's unread part and is left alone. Grey regions
have no hue to compare; black ones are dark.py's.
"""

from __future__ import annotations

import numpy as np

from ecgrasp.segment.cluster import UnionFind
from ecgrasp.segment.fringe import fringe_readings
from ecgrasp.segment.hue import cielab, hue_gap_deg, neighbour_colours, padded_box
from ecgrasp.stats import median_columns


def coloured_objects(
    labels: np.ndarray,
    points_table_m: np.ndarray,
    depth_m: np.ndarray,
    leftover: np.ndarray,
    rgb: np.ndarray,
    table_px: np.ndarray,
    *,
    min_hue_deg: float,
    min_chroma: float = 20.0,
    min_table_delta_e: float = 25.0,
    min_region_px: int = 40,
    min_readings: int = 15,
    high_m: float = 0.02,
    near_px: int = 5,
    near_m: float = 0.02,
    ring_px: int = 5,
    grey_chroma: float = 8.0,
    join_hue_deg: float = 30.0,
    join_nearer_m: float = 0.05,
    reach_px: int = 12,
    sample_stride: int = 4,
    max_table_samples: int = 1024,
) -> tuple[np.ndarray, int]:
    """New objects on the readings of free image regions of a hue of their own.

    The readings that may make one are the leftover readings ``high_m`` or more above the
    table on pixels of a colour of their own: CIELAB chroma at least ``min_chroma`` and at
    least ``min_table_delta_e`` from the table's median colour. A region is an 8-connected
    set of free pixels (no object's) of such a colour within ``reach_px`` of those readings.
    It is an object when:

    - it has at least ``min_region_px`` pixels;
    - it holds at least ``min_readings`` of the readings that are not an object's fringe
      (within ``near_m`` in 3-D of an object pixel within ``near_px`` in the image);
    - the hue of its mean colour differs by at least ``min_hue_deg`` from that of every
      object it borders (their pixels within ``ring_px`` of it; an object whose pixels
      there are grey, chroma under ``grey_chroma``, differs from any hue).

    Two such regions within ``join_hue_deg`` of each other's hue that both border one
    object whose pixels there lie at least ``join_nearer_m`` nearer the camera than both
    regions' readings (median depths) are the two sides of one object seen past that
    occluder: one object. A region whose occluder also borders an object of its hue (within
    ``join_hue_deg``) that lies ``join_nearer_m`` or more behind the occluder is that
    object's other side, and left alone.

    Parameters
    ----------
    labels : ndarray, (H, W) int
        Objects found so far (0 = none).
    points_table_m : ndarray, (H, W, 3) float
        Organized cloud in the table frame, metres (NaN without a reading).
    depth_m : ndarray, (H, W) float
        Camera-frame depth z, metres (NaN or 0 without a reading).
    leftover : ndarray, (H, W) bool
        Pass-through pixels (readings in the height band and the workspace) no object took.
    rgb : ndarray, (H, W, 3) uint8
        Registered colour image (RGB order).
    table_px : ndarray, (H, W) bool
        Pixels on the table plane: the median colour of every ``sample_stride``-th (at most
        ``max_table_samples`` of them) is the table's.

    Returns
    -------
    labels : ndarray, (H, W) int32
        New objects 1..k on their readings (0 elsewhere).
    k : int
    """
    import cv2

    all_labels, all_rgb = np.asarray(labels), np.asarray(rgb)
    h, w = all_labels.shape
    out = np.zeros((h, w), dtype=np.int32)
    z = points_table_m[..., 2]
    with np.errstate(invalid="ignore"):
        seeds = leftover & (z >= high_m)
    tab = np.flatnonzero(table_px.ravel()[::sample_stride]) * sample_stride
    if np.count_nonzero(seeds) < min_readings or not len(tab):
        return out, 0
    flat_rgb = all_rgb.reshape(-1, 3)
    table_lab = median_columns(cielab(flat_rgb[tab[:: len(tab) // max_table_samples + 1]]))

    def distinct_colour(lab_px: np.ndarray) -> np.ndarray:
        """(N,) bool: chromatic and unlike the table, for (N, 3) CIELAB pixels."""
        chroma2 = lab_px[:, 1] ** 2 + lab_px[:, 2] ** 2
        de2 = ((lab_px - table_lab) ** 2).sum(axis=1)
        return (chroma2 >= min_chroma**2) & (de2 >= min_table_delta_e**2)

    # the readings on pixels of a colour of their own (most leftover readings are mixed
    # pixels of the table's colour); the regions are searched within reach_px of them
    sr, sc = np.divmod(np.flatnonzero(seeds), w)
    own = distinct_colour(cielab(flat_rgb[sr * w + sc]))
    if np.count_nonzero(own) < min_readings:
        return out, 0
    sr, sc = sr[own], sc[own]
    r0, r1 = max(sr.min() - reach_px, 0), min(sr.max() + reach_px + 1, h)
    c0, c1 = max(sc.min() - reach_px, 0), min(sc.max() + reach_px + 1, w)
    hh, ww = r1 - r0, c1 - c0
    lab = all_labels[r0:r1, c0:c1]
    pts = points_table_m[r0:r1, c0:c1]
    rgb_win = all_rgb[r0:r1, c0:c1]
    seeds = np.zeros((hh, ww), dtype=bool)
    seeds[sr - r0, sc - c0] = True
    reach = cv2.dilate(
        seeds.astype(np.uint8), np.ones((2 * reach_px + 1, 2 * reach_px + 1), np.uint8)
    )
    fr, fc = np.nonzero((reach > 0) & (lab == 0))
    distinct = np.zeros((hh, ww), dtype=np.uint8)
    distinct[fr, fc] = distinct_colour(cielab(rgb_win[fr, fc]))
    n, comp, stats, _ = cv2.connectedComponentsWithStats(distinct, connectivity=8, ltype=cv2.CV_32S)
    cand = (stats[:, cv2.CC_STAT_AREA] >= min_region_px) & (
        np.bincount(comp[sr - r0, sc - c0], minlength=n) >= min_readings
    )
    cand[0] = False
    if not cand.any():
        return out, 0
    # the readings that count: the regions', less the neighbours' fringe (region by region:
    # their boxes cover far less than the box around them all)
    keep_seed = cand.take(comp[sr - r0, sc - c0])
    sr, sc = sr[keep_seed] - r0, sc[keep_seed] - c0
    sel = np.zeros((hh, ww), dtype=bool)
    sel[sr, sc] = True
    m = 2 * near_px
    for j in np.flatnonzero(cand):
        x, y, bw, bh = stats[j, :4]
        box = (slice(max(y - m, 0), y + bh + m), slice(max(x - m, 0), x + bw + m))
        mine = sel[box] & (comp[box] == j)
        sel[box] &= ~fringe_readings(mine, lab[box], pts[box], near_px=near_px, near_m=near_m)
    cand &= np.bincount(comp[sel], minlength=n) >= min_readings
    if not cand.any():
        return out, 0

    def neighbours(mine: np.ndarray, box: tuple[slice, slice]) -> list:
        return neighbour_colours(mine, box, all_labels, all_rgb, depth_m, ring_px=ring_px)

    hue_ab: dict[int, np.ndarray] = {}
    nearer: dict[int, dict[int, float]] = {}  # region -> {neighbour: its median depth}
    region_depth: dict[int, float] = {}
    for j in np.flatnonzero(cand):
        x, y, bw, bh = stats[j, :4]
        box = padded_box(r0 + y, r0 + y + bh, c0 + x, c0 + x + bw, pad=ring_px, shape=(h, w))
        # the region and its readings in the padded box (which may reach past the window)
        mine = np.zeros((box[0].stop - box[0].start, box[1].stop - box[1].start), bool)
        own = np.zeros_like(mine)
        oy, ox = r0 + y - box[0].start, c0 + x - box[1].start
        mine[oy : oy + bh, ox : ox + bw] = comp[y : y + bh, x : x + bw] == j
        own[oy : oy + bh, ox : ox + bw] = sel[y : y + bh, x : x + bw]
        own &= mine
        ab = cielab(all_rgb[box][mine])[:, 1:].mean(axis=0)
        depths: dict[int, float] = {}
        for q, q_ab, q_z in neighbours(mine, box):
            if np.hypot(*q_ab) >= grey_chroma and hue_gap_deg(ab, q_ab) < min_hue_deg:
                cand[j] = False  # the unread part of an object of its hue
                break
            if np.isfinite(q_z):
                depths[q] = q_z
        if cand[j]:
            hue_ab[int(j)], nearer[int(j)] = ab, depths
            region_depth[int(j)] = float(np.median(depth_m[box][own]))
    if not cand.any():
        return out, 0
    sel &= cand.take(comp)
    # an object seen on both sides of a nearer one may have been found on one side only:
    # a region of its hue past the same occluder is its other side, not a new object
    behind: dict[int, list[np.ndarray]] = {}

    def hues_behind(o: int) -> list[np.ndarray]:
        """Hues (a, b) of the chromatic objects bordering object ``o`` that lie at least
        ``join_nearer_m`` farther from the camera than ``o`` there."""
        if o not in behind:
            # its box from every other row and column (4x fewer pixels), padded by one more
            # pixel: an occluder is wider than that
            rr, cc = np.nonzero(all_labels[::2, ::2] == o)
            if not len(rr):
                rr, cc = np.nonzero(all_labels == o)
                rr, cc = rr // 2, cc // 2
            box = padded_box(
                2 * rr.min(),
                2 * rr.max() + 2,
                2 * cc.min(),
                2 * cc.max() + 2,
                pad=ring_px + 1,
                shape=(h, w),
            )
            mine = all_labels[box] == o
            o_z = depth_m[box][mine]
            o_z = float(np.median(o_z[o_z > 0])) if (o_z > 0).any() else float("nan")
            behind[o] = [
                q_ab
                for _, q_ab, q_z in neighbours(mine, box)
                if np.hypot(*q_ab) >= grey_chroma and q_z >= o_z + join_nearer_m
            ]
        return behind[o]

    for j in np.flatnonzero(cand):
        occluders = [
            q for q, qz in nearer[int(j)].items() if qz <= region_depth[int(j)] - join_nearer_m
        ]
        if any(
            hue_gap_deg(hue_ab[int(j)], q_ab) < join_hue_deg
            for o in occluders
            for q_ab in hues_behind(o)
        ):
            cand[j] = False
    if not cand.any():
        return out, 0
    # the two sides of one object seen past a nearer one
    ids = np.flatnonzero(cand)
    uf = UnionFind(len(ids))
    for a in range(len(ids)):
        for b in range(a + 1, len(ids)):
            ja, jb = int(ids[a]), int(ids[b])
            if hue_gap_deg(hue_ab[ja], hue_ab[jb]) >= join_hue_deg:
                continue
            far = min(region_depth[ja], region_depth[jb]) - join_nearer_m
            shared = nearer[ja].keys() & nearer[jb].keys()
            if any(max(nearer[ja][q], nearer[jb][q]) <= far for q in shared):
                uf.union(a, b)
    roots = uf.roots()
    _, group = np.unique(roots, return_inverse=True)
    lut = np.zeros(n, dtype=np.int32)
    lut[ids] = group.astype(np.int32) + 1
    out[r0:r1, c0:c1][sel] = lut.take(comp[sel])
    return out, int(group.max()) + 1
