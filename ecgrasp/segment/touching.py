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
   saturated cells (chroma ``hue_sat`` = 12 or more, ``hue_sat_share`` = a quarter of the
   part's cells at least: a drill's orange shell with its black grip against its orange
   battery), and adjacent parts whose footprints (convex hulls in the table plane) overlap
   by ``rim_overlap`` (25 %, as ``merge_overlapping``) of the smaller one with tops (97.5th
   percentile of the height) within ``rim_top_m`` (1 cm): the outside and the inside of a
   cup, mug or bowl, whose tops are both its rim. An object standing on another rises above
   it and stays apart.
4. **An object standing inside another stays apart** although of a like colour: a part whose
   top lies ``inside_rise_m`` (1.5 cm) above the parts it was joined to by colour, with its
   highest points (within ``inside_top_m``, 1 cm, of its top) a median ``inside_depth_m``
   (3 cm) inside the convex hull of their footprints, is a can standing in a bowl, not the
   bowl's inside (which rises only to the rim, on the hull's border: a mug's inside lies
   outside the hull of its front wall). The parts it separates in the image (the bowl's
   halves either side of the can) join again when of one colour, and its cells standing
   ``inside_margin_m`` (1 cm) or more outside the footprint of its top (the bowl's front
   wall below the can, whose foot it hides) go back to the bowl.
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

from dataclasses import dataclass

import numpy as np

from ecgrasp.camera import seen_area_m2
from ecgrasp.segment.cell_grid import cell_colour_points, cells_to_pixels
from ecgrasp.segment.chroma import part_chroma
from ecgrasp.segment.crease import crease_parts, crease_pixels
from ecgrasp.segment.label_boxes import find_objects
from ecgrasp.segment.touching_join import join_parts as _join_parts

# crease_pixels and part_chroma (steps 1 and 3) are also this module's, where they were first
__all__ = ["crease_pixels", "part_chroma", "split_touching"]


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
    inside_top_m: float = 0.01,
    inside_margin_m: float = 0.01,
    hue_sat: float = 12.0,
    hue_sat_share: float = 0.25,
    apart_rise_m: float = 0.05,
    foot_m: float = 0.015,
    footprint_cell_m: float = 0.005,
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
    inside_rise_m, inside_depth_m, inside_top_m, inside_margin_m
        Step 4: the rise, the depth, the band of the highest points and the margin of the
        cells given back (metres; 0 rise disables it).
    hue_sat, hue_sat_share, apart_rise_m
        Step 3's saturation (CIELAB chroma; 0 leaves the mean only) and the share of a
        part's cells that must have it, and step 5's rise (metres; 0 disables it).
    foot_m, footprint_cell_m
        Step 5's foot (metres above the table) and the cell of steps 3-5's footprints (metres).

    Returns
    -------
    labels : ndarray, (H, W) int32
        Clusters 1..k: a split cluster keeps its label for its first part, the other parts
        take n+1..k (the input, as int32, when nothing was split).
    k : int
    """

    # the keywords, fx, fy and every threshold, are the fields of _Thresholds by their names
    # (a keyword without its field or a field without its keyword is a TypeError here)
    keywords = dict(locals())
    for data in ("labels", "points_table", "depth_m", "rgb"):
        del keywords[data]
    rule = _Thresholds(**keywords)
    return _split_clusters(labels, points_table, depth_m, rgb, rule)


@dataclass(frozen=True)
class _Thresholds:
    """The thresholds of :func:`split_touching` (see it and the module docstring), with the
    focal lengths ``fx``, ``fy`` (pixels)."""

    fx: float
    fy: float
    min_part_area_m2: float
    baseline_m: float
    crease_m: float
    noise_sigmas: float
    close_m: float
    part_color: float
    rim_overlap: float
    rim_top_m: float
    inside_rise_m: float
    inside_depth_m: float
    inside_top_m: float
    inside_margin_m: float
    hue_sat: float
    hue_sat_share: float
    apart_rise_m: float
    foot_m: float
    footprint_cell_m: float

    @property
    def f(self) -> float:
        """Mean focal length (pixels): the pixel step and the closing radius follow it."""
        return 0.5 * (self.fx + self.fy)

    @property
    def inv_ff(self) -> float:
        """``1 / (fx fy)`` (1 / pixels^2): a pixel at depth z sees (z^2 inv_ff) m^2."""
        return float(seen_area_m2(1.0, self.fx, self.fy))

    def join_options(self) -> dict[str, float]:
        """The keywords of :func:`ecgrasp.segment.touching_join.join_parts` (steps 3-5)."""
        return dict(
            part_color=self.part_color,
            rim_overlap=self.rim_overlap,
            rim_top_m=self.rim_top_m,
            inside_rise_m=self.inside_rise_m,
            inside_depth_m=self.inside_depth_m,
            inside_top_m=self.inside_top_m,
            inside_margin_m=self.inside_margin_m,
            hue_sat=self.hue_sat,
            hue_sat_share=self.hue_sat_share,
            apart_rise_m=self.apart_rise_m,
            foot_m=self.foot_m,
            cell_m=self.footprint_cell_m,
        )


def _split_clusters(
    labels: np.ndarray,
    points_table: np.ndarray,
    depth_m: np.ndarray,
    rgb: np.ndarray,
    rule: _Thresholds,
) -> tuple[np.ndarray, int]:
    """:func:`split_touching` with its thresholds in ``rule``: each cluster large enough for
    two parts is cut (:func:`_split_cluster`), its parts after the first numbered n+1.."""
    labels = np.asarray(labels)
    n = int(labels.max()) if labels.size else 0
    out = labels.astype(np.int32)
    if n == 0:
        return out, 0
    depth_m = np.asarray(depth_m, dtype=np.float32)
    next_label = n + 1
    for k, tight in _candidates(out, n, min_part_area_m2=rule.min_part_area_m2, inv_ff=rule.inv_ff):
        found = _split_cluster(labels, k, tight, depth_m, rgb, points_table, rule)
        if found is None:
            continue
        box, parts, n_parts = found
        sub_out = out[box]
        for j in range(2, n_parts + 1):
            sub_out[parts == j] = next_label
            next_label += 1
    return out, next_label - 1


def _candidates(
    labels: np.ndarray, n: int, *, min_part_area_m2: float, inv_ff: float
) -> list[tuple[int, tuple[slice, slice]]]:
    """The clusters of ``labels`` ((H, W) int32, 1..n) with pixels enough for two parts of
    ``min_part_area_m2`` at 2 m, each with its bounding box (rows, columns slices)."""
    # screened on every 2nd row and column: a cluster of fewer pixels than two parts would
    # need at 2 m cannot split
    coarse = np.ascontiguousarray(labels[::2, ::2])
    count = 4 * np.bincount(coarse.ravel(), minlength=n + 1)
    min_px = 2 * min_part_area_m2 / (4.0 * inv_ff)
    cand = np.flatnonzero(count[1:] >= min_px) + 1
    if not len(cand):
        return []
    boxes = find_objects(coarse, max_label=n)
    h, w = labels.shape
    found = []
    for k in cand:
        cb = boxes[k - 1]
        tight = (
            slice(max(2 * cb[0].start - 1, 0), min(2 * cb[0].stop + 1, h)),
            slice(max(2 * cb[1].start - 1, 0), min(2 * cb[1].stop + 1, w)),
        )
        found.append((k, tight))
    return found


def _split_cluster(
    labels: np.ndarray,
    k: int,
    tight: tuple[slice, slice],
    depth_m: np.ndarray,
    rgb: np.ndarray,
    points_table: np.ndarray,
    rule: _Thresholds,
) -> tuple[tuple[slice, slice], np.ndarray, int] | None:
    """Steps 1-5 for cluster ``k`` (its bounding box ``tight``) on a grid of cells whose pixel
    step spans ``baseline_m`` at its mean depth.

    Returns
    -------
    None when the cluster stays whole (seen area under two parts', one core, or its parts
    joined), else:
    box : (slice, slice)
        The window (rows, columns) of ``labels`` it was cut in.
    parts : ndarray, (rows, columns) int
        Each pixel of the cluster in ``box``: its part 1..k; 0 elsewhere.
    k : int
        Number of parts (2 or more).
    """
    h, w = labels.shape
    zk = depth_m[tight][labels[tight] == k]
    if float(np.dot(zk, zk)) * rule.inv_ff < 2 * rule.min_part_area_m2:
        return None
    z_mean = float(zk.mean())
    step = rule.baseline_m * rule.f / z_mean  # pixels
    sub = max(1, int(step // 4))  # subsampling: the step is 4+ cells
    step_c = max(2, round(step / sub))
    r_c = max(1, round(rule.close_m * rule.f / z_mean / sub))
    pad = (r_c + 2) * sub
    r0, c0 = max(tight[0].start - pad, 0), max(tight[1].start - pad, 0)
    r1, c1 = min(tight[0].stop + pad, h), min(tight[1].stop + pad, w)
    box = (slice(r0, r1), slice(c0, c1))
    mine = labels[box] == k
    cells, n_parts = crease_parts(
        mine,
        np.where(mine, depth_m[box], np.float32(0)),
        sub,
        step_c,
        r_c,
        inv_ff=rule.inv_ff,
        crease_m=rule.crease_m,
        noise_sigmas=rule.noise_sigmas,
        min_part_area_m2=rule.min_part_area_m2,
    )
    if n_parts < 2:
        return None
    cells = _join_parts(
        cells,
        n_parts,
        *cell_colour_points(mine, rgb[box], points_table[box], sub),
        **rule.join_options(),
    )
    n_parts = int(cells.max())
    if n_parts < 2:
        return None
    # back on the pixel grid: each pixel takes its cell's part
    return box, cells_to_pixels(cells, sub, mine), n_parts
