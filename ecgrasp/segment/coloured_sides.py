"""An object of one hue seen on both sides of a nearer one (``coloured.py``): the colours and
depths of the objects around a region, the other side of an object already found, and the
regions that are the two sides of one new object."""

from __future__ import annotations

import numpy as np

from ecgrasp.segment.cluster import UnionFind
from ecgrasp.segment.hue import hue_gap_deg, neighbour_colours, padded_box


class ObjectColours:
    """The objects found so far (``labels``, (H, W) int, 0 = none) as a region's neighbours:
    their colours (``rgb``, (H, W, 3) uint8) and depths (``depth_m``, (H, W) float, metres)
    within ``ring_px`` of it, and the hues of the chromatic objects (chroma at least
    ``grey_chroma``) lying ``join_nearer_m`` or more behind one of them."""

    def __init__(self, labels, rgb, depth_m, *, ring_px, grey_chroma, join_nearer_m):
        self.labels, self.rgb, self.depth_m = labels, rgb, depth_m
        self.ring_px, self.grey_chroma, self.join_nearer_m = ring_px, grey_chroma, join_nearer_m
        self._behind: dict[int, list[np.ndarray]] = {}

    def neighbours(self, mine: np.ndarray, box: tuple[slice, slice]) -> list:
        """:func:`ecgrasp.segment.hue.neighbour_colours` of the pixels ``mine`` of ``box``."""
        return neighbour_colours(
            mine, box, self.labels, self.rgb, self.depth_m, ring_px=self.ring_px
        )

    def hues_behind(self, o: int) -> list[np.ndarray]:
        """Hues (a, b) of the chromatic objects bordering object ``o`` that lie at least
        ``join_nearer_m`` farther from the camera than ``o`` there."""
        behind, all_labels, depth_m = self._behind, self.labels, self.depth_m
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
                pad=self.ring_px + 1,
                shape=all_labels.shape,
            )
            mine = all_labels[box] == o
            o_z = depth_m[box][mine]
            o_z = float(np.median(o_z[o_z > 0])) if (o_z > 0).any() else float("nan")
            behind[o] = [
                q_ab
                for _, q_ab, q_z in self.neighbours(mine, box)
                if np.hypot(*q_ab) >= self.grey_chroma and q_z >= o_z + self.join_nearer_m
            ]
        return behind[o]


def drop_other_sides(
    cand, hue_ab, nearer, region_depth, colours: ObjectColours, *, join_hue_deg, join_nearer_m
) -> None:
    """Clears ``cand[j]`` ((n,) bool by region) for each region ``j`` whose occluder (a
    neighbour in ``nearer[j]``, {object: its median depth}, ``join_nearer_m`` or more nearer
    than ``region_depth[j]``, metres) also borders an object of its hue (``hue_ab[j]``, within
    ``join_hue_deg``) lying behind it: that object's other side."""
    for j in np.flatnonzero(cand):
        occluders = [
            q for q, qz in nearer[int(j)].items() if qz <= region_depth[int(j)] - join_nearer_m
        ]
        if any(
            hue_gap_deg(hue_ab[int(j)], q_ab) < join_hue_deg
            for o in occluders
            for q_ab in colours.hues_behind(o)
        ):
            cand[j] = False


def joined_sides(
    cand, hue_ab, nearer, region_depth, *, join_hue_deg, join_nearer_m
) -> tuple[np.ndarray, int]:
    """The new objects of the regions ``cand`` ((n,) bool), two regions within
    ``join_hue_deg`` of each other's hue that both border one object lying ``join_nearer_m``
    or more nearer than both being one: (n,) int32 object of each region (1..k, 0 = none),
    and k."""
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
    lut = np.zeros(len(cand), dtype=np.int32)
    lut[ids] = group.astype(np.int32) + 1
    return lut, int(group.max()) + 1
