"""Split an object standing on another (a can on a box) at the face that supports it.

An object standing on another one touches it along the lower one's top face, and the two are
one Euclidean cluster. Seen from above at a slant, the can's front often continues the box's
front with no concave crease between them (``split_touching`` finds none), but the box's top
face shows beside the can. So, with the registered colour image:

1. **The supporting face.** The cluster's pixels whose surface normal is vertical (``|n_z|`` ≥
   ``face_normal_z``, 0.95; the normal from the cross product of the table-frame points 2
   pixels either side) and that lie at least ``min_face_height_m`` (2 cm) above the table and
   as far below the cluster's top (its 97.5th height percentile) form horizontal faces. Their
   seen area (sum of (z/fx)(z/fy)) in ``face_window_m`` (1 cm) height windows (stepped by half
   a window) from the table up: the lowest window of at least ``min_face_area_m2`` (2 cm^2) is
   the face, at height ``h_f`` (the window's middle).
2. **The objects on it** are the cluster's pixels more than 1 cm above ``h_f``, in 8-connected
   pieces of at least ``min_part_area_m2`` (10 cm^2) of seen area. A piece stands on the face
   when:
   - at least ``support_share`` (60 %) of its points lie over the face (within 1.5 cm of the
     convex hull of the cluster's points within 1 cm of ``h_f``): it is carried by it;
   - at least ``face_around`` (30 %) of those face points lie 1 cm or more outside the
     piece's own footprint (its convex hull): the face shows around it. A lid is no object on
     its box: the box's rim under it lies inside the lid's footprint (18 % outside for the red
     lid of ``uois`` frame 5, 41-43 % for a can on a box and a tin on a box);
   - its colour differs from the rest of the cluster by ``part_color`` (15) or more: the
     median CIELAB chroma of the saturated pixels when both have them, else the mean
     (:func:`ecgrasp.segment.chroma.part_chroma`); one object's parts above and below a
     face of its own (a drill lying on its side, a block's studs) share their colours.
3. A piece that stands on the face becomes an object, with the pixels of the rest that rise
   3 mm or more above ``h_f`` inside its footprint (its foot, below the cut).

Objects side by side on the face and touching (a tin and an eraser lying on a box) come out
as one piece; the test runs once more inside each piece, for a face ``min_face_height_m``
above the first (the eraser's top, which the tin rises above), the foot counted from the first
face. Needs the colour image registered to the depth image: without colour the step is not
run.
"""

from __future__ import annotations

import numpy as np

from ecgrasp.camera import seen_area_m2
from ecgrasp.segment.chroma import part_chroma
from ecgrasp.segment.convex import inside_depth
from ecgrasp.segment.hue import lab8
from ecgrasp.segment.label_boxes import find_objects
from ecgrasp.stats import percentile

#: the pieces above the cut are 8-connected (step 2): a diagonal step joins one object's pixels
_CONNECTIVITY = 8
#: the cluster's top is the 97.5th percentile of its heights, as everywhere in segment
#: (``stats.low_and_top``, ``cluster.top_height``): the highest few are mixed pixels and noise
_TOP_RANK = 97.5
#: fewer heights than this (every 2nd row and column) make no top to rank: a guard, not a size
#: gate (that is ``min_part_area_m2``'s seen area, met first; 25 heights at least on the
#: uois and simulated frames)
_MIN_TOP_SAMPLES = 10
#: the top from about this many of the cluster's heights at most (for speed)
_TOP_SAMPLES = 4000
#: the colours from about this many pixels of the piece and the rest at most (for speed)
_COLOUR_SAMPLES = 4000


def split_stacked(
    labels: np.ndarray,
    points_table: np.ndarray,
    depth_m: np.ndarray,
    rgb: np.ndarray,
    *,
    min_face_area_m2: float,
    fx: float,
    fy: float,
    min_face_height_m: float = 0.02,
    min_part_area_m2: float = 1e-3,
    face_normal_z: float = 0.95,
    support_share: float = 0.6,
    face_around: float = 0.3,
    part_color: float = 15.0,
    hue_sat: float = 12.0,
    cut_above_m: float = 0.01,
    face_band_m: float = 0.01,
    support_margin_m: float = 0.015,
    around_margin_m: float = 0.01,
    foot_rise_m: float = 0.003,
    face_window_m: float = 0.01,
) -> tuple[np.ndarray, int]:
    """Split off the objects standing on a horizontal face of another object's cluster.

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
        Focal lengths (pixels), for the seen areas.
    min_face_area_m2, min_face_height_m, min_part_area_m2, face_normal_z, support_share,
    face_around, part_color, hue_sat
        See the module docstring (m^2; metres; |n_z|; shares; CIELAB chroma).
    cut_above_m, face_band_m, support_margin_m, around_margin_m, foot_rise_m
        Step 2's cut above the face, the face's points about it, the margins of its hull and
        of a piece's footprint, and step 3's foot above the face (metres; 1 cm, 1 cm, 1.5 cm,
        1 cm and 3 mm in the module docstring).
    face_window_m
        Step 1's height window whose horizontal pixels' seen area is one face (metres; the
        windows step by half of it).

    Returns
    -------
    labels : ndarray, (H, W) int32
        Clusters 1..k: a split cluster keeps its label for the lower object, the objects on
        it take n+1..k.
    k : int
    """
    out = np.asarray(labels).astype(np.int32)
    n = int(out.max()) if out.size else 0
    if n == 0:
        return out, 0
    opts = dict(
        min_face_area_m2=min_face_area_m2,
        min_face_height_m=min_face_height_m,
        min_part_area_m2=min_part_area_m2,
        face_normal_z=face_normal_z,
        support_share=support_share,
        face_around=face_around,
        part_color=part_color,
        hue_sat=hue_sat,
        cut_above_m=cut_above_m,
        face_band_m=face_band_m,
        support_margin_m=support_margin_m,
        around_margin_m=around_margin_m,
        foot_rise_m=foot_rise_m,
        face_window_m=face_window_m,
    )
    return _split_clusters(out, n, points_table, depth_m, rgb, fx=fx, fy=fy, **opts)


def _split_clusters(
    out: np.ndarray,
    n: int,
    points_table: np.ndarray,
    depth_m: np.ndarray,
    rgb: np.ndarray,
    *,
    fx: float,
    fy: float,
    **opts,
) -> tuple[np.ndarray, int]:
    """:func:`split_stacked` on ``out`` ((H, W) int32, clusters 1..n; relabelled in place),
    with the keywords ``opts`` of :func:`_objects_on_face`."""
    depth = np.asarray(depth_m, dtype=np.float32)
    inv_ff = np.float32(seen_area_m2(1.0, fx, fy))
    sel = out > 0
    seen = np.bincount(out[sel], weights=seen_area_m2(depth[sel], fx, fy), minlength=n + 1)
    next_label = n + 1
    for k, box in enumerate(find_objects(out, max_label=n), start=1):
        # a cluster too small for two objects of min_part_area_m2 is not looked at
        if box is None or seen[k] < 2 * opts["min_part_area_m2"]:
            continue
        mine = out[box] == k
        args = (points_table[box], depth[box], rgb[box], float(inv_ff))
        found = _objects_of_cluster(mine, *args, **opts)
        sub = out[box]
        for piece in found:
            sub[piece] = next_label
            next_label += 1
    return out, next_label - 1


def _objects_of_cluster(
    mine: np.ndarray,
    points: np.ndarray,
    depth: np.ndarray,
    rgb: np.ndarray,
    inv_ff: float,
    **opts,
) -> list[np.ndarray]:
    """The objects standing on a face of one cluster (in its bounding box): those on its first
    face, and inside each of them those on a face of their own. ``opts``: the keywords of
    :func:`_objects_on_face`. Returns their (H, W) bool masks, disjoint."""
    args = (points, depth, rgb, inv_ff)
    pieces, h_f = _objects_on_face(mine, *args, **opts)
    # objects side by side on the face (a tin and an eraser lying on a box) are one piece;
    # one more cut inside each piece parts them when one rises above the other's top, its
    # foot counted from the first face
    found = []
    for piece in pieces:
        inner, _ = _objects_on_face(piece, *args, foot_from_m=h_f, **opts)
        for q in inner:
            piece &= ~q
        found += [piece, *inner]
    return found


def _normal_z(points: np.ndarray) -> np.ndarray:
    """|n_z| of the surface normal at each pixel, from the points 1 pixel either side (NaN
    where a neighbour is missing)."""
    h, w, _ = points.shape
    dx = np.full((h, w, 3), np.nan, np.float32)
    dy = np.full((h, w, 3), np.nan, np.float32)
    dx[:, 1:-1] = points[:, 2:] - points[:, :-2]
    dy[1:-1] = points[2:] - points[:-2]
    cz = dx[..., 0] * dy[..., 1] - dx[..., 1] * dy[..., 0]
    cx = dx[..., 1] * dy[..., 2] - dx[..., 2] * dy[..., 1]
    cy = dx[..., 2] * dy[..., 0] - dx[..., 0] * dy[..., 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.abs(cz) / np.sqrt(cx * cx + cy * cy + cz * cz)


def _objects_on_face(
    mine: np.ndarray,
    points: np.ndarray,
    depth: np.ndarray,
    rgb: np.ndarray,
    inv_ff: float,
    *,
    min_face_area_m2: float,
    min_face_height_m: float,
    min_part_area_m2: float,
    face_normal_z: float,
    support_share: float,
    face_around: float,
    part_color: float,
    hue_sat: float,
    cut_above_m: float,
    face_band_m: float,
    support_margin_m: float,
    around_margin_m: float,
    foot_rise_m: float,
    face_window_m: float,
    foot_from_m: float | None = None,
) -> tuple[list[np.ndarray], float]:
    """Steps 1-3 for one cluster (in its bounding box): the masks of the objects on its face
    and the face's height ``h_f`` (NaN when there is none). An object's foot is counted from
    ``foot_from_m`` (default ``h_f``)."""
    import cv2

    pts = points
    h_f = _face_height(
        mine,
        pts,
        depth,
        inv_ff,
        min_face_area_m2=min_face_area_m2,
        min_face_height_m=min_face_height_m,
        face_normal_z=face_normal_z,
        face_window_m=face_window_m,
        foot_from_m=foot_from_m,
    )
    if h_f is None:
        return [], float("nan")
    z = pts[..., 2]
    ok = mine & np.isfinite(z)
    with np.errstate(invalid="ignore"):
        upper = ok & (z > h_f + cut_above_m)
        lower = ok & ~upper
        face_xy = pts[lower & (np.abs(z - h_f) < face_band_m)][:, :2]
    if len(face_xy) < 3 or not upper.any():
        return [], float("nan")
    face_xy = _thin(face_xy)
    face_hull = cv2.convexHull(np.ascontiguousarray(face_xy, dtype=np.float32))
    _, comp, stats, _ = cv2.connectedComponentsWithStats(
        upper.astype(np.uint8), connectivity=_CONNECTIVITY
    )
    # a piece of fewer pixels than min_part_area_m2 at the cluster's farthest depth is too small
    z_far = float(np.nanmax(np.where(ok, depth, np.nan)))
    min_px = min_part_area_m2 / (inv_ff * z_far * z_far)
    lab = None
    pieces = []
    for c in np.flatnonzero(stats[1:, cv2.CC_STAT_AREA] >= min_px) + 1:
        piece = _component(comp, stats, c)
        d_piece = depth[piece]
        if float(np.dot(d_piece, d_piece)) * inv_ff < min_part_area_m2:
            continue
        xy = _thin(pts[piece][:, :2])
        if (inside_depth(face_hull, xy) >= -support_margin_m).mean() < support_share:
            continue
        hull = cv2.convexHull(np.ascontiguousarray(xy, dtype=np.float32))
        if (inside_depth(hull, face_xy) <= -around_margin_m).mean() < face_around:
            continue
        if lab is None:
            lab = lab8(rgb)
        if _colour_distance(lab, lower, piece, hue_sat=hue_sat) < part_color:
            continue
        # its foot below the cut: the rest's pixels rising above the face inside its footprint
        foot_base_m = h_f if foot_from_m is None else foot_from_m
        _add_foot(piece, lower, hull, pts, foot_base_m + foot_rise_m)
        pieces.append(piece)
    return pieces, h_f


def _face_height(
    mine: np.ndarray,
    pts: np.ndarray,
    depth: np.ndarray,
    inv_ff: float,
    *,
    min_face_area_m2: float,
    min_face_height_m: float,
    face_normal_z: float,
    face_window_m: float,
    foot_from_m: float | None,
) -> float | None:
    """Step 1: the height ``h_f`` (metres) of the cluster's supporting face, the middle of the
    lowest ``face_window_m`` window of horizontal pixels seen over ``min_face_area_m2``; None
    when there is none. ``mine`` (H, W) bool, ``pts`` (H, W, 3) table frame (metres),
    ``depth`` (H, W) metres, ``inv_ff`` ``1 / (fx fy)``."""
    # the faces on every 2nd row and column (normals from the points 2 pixels either side);
    # the full grid only once there is a face
    pts2 = pts[::2, ::2]
    ok2 = mine[::2, ::2] & np.isfinite(pts2[..., 2])
    if ok2.sum() < _MIN_TOP_SAMPLES:
        return None
    pts2 = np.where(ok2[..., None], pts2, np.float32(np.nan)).astype(np.float32, copy=False)
    z2 = pts2[..., 2]
    top = float(percentile(_thin(z2[ok2], _TOP_SAMPLES), _TOP_RANK))
    # the face lies min_face_height_m above the table, or above the face that carries this
    lowest = min_face_height_m + (0.0 if foot_from_m is None else foot_from_m)
    # the heights a face may lie at must hold one window
    if top - min_face_height_m - lowest < face_window_m:
        return None
    with np.errstate(invalid="ignore"):
        flat = ok2 & (z2 >= lowest) & (z2 <= top - min_face_height_m)
        if not flat.any():
            return None
        flat &= _normal_z(pts2) >= face_normal_z
    if not flat.any():
        return None
    # seen area of the horizontal pixels in bins of half a window; windows of two bins
    bin_m = face_window_m / 2
    edges = np.arange(lowest, top - min_face_height_m + bin_m, bin_m)
    if len(edges) < 3:
        return None
    d2 = depth[::2, ::2][flat]
    hist, _ = np.histogram(z2[flat], bins=edges, weights=4 * inv_ff * d2 * d2)
    window = hist[:-1] + hist[1:]
    cand = np.flatnonzero(window >= min_face_area_m2)
    if not len(cand):
        return None
    return float(edges[cand[0] + 1])


def _component(comp: np.ndarray, stats: np.ndarray, c: int) -> np.ndarray:
    """The (H, W) bool mask of component ``c`` of ``cv2.connectedComponentsWithStats``
    (``comp``, its labels; ``stats``, their boxes), filled within its bounding box only."""
    import cv2

    x0, y0 = stats[c, cv2.CC_STAT_LEFT], stats[c, cv2.CC_STAT_TOP]
    bw, bh = stats[c, cv2.CC_STAT_WIDTH], stats[c, cv2.CC_STAT_HEIGHT]
    piece = np.zeros(comp.shape, dtype=bool)
    win = (slice(y0, y0 + bh), slice(x0, x0 + bw))
    piece[win] = comp[win] == c
    return piece


def _colour_distance(
    lab: np.ndarray, lower: np.ndarray, piece: np.ndarray, *, hue_sat: float
) -> float:
    """CIELAB chroma distance between ``piece`` and the rest of the cluster below the cut
    (``lower``; both (H, W) bool; ``lab`` (H, W, 3) uint8): of the saturated pixels' medians
    when both have them, else of the means (:func:`ecgrasp.segment.chroma.part_chroma`)."""
    both = lower | piece
    every = max(1, int(both.sum()) // _COLOUR_SAMPLES)
    mean, med = part_chroma(
        lab[both][::every], piece[both][::every].astype(np.int64), 2, hue_sat=hue_sat
    )
    if np.isfinite(med).all():
        return np.linalg.norm(med[0] - med[1])
    return np.linalg.norm(mean[0] - mean[1])


def _add_foot(
    piece: np.ndarray, lower: np.ndarray, hull: np.ndarray, pts: np.ndarray, foot_z_m: float
) -> None:
    """Step 3: the pixels of ``lower`` ((H, W) bool) at ``foot_z_m`` or higher (metres) whose
    point (``pts``, (H, W, 3), table frame) lies inside ``hull`` (the piece's footprint,
    (K, 1, 2) float32) join ``piece`` ((H, W) bool, in place): its foot below the cut."""
    z = pts[..., 2]
    with np.errstate(invalid="ignore"):
        foot = lower & (z >= foot_z_m)
        # only those inside the hull's bounding box (in x, y) can be inside it
        (hx0, hy0), (hx1, hy1) = (
            hull.reshape(-1, 2).min(axis=0),
            hull.reshape(-1, 2).max(axis=0),
        )
        foot &= (pts[..., 0] >= hx0) & (pts[..., 0] <= hx1)
        foot &= (pts[..., 1] >= hy0) & (pts[..., 1] <= hy1)
    if foot.any():
        rr, cc = np.nonzero(foot)
        inside = inside_depth(hull, pts[rr, cc, :2]) >= 0
        piece[rr[inside], cc[inside]] = True


def _thin(xy: np.ndarray, most: int = 1500) -> np.ndarray:
    """Every k-th of the points, at most about ``most`` of them (shares, hulls, the top)."""
    return xy[:: max(1, len(xy) // most)]
