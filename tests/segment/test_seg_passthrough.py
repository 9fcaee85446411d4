import numpy as np

from ecgrasp.segment.passthrough import table_hull


def _grid(h=120, w=160, cell_m=0.01):
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    return np.stack([xs * cell_m, -ys * cell_m, np.zeros_like(xs)], axis=-1)


def test_a_coplanar_patch_apart_from_the_table_does_not_widen_its_hull():
    pts = _grid()
    mask = np.zeros(pts.shape[:2], bool)
    mask[60:120, 20:140] = True  # the table: 1.2 m x 0.6 m
    mask[5:20, 0:40] = True  # another table top at the same height, in the back
    hull = table_hull(pts, mask)
    assert hull[:, 1].max() < -0.55  # rows above 60 (y > -0.6 m) are not in it
    assert hull[:, 0].min() > 0.15
    # with every piece kept the far patch widens it
    wide = table_hull(pts, mask, min_share=0)
    assert wide[:, 1].max() > -0.1


def test_a_table_cut_in_two_large_pieces_keeps_both():
    pts = _grid()
    mask = np.zeros(pts.shape[:2], bool)
    mask[60:120, 20:75] = True
    mask[60:120, 85:140] = True  # a tall box in front cuts the table's image in two
    hull = table_hull(pts, mask)
    assert hull[:, 0].min() < 0.22 and hull[:, 0].max() > 1.35
