"""Split a cluster of touching objects where they meet: a concave crease between two colours.

Two objects that touch (a can standing on a box, an eraser lying on a food box, a mug against a
bottle) are one Euclidean cluster: their surfaces are linked where they meet. Where they meet,
the surface seen by the camera has a *concave* crease (local convexity, as in LCCP: two objects
meet at a concave edge, one object's faces at convex edges). One object has concave creases too
(the inside of a cup, mug or bowl, a handle's root), so the parts a crease cuts out are kept
apart only when they differ in colour (and the inside of a container stays with it):

1. **Creases.** With the inverse depth ``q = 1/z`` (affine in the pixel on a plane), the middle
   pixel of three ``a - s, a, a + s`` along one of four image directions lies behind the chord
   of the outer two by ``z^2 (mean(q_{a-s}, q_{a+s}) - q_a)``; more than ``crease_m`` (3 mm)
   and more than ``noise_sigmas`` (4) robust standard deviations of that sag over the cluster
   (a time-of-flight cloud at 1 m sags by millimetres from noise alone) is a crease. ``s``
   spans ``baseline_m`` (8 mm) at the cluster's mean depth; a smooth bowl of 8 cm radius sags
   0.1 mm over that baseline, two faces meeting at 90 degrees 3-4 mm. The depth is first
   averaged over 3x3 cells of the cluster, on a grid subsampled so that ``s`` is 4 cells or
   more (4x fewer pixels at 0.6 m, same geometry).
2. **Cores.** The crease pixels and the cluster's outside are grown by ``close_m`` (8 mm: a
   crease is rarely seen along its whole length; the cluster's own border also cuts thin
   necks); the 4-connected rest are the cores. Cores showing at least ``min_part_area_m2`` of
   surface (sum of (z/fx)(z/fy), 10 cm^2) seed the parts; every other pixel of the cluster goes
   to the nearest seed in the image.
3. **One object's parts join again:** adjacent parts whose mean CIELAB chroma (a*, b*) differ
   by less than ``part_color`` (15; lightness, which shading changes most, is left out: a
   shaded face of a saturated colour still loses some chroma), or the median chroma of their
   saturated cells (chroma ``hue_sat`` = 12 or more, a quarter of the part's cells at least:
   a drill's orange shell with its black grip against its orange battery), and adjacent parts
   whose footprints (convex hulls in the table plane) overlap by ``rim_overlap`` (25 %, as
   ``merge_overlapping``) of the smaller one with tops (97.5th percentile of the height)
   within ``rim_top_m`` (1 cm): the outside and the inside of a cup, mug or bowl, whose
   tops are both its rim. An object standing on another rises above it and stays apart.
4. **An object standing inside another stays apart** although of a like colour: a part whose
   top lies ``inside_rise_m`` (1.5 cm) above the parts it was joined to by colour, with its
   highest points (within 1 cm of its top) a median ``inside_depth_m`` (3 cm) inside the
   convex hull of their footprints, is a can standing in a bowl, not the bowl's inside (which
   rises only to the rim, on the hull's border: a mug's inside lies outside the hull of its
   front wall). The parts it separates in the image (the bowl's halves either side of the
   can) join again when of one colour, and its cells standing 1 cm or more outside the
   footprint of its top (the bowl's front wall below the can, whose foot it hides) go back to
   the bowl.
5. **Two objects side by side stay apart** although of a like colour: adjacent parts that both
   reach down to the table (their 2nd-percentile height within ``foot_m``, 1.5 cm) with tops
   ``apart_rise_m`` (5 cm) or more apart (a cereal box and the drill lying at its foot). One
   object's concave parts lean on each other: a handle, a cup's inside or a tool's body does
   not reach the table beside its base.

A cluster left with one part is unchanged. Needs the colour image registered to the depth
image: without colour the step is not run (depth alone cut mugs and drills at their handles
in the real ``uois`` frames).
"""

from __future__ import annotations

import numpy as np

from ecgrasp.segment.convex import inside_depth
from ecgrasp.segment.label_boxes import find_objects
from ecgrasp.stats import MAD_TO_SIGMA, median, median_columns, percentile, sorted_unique

# the four image directions (with their opposites, the 8-neighbourhood)
_DIRS = ((0, 1), (1, 0), (1, 1), (1, -1))


def _triples(h: int, w: int, dy: int, dx: int):
    """Slices (before, centre, after) of the pixel triples ``a - d, a, a + d``."""
    ay, ax = abs(dy), abs(dx)
    c = (slice(ay, h - ay), slice(ax, w - ax))
    a = (slice(0, h - 2 * ay), slice(ax - dx, w - ax - dx))
    b = (slice(2 * ay, h), slice(ax + dx, w - ax + dx))
    return a, c, b


def crease_pixels(
    depth_m: np.ndarray, step_px: int, *, crease_m: float, noise_sigmas: float = 0.0
) -> np.ndarray:
    """Pixels at the bottom of a concave crease.

    Parameters
    ----------
    depth_m : ndarray, (H, W) float32
        Depth (metres) of one cluster, NaN outside it.
    step_px : int
        Pixel step ``s`` of the triples ``a - s, a, a + s``.
    crease_m : float
        How far behind the chord of its two neighbours a pixel must lie (metres).
    noise_sigmas : float
        And at least this many robust standard deviations (1.4826 x the median absolute
        deviation) of that distance over the cluster's triples: on a noisy cloud (a
        time-of-flight camera at 1 m) the noise alone sags by millimetres, and its noise is
        correlated over a few pixels (the sag between neighbouring pixels misses it). On a
        small curved object the spread of its shape raises the threshold too (fewer cuts).

    Returns
    -------
    ndarray, (H, W) bool
    """
    h, w = depth_m.shape
    out = np.zeros((h, w), dtype=bool)
    if h <= 2 * step_px and w <= 2 * step_px:
        return out
    sags = []
    with np.errstate(invalid="ignore", divide="ignore"):
        q = np.float32(1.0) / depth_m
        z2 = depth_m * depth_m
        for dy, dx in _DIRS:
            if (dy and h <= 2 * step_px) or (dx and w <= 2 * step_px):
                continue
            a, c, b = _triples(h, w, dy * step_px, dx * step_px)
            sag = np.add(q[a], q[b])
            sag *= np.float32(0.5)
            sag -= q[c]
            sag *= z2[c]
            sags.append((c, sag))
    thr = crease_m
    if noise_sigmas > 0:
        # the median absolute deviation of (at most ~4000 of) the sags
        every = max(1, sags[0][1].size // 1000)
        v = np.concatenate([sag.ravel()[::every] for _, sag in sags])
        v = v[np.isfinite(v)]
        if len(v) >= 20:
            mad = float(median(np.abs(v - median(v))))
            thr = max(thr, noise_sigmas * MAD_TO_SIGMA * mad)
    with np.errstate(invalid="ignore"):
        for c, sag in sags:
            out[c] |= sag > thr  # NaN (outside the cluster) is False
    return out


def split_touching(
    labels: np.ndarray,
    points_table: np.ndarray,
    depth_m: np.ndarray,
    rgb: np.ndarray,
    *,
    min_part_area_m2: float,
    fx: float,
    fy: float,
    baseline_m: float = 0.008,
    crease_m: float = 0.003,
    noise_sigmas: float = 4.0,
    close_m: float = 0.008,
    part_color: float = 15.0,
    rim_overlap: float = 0.25,
    rim_top_m: float = 0.01,
    inside_rise_m: float = 0.015,
    inside_depth_m: float = 0.03,
    hue_sat: float = 12.0,
    apart_rise_m: float = 0.05,
) -> tuple[np.ndarray, int]:
    """Split clusters of touching objects along concave creases between parts of two colours.

    Parameters
    ----------
    labels : ndarray, (H, W) int
        Clusters 1..n, 0 = none.
    points_table : ndarray, (H, W, 3) float
        The organized cloud in the table frame (metres, z = height above the table).
    depth_m : ndarray, (H, W) float
        Depth (metres; NaN or 0 = none) of the same pixels.
    rgb : ndarray, (H, W, 3) uint8
        Colour image registered to the depth image (RGB order).
    fx, fy : float
        Focal lengths (pixels): the pixel step, the closing radius and the areas follow the
        depth.
    min_part_area_m2 : float
        Smallest seen area of a part's core; a cluster is split only into parts this large
        (10 cm^2: a lying marker seen from 0.7 m).
    baseline_m, crease_m, noise_sigmas, close_m, part_color, rim_overlap, rim_top_m
        See the module docstring (metres; robust standard deviations; CIELAB chroma
        distance; share of a footprint).
    inside_rise_m, inside_depth_m
        Step 4 (metres; 0 rise disables it).
    hue_sat, apart_rise_m
        Step 3's saturation (CIELAB chroma; 0 leaves the mean only) and step 5's rise
        (metres; 0 disables it).

    Returns
    -------
    labels : ndarray, (H, W) int32
        Clusters 1..k: a split cluster keeps its label for its first part, the other parts
        take n+1..k (the input, as int32, when nothing was split).
    k : int
    """

    labels = np.asarray(labels)
    n = int(labels.max()) if labels.size else 0
    out = labels.astype(np.int32)
    if n == 0:
        return out, 0
    depth_m = np.asarray(depth_m, dtype=np.float32)
    f = 0.5 * (fx + fy)
    inv_ff = 1.0 / (fx * fy)
    # screened on every 2nd row and column: a cluster of fewer pixels than two parts would
    # need at 2 m cannot split
    coarse = np.ascontiguousarray(out[::2, ::2])
    count = 4 * np.bincount(coarse.ravel(), minlength=n + 1)
    min_px = 2 * min_part_area_m2 / (4.0 * inv_ff)
    cand = np.flatnonzero(count[1:] >= min_px) + 1
    if not len(cand):
        return out, n
    boxes = find_objects(coarse, max_label=n)
    h, w = out.shape
    next_label = n + 1
    for k in cand:
        cb = boxes[k - 1]
        tight = (
            slice(max(2 * cb[0].start - 1, 0), min(2 * cb[0].stop + 1, h)),
            slice(max(2 * cb[1].start - 1, 0), min(2 * cb[1].stop + 1, w)),
        )
        zk = depth_m[tight][labels[tight] == k]
        if float(np.dot(zk, zk)) * inv_ff < 2 * min_part_area_m2:
            continue
        z_mean = float(zk.mean())
        step = baseline_m * f / z_mean  # pixels
        sub = max(1, int(step // 4))  # subsampling: the step is 4+ cells
        step_c = max(2, round(step / sub))
        r_c = max(1, round(close_m * f / z_mean / sub))
        pad = (r_c + 2) * sub
        r0, c0 = max(tight[0].start - pad, 0), max(tight[1].start - pad, 0)
        r1, c1 = min(tight[0].stop + pad, h), min(tight[1].stop + pad, w)
        box = (slice(r0, r1), slice(c0, c1))
        mine = labels[box] == k
        cells, n_parts = _cores(
            mine,
            np.where(mine, depth_m[box], np.float32(0)),
            sub,
            step_c,
            r_c,
            inv_ff=inv_ff,
            crease_m=crease_m,
            noise_sigmas=noise_sigmas,
            min_part_area_m2=min_part_area_m2,
        )
        if n_parts < 2:
            continue
        cells = _join_parts(
            cells,
            n_parts,
            *_cell_colour_points(mine, rgb[box], points_table[box], sub),
            part_color=part_color,
            rim_overlap=rim_overlap,
            rim_top_m=rim_top_m,
            inside_rise_m=inside_rise_m,
            inside_depth_m=inside_depth_m,
            hue_sat=hue_sat,
            apart_rise_m=apart_rise_m,
        )
        n_parts = int(cells.max())
        if n_parts < 2:
            continue
        # back on the pixel grid: each pixel takes its cell's part
        up = np.repeat(np.repeat(cells, sub, axis=0), sub, axis=1)
        parts = np.where(mine, up[: r1 - r0, : c1 - c0], 0)
        sub_out = out[box]
        for j in range(2, n_parts + 1):
            sub_out[parts == j] = next_label
            next_label += 1
    return out, next_label - 1


def _cores(
    mine: np.ndarray,
    depth: np.ndarray,
    sub: int,
    step_c: int,
    r_c: int,
    *,
    inv_ff: float,
    crease_m: float,
    noise_sigmas: float,
    min_part_area_m2: float,
) -> tuple[np.ndarray, int]:
    """Steps 1-2 for one cluster on the grid of ``sub`` x ``sub`` cells.

    Parameters
    ----------
    mine : ndarray, (H, W) bool
        The cluster's pixels.
    depth : ndarray, (H, W) float32
        Their depth (metres), 0 elsewhere.

    Returns
    -------
    parts : ndarray, (ceil(H / sub), ceil(W / sub)) int32
        Each cell holding a pixel of the cluster: its part 1..k (the nearest big core).
    k : int
        Number of parts (1 when the cluster does not split).
    """
    import cv2

    mine, depth = _pad_to(mine, sub), _pad_to(depth, sub)
    cnt = _cell_mean(mine.astype(np.float32), sub)
    zs = _cell_mean(depth, sub)
    area_c = _cell_mean(depth * depth, sub)
    cell = cnt > 0
    # 3x3 mean of the cluster's depth over the cells, NaN outside the cluster
    num = cv2.boxFilter(zs, -1, (3, 3), normalize=False, borderType=cv2.BORDER_CONSTANT)
    den = cv2.boxFilter(cnt, -1, (3, 3), normalize=False, borderType=cv2.BORDER_CONSTANT)
    zm = np.where(cell, num / np.maximum(den, np.float32(1e-6)), np.float32(np.nan))
    bnd = crease_pixels(zm, step_c, crease_m=crease_m, noise_sigmas=noise_sigmas)
    if not bnd.any():
        return cell.astype(np.int32), 1
    grown = cv2.dilate(
        (bnd | ~cell).astype(np.uint8),
        np.ones((2 * r_c + 1, 2 * r_c + 1), np.uint8),
        borderType=cv2.BORDER_CONSTANT,
        borderValue=1,
    )
    core = (cell & (grown == 0)).astype(np.uint8)
    n_core, core_lab = cv2.connectedComponents(core, connectivity=4)
    if n_core < 3:
        return cell.astype(np.int32), 1
    core_area = np.bincount(core_lab.ravel(), weights=area_c.ravel(), minlength=n_core)
    core_area *= inv_ff * sub * sub
    big = np.flatnonzero(core_area[1:] >= min_part_area_m2) + 1
    if len(big) < 2:
        return cell.astype(np.int32), 1
    lut = np.zeros(n_core, dtype=np.int32)
    lut[big] = np.arange(1, len(big) + 1, dtype=np.int32)
    return _grow(lut.take(core_lab), cell), len(big)


def _cell_colour_points(
    mine: np.ndarray, rgb: np.ndarray, points_table: np.ndarray, sub: int
) -> tuple[np.ndarray, np.ndarray]:
    """Mean CIELAB colour (8-bit encoding) of each cell's cluster pixels, and the table-frame
    point of its middle pixel (NaN where that pixel is not the cluster's)."""
    import cv2

    m8 = _pad_to(mine.astype(np.uint8), sub)
    hh, ww = m8.shape[0] // sub, m8.shape[1] // sub
    rgb_m = _pad_to(rgb * mine[..., None], sub).astype(np.float32)
    if sub > 1:
        # INTER_AREA at a whole factor: the mean over each cell
        rgb_c = cv2.resize(rgb_m, (ww, hh), interpolation=cv2.INTER_AREA)
        frac = cv2.resize(m8.astype(np.float32), (ww, hh), interpolation=cv2.INTER_AREA)
        rgb_c /= np.maximum(frac, np.float32(1e-6))[..., None]
    else:
        rgb_c = rgb_m
    lab_c = cv2.cvtColor(np.clip(rgb_c + 0.5, 0, 255).astype(np.uint8), cv2.COLOR_RGB2LAB)
    o = sub // 2
    pts_c = _pad_to(points_table, sub)[o::sub, o::sub]
    pts_c = np.where(m8[o::sub, o::sub, None] > 0, pts_c, np.float32(np.nan))
    return lab_c, pts_c


def _cell_mean(a: np.ndarray, sub: int) -> np.ndarray:
    """Mean of each ``sub`` x ``sub`` cell of a float32 image whose sides are multiples of
    ``sub`` (``cv2.INTER_AREA`` at a whole factor)."""
    import cv2

    if sub == 1:
        return a
    return cv2.resize(a, (a.shape[1] // sub, a.shape[0] // sub), interpolation=cv2.INTER_AREA)


def _pad_to(a: np.ndarray, sub: int, value=0) -> np.ndarray:
    """``a`` padded at the bottom and right to multiples of ``sub`` rows and columns."""
    h, w = a.shape[:2]
    ph, pw = -h % sub, -w % sub
    if not (ph or pw):
        return a
    # (np.pad's result, without its overhead: 20 vs 5 us per call)
    out = np.empty((h + ph, w + pw, *a.shape[2:]), dtype=a.dtype)
    out[:h, :w] = a
    out[h:] = value
    out[:h, w:] = value
    return out


def _grow(seeds: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Every pixel of ``mask`` takes the label of its nearest seed pixel (image distance)."""
    import cv2

    free = (seeds == 0).astype(np.uint8)
    _, idx = cv2.distanceTransformWithLabels(free, cv2.DIST_L2, 3, labelType=cv2.DIST_LABEL_PIXEL)
    # DIST_LABEL_PIXEL numbers the zero (seed) pixels 1.. in raster order
    seed_vals = seeds.ravel()[free.ravel() == 0]
    lut = np.zeros(len(seed_vals) + 1, dtype=np.int32)
    lut[1:] = seed_vals
    return np.where(mask, lut.take(idx), 0)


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


def _join_parts(
    parts: np.ndarray,
    n: int,
    lab: np.ndarray,
    points_table: np.ndarray,
    *,
    part_color: float,
    rim_overlap: float,
    rim_top_m: float,
    inside_rise_m: float = 0.0,
    inside_depth_m: float = 0.03,
    hue_sat: float = 0.0,
    apart_rise_m: float = 0.0,
    foot_m: float = 0.015,
    cell_m: float = 0.005,
) -> np.ndarray:
    """Step 3: join adjacent parts of one colour, and adjacent parts whose footprints overlap
    by ``rim_overlap`` of the smaller one with tops within ``rim_top_m`` (the inside and the
    outside of a container; footprints rasterised on ``cell_m`` cells). Returns parts 1..k."""
    import cv2

    flat = parts.ravel()
    sel = flat > 0
    pid = flat[sel] - 1
    chroma, med = part_chroma(lab.reshape(-1, 3)[sel], pid, n, hue_sat=hue_sat)
    pairs = []
    for a, b in ((parts[:, :-1], parts[:, 1:]), (parts[:-1, :], parts[1:, :])):
        m = (a != b) & (a > 0) & (b > 0)
        if m.any():
            pairs.append(np.minimum(a[m], b[m]) * (n + 1) + np.maximum(a[m], b[m]))
    if not pairs:
        return parts
    code = sorted_unique(np.concatenate(pairs))
    uniq = np.stack([code // (n + 1), code % (n + 1)], 1) - 1
    join = np.linalg.norm(chroma[uniq[:, 0]] - chroma[uniq[:, 1]], axis=1) < part_color
    if hue_sat > 0:
        with np.errstate(invalid="ignore"):
            join |= np.linalg.norm(med[uniq[:, 0]] - med[uniq[:, 1]], axis=1) < part_color
    if (rim_overlap <= 1 and not join.all()) or ((inside_rise_m or apart_rise_m) and join.any()):
        # at most ~4000 points (every k-th cell) for the footprints and tops
        every = max(1, len(pid) // 4000)
        pts = points_table.reshape(-1, 3)[sel][::every]
        ok = np.isfinite(pts).all(axis=1)
        pts, pid_ok = pts[ok], pid[::every][ok]
        cells = np.floor((pts[:, :2] - pts[:, :2].min(axis=0)) / cell_m).astype(np.int32)
        gh, gw = int(cells[:, 1].max()) + 1, int(cells[:, 0].max()) + 1
        srt = np.argsort(pid_ok, kind="stable")
        bnds = np.searchsorted(pid_ok[srt], np.arange(n + 1))
        tops, lows = np.array(
            [
                percentile(pts[srt[bnds[i] : bnds[i + 1]], 2], [97.5, 2.0])
                if bnds[i + 1] > bnds[i]
                else (-np.inf, np.inf)
                for i in range(n)
            ]
        ).T.reshape(2, n)
    if apart_rise_m > 0 and join.any():
        # two parts that both stand on the table (their lowest points at its surface) with
        # tops far apart are two objects side by side, whatever their colours (a box and a
        # drill lying at its foot); one object's parts lean on each other (a handle, a cup's
        # inside, a drill on its battery do not reach down to the table)
        lo_i, lo_j = lows[uniq[:, 0]], lows[uniq[:, 1]]
        rise = np.abs(tops[uniq[:, 0]] - tops[uniq[:, 1]])
        join &= ~((lo_i <= foot_m) & (lo_j <= foot_m) & (rise >= apart_rise_m))
    if rim_overlap <= 1 and not join.all():
        foot = {}
        for e in np.flatnonzero(~join):
            i, j = uniq[e]
            if abs(tops[i] - tops[j]) > rim_top_m:
                continue
            for q in (i, j):
                if q not in foot:
                    grid = np.zeros((gh, gw), np.uint8)
                    c = cells[srt[bnds[q] : bnds[q + 1]]]
                    grid[c[:, 1], c[:, 0]] = 1
                    occ = cv2.findNonZero(grid)
                    if occ is not None and len(occ) >= 3:
                        cv2.fillConvexPoly(grid, cv2.convexHull(occ), 1)
                    foot[q] = grid.astype(bool)
            inter = np.count_nonzero(foot[i] & foot[j])
            smaller = min(np.count_nonzero(foot[i]), np.count_nonzero(foot[j]))
            if smaller and inter >= rim_overlap * smaller:
                join[e] = True
    extra = np.zeros((0, 2), dtype=np.int64)
    if inside_rise_m > 0 and join.any() and len(pts) >= 3:
        join, extra, cut, top_hulls = _keep_inner_objects_apart(
            join,
            uniq,
            tops,
            pts,
            pid_ok,
            chroma,
            rise_m=inside_rise_m,
            depth_m=inside_depth_m,
            part_color=part_color,
        )
        if cut:
            parts = _give_back_outside(parts, points_table, cut, top_hulls, margin_m=0.01)
    root = np.arange(n)

    def find(i: int) -> int:
        while root[i] != i:
            i = root[i]
        return i

    for i, j in np.concatenate([uniq[join], extra]):
        ri, rj = find(i), find(j)
        root[max(ri, rj)] = min(ri, rj)
    roots = np.array([find(i) for i in range(n)])
    _, dense = np.unique(roots, return_inverse=True)
    lut = np.zeros(n + 1, dtype=np.int32)
    lut[1:] = dense + 1
    return lut.take(parts)


def _keep_inner_objects_apart(
    join: np.ndarray,
    pairs: np.ndarray,
    tops_m: np.ndarray,
    points_m: np.ndarray,
    pid: np.ndarray,
    chroma: np.ndarray,
    *,
    rise_m: float,
    depth_m: float,
    part_color: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Undo the colour join of a part that stands inside the others (a can in a bowl).

    A part whose top lies ``rise_m`` above the top of a neighbour it was joined to, with its
    highest points (within 1 cm of its top) a median ``depth_m`` or more inside the convex
    hull of the whole cluster's footprint, stands inside or on the rest: the inside of a
    container rises only to the container's own rim, on the hull's border. The neighbours
    that such a part separates in the image (the two halves of a bowl either side of a can)
    join again when they are of one colour.

    Parameters
    ----------
    join : ndarray, (P,) bool
        Whether each adjacent pair joins.
    pairs : ndarray, (P, 2) int
        The pairs' parts (0-based).
    tops_m : ndarray, (n,) float
        Each part's top (97.5th percentile of its height, metres).
    points_m, pid : ndarray, (M, 3) float and (M,) int
        Sampled points of the cluster in the table frame (metres) and their part.
    chroma : ndarray, (n, 2) float
        Each part's mean CIELAB chroma.

    Returns
    -------
    join : ndarray, (P,) bool
    extra : ndarray, (E, 2) int
        Pairs of parts to join that are not adjacent in the image.
    """
    import cv2

    # each part's colour-joined neighbours that it rises above
    lower: dict[int, list[tuple[int, int]]] = {}
    for e in np.flatnonzero(join):
        for i, j in (pairs[e], pairs[e][::-1]):
            if tops_m[i] - tops_m[j] >= rise_m:
                lower.setdefault(int(i), []).append((int(j), int(e)))
    join = join.copy()
    cut: dict[int, list[int]] = {}
    top_hulls: dict[int, np.ndarray] = {}
    for i, around in lower.items():
        rest = points_m[np.isin(pid, [j for j, _ in around]), :2]
        top = points_m[pid == i]
        top = top[top[:, 2] >= tops_m[i] - 0.01]
        if len(rest) < 3 or not len(top):
            continue
        d = inside_depth(cv2.convexHull(rest.astype(np.float32)), top[:, :2])
        if float(np.median(d)) >= depth_m:
            join[[e for _, e in around]] = False
            cut[i] = [j for j, _ in around]
            top_hulls[i] = cv2.convexHull(top[:, :2].astype(np.float32))
    extra = []
    for around in cut.values():
        for a in range(len(around)):
            for b in range(a + 1, len(around)):
                i, j = around[a], around[b]
                if np.linalg.norm(chroma[i] - chroma[j]) < part_color:
                    extra.append((i, j))
    return join, np.asarray(extra, dtype=np.int64).reshape(-1, 2), cut, top_hulls


def _give_back_outside(
    parts: np.ndarray,
    points_table: np.ndarray,
    cut: dict[int, list[int]],
    top_hulls: dict[int, np.ndarray],
    *,
    margin_m: float,
    cell_m: float = 0.002,
) -> np.ndarray:
    """Cells of an inner object's part whose point stands ``margin_m`` or more outside the
    footprint of its top (the hull of its highest points) belong to the object around it:
    the front wall of a bowl, seen below the can standing in it, has no crease to the can
    (the can's foot is hidden behind the wall). They go to the first part the inner one was
    cut from (distances on a grid of ``cell_m`` cells). ``parts`` holds parts 1..n; ``cut``
    and ``top_hulls`` are 0-based."""
    import cv2

    parts = parts.copy()
    for i, hull in top_hulls.items():
        rr, cc = np.nonzero(parts == i + 1)
        xy = points_table[rr, cc, :2]
        ok = np.isfinite(xy).all(axis=1)
        if not ok.any():
            continue
        # the distance outside the hull on a grid of cell_m cells (cv2's distance transform)
        lo = np.minimum(xy[ok].min(axis=0), hull.reshape(-1, 2).min(axis=0))
        ij = np.zeros((len(rr), 2), dtype=np.int64)
        ij[ok] = np.floor((xy[ok] - lo) / cell_m)
        hv = np.round((hull.reshape(-1, 2) - lo) / cell_m).astype(np.int32)
        gw = int(max(ij[ok, 0].max(), hv[:, 0].max())) + 2
        gh = int(max(ij[ok, 1].max(), hv[:, 1].max())) + 2
        grid = np.ones((gh, gw), np.uint8)
        cv2.fillConvexPoly(grid, hv, 0)
        dist = cv2.distanceTransform(grid, cv2.DIST_L2, 3) * cell_m
        out = np.zeros(len(rr), dtype=bool)
        out[ok] = dist[ij[ok, 1], ij[ok, 0]] >= margin_m
        parts[rr[out], cc[out]] = cut[i][0] + 1
    return parts
