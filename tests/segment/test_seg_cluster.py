"""Grid clustering: separates objects 1 cm apart, keeps one object whole."""

import numpy as np
from synth_scene import KINECT_SD, Thing, camera_pose, render_depth

from ecgrasp.camera import back_project
from ecgrasp.segment.cluster import grid_components, relabel_by_size
from ecgrasp.segment.params import SegmentParams
from ecgrasp.segment.passes.merge_rims import merge_rims
from ecgrasp.segment.passes.split_bridged import split_bridged
from ecgrasp.transforms import apply_transform

P = SegmentParams()  # the defaults users run


def _above_table(things, *, noise=0.0, rng=0):
    T_tc = camera_pose()
    depth = render_depth(things, T_tc, noise_m=noise, rng=rng)
    pts = back_project(depth, KINECT_SD)
    pts_t = apply_transform(T_tc.astype(np.float32), pts)  # T_table_from_camera
    with np.errstate(invalid="ignore"):
        mask = pts_t[..., 2] > 0.005
    return pts_t, mask


def test_two_boxes_one_centimetre_apart_are_two_clusters():
    things = [
        Thing("box", (-0.045, 0.0), (0.08, 0.06, 0.10)),
        Thing("box", (0.045, 0.0), (0.08, 0.06, 0.06)),
    ]
    pts, mask = _above_table(things, noise=0.002)
    labels, _n = grid_components(pts, mask, tolerance_m=0.008)
    kept, sizes = relabel_by_size(labels, min_points=40)
    assert len(sizes) == 2
    # each cluster lies on one side of the gap (x = 0)
    for k in (1, 2):
        x = pts[kept == k][:, 0]
        assert (x < -0.004).all() or (x > 0.004).all()


def test_a_tall_cylinder_seen_obliquely_is_one_cluster():
    things = [Thing("cylinder", (0.1, 0.1), (0.07, 0.07, 0.25))]
    _, clean = _above_table(things)
    pts, mask = _above_table(things, noise=0.002)
    labels, _ = grid_components(pts, mask & clean, tolerance_m=0.008)
    _kept, sizes = relabel_by_size(labels, min_points=40)
    assert len(sizes) == 1
    assert sizes[0] >= 0.97 * clean.sum()


def test_relabel_orders_by_size_and_applies_limits():
    labels = np.zeros((10, 10), np.int32)
    labels[0, :3] = 5  # 3 px
    labels[2:4, :] = 2  # 20 px
    labels[5, :6] = 7  # 6 px
    kept, sizes = relabel_by_size(labels, min_points=4)
    assert sizes.tolist() == [20, 6]
    assert (kept[2:4] == 1).all() and (kept[5, :6] == 2).all() and (kept[0] == 0).all()
    kept, sizes = relabel_by_size(labels, min_points=1, max_points=10)
    assert sizes.tolist() == [6, 3]


def test_empty_mask_gives_no_components():
    labels, n = grid_components(
        np.zeros((4, 5, 3), np.float32), np.zeros((4, 5), bool), tolerance_m=0.01
    )
    assert n == 0 and labels.shape == (4, 5) and not labels.any()


def test_a_depth_jump_splits_neighbouring_pixels():
    pts = np.zeros((3, 4, 3), np.float32)
    pts[..., 0] = np.arange(4) * 0.002
    pts[:, 2:, 2] = 0.05  # the right half is 5 cm farther
    labels, n = grid_components(pts, np.ones((3, 4), bool), tolerance_m=0.01)
    assert n == 2
    assert len(set(labels[:, :2].ravel())) == 1 and len(set(labels[:, 2:].ravel())) == 1


def test_flying_pixels_are_the_readings_between_the_two_sides_of_an_edge():
    from ecgrasp.segment.flying import flying_pixels

    z = np.full((5, 9), 1.0, np.float32)
    z[:, 5:] = 1.10  # a 10 cm depth edge between columns 4 and 5 ...
    z[2, 4] = 1.05  # ... with one mixed reading on it
    z[0, 1] = 1.03  # a noise spike on the flat part: above both neighbours, not between
    z[4, :] = np.linspace(1.0, 1.016, 9)  # a gentle ramp: 2 mm steps, no edge
    fly = flying_pixels(z)
    assert fly[2, 4]
    assert fly.sum() == 1


def _organized(points):
    """(N, 3) points as a (1, N, 3) organized cloud."""
    return np.asarray(points, dtype=np.float32)[None]


def _ring_arc(rng, a0, a1, r=0.05, h=0.06, n=400, cx=0.0):
    a = rng.uniform(a0, a1, n)
    z = rng.uniform(0.0, h, n)
    return np.c_[cx + r * np.cos(a), r * np.sin(a), z]


def test_merge_rims_joins_the_front_and_back_of_a_hollow_object():
    rng = np.random.default_rng(0)
    front = _ring_arc(rng, np.radians(200), np.radians(340))  # outer front wall
    back = _ring_arc(rng, np.radians(20), np.radians(160), r=0.046)  # inside of the back wall
    pts = _organized(np.r_[front, back])
    labels = np.r_[np.full(len(front), 1), np.full(len(back), 2)].astype(np.int32)[None]
    merged, k = merge_rims(labels, pts)
    assert k == 1
    assert set(np.unique(merged)) == {1}


def test_merge_rims_keeps_two_solid_objects_apart():
    rng = np.random.default_rng(1)

    # two cylinders (filled top discs and front walls) 1.5 cm apart, same height
    def cylinder(cx):
        top = np.c_[rng.uniform(-1, 1, (600, 2)) * 0.035, np.full(600, 0.06)]
        top = top[np.hypot(top[:, 0], top[:, 1]) < 0.035]
        top[:, 0] += cx
        return np.r_[top, _ring_arc(rng, np.radians(200), np.radians(340), r=0.035, cx=cx)]

    a, b = cylinder(0.0), cylinder(0.085)
    pts = _organized(np.r_[a, b])
    labels = np.r_[np.full(len(a), 1), np.full(len(b), 2)].astype(np.int32)[None]
    merged, k = merge_rims(labels, pts)
    assert k == 2
    assert len(np.unique(merged[0, : len(a)])) == 1 and merged[0, 0] != merged[0, -1]


def _strip_scene(bridge_cols):
    """Two flat 40 mm tops on a 2 mm pixel grid, joined by ``bridge_cols`` mixed pixels."""
    h, wa = 12, 20
    w = 2 * wa + bridge_cols
    cols = np.arange(w, dtype=np.float32)
    pts = np.zeros((h, w, 3), np.float32)
    pts[..., 0] = cols[None, :] * 0.002
    pts[..., 1] = np.arange(h, dtype=np.float32)[:, None] * 0.002
    pts[..., 2] = 0.04
    flying = np.zeros((h, w), bool)
    flying[:, wa : wa + bridge_cols] = True
    labels = np.ones((h, w), np.int32)
    return labels, pts, flying


def test_split_bridged_cuts_two_objects_joined_by_mixed_pixels():
    labels, pts, flying = _strip_scene(6)  # 12 mm of mixed pixels between the tops
    out, k = split_bridged(
        labels,
        pts,
        flying,
        min_points=40,
        tolerance_m=0.008,
        min_gap_m=P.split_bridged_gap_m,
    )
    assert k == 2
    assert out[0, 0] != out[0, -1] and out[0, 0] > 0 and out[0, -1] > 0
    assert (out[:, :20] == out[0, 0]).all() and (out[:, -20:] == out[0, -1]).all()


def test_split_bridged_keeps_one_object_whose_parts_touch_in_the_table_plane():
    labels, pts, flying = _strip_scene(2)  # 4 mm apart: less than the 8 mm gap
    out, k = split_bridged(
        labels,
        pts,
        flying,
        min_points=40,
        tolerance_m=0.003,
        min_gap_m=0.008,  # (the gap this was written for; the default is 6 mm)
    )
    assert k == 1
    assert (out == 1).all()


def test_sparse_pass_is_not_blocked_by_one_stray_pixel_of_another_object():
    from ecgrasp.segment.passes.find_sparse import sparse_clusters

    rng = np.random.default_rng(4)
    h, w = 30, 30
    pts = np.zeros((h, w, 3), np.float32)
    pts[..., :2] = rng.uniform(0.0, 0.06, (h, w, 2))  # a dark object's scattered returns
    pts[..., 2] = rng.uniform(0.03, 0.06, (h, w))
    leftover = np.ones((h, w), bool)
    taken = np.zeros((h, w), bool)
    leftover[15, 15] = False
    taken[15, 15] = True  # one of its pixels linked to a neighbouring object
    out, k = sparse_clusters(pts, leftover, taken, cell_m=0.01, min_points=40)
    assert k == 1
    assert (out[leftover] == 1).mean() > 0.95
    # a real neighbour (many points in the same cells) still blocks it
    taken[10:20, 10:20] = True
    leftover[10:20, 10:20] = False
    _, k2 = sparse_clusters(pts, leftover, taken, cell_m=0.01, min_points=40)
    assert k2 == 0


def _dark_beside_found(per_cell: int, *, cols: int = 8, seed: int = 5):
    """A dark object's scattered returns, ``per_cell`` in each 1 cm cell of x 0-``cols`` cm,
    y 0-6 cm (4-6 cm high), and an object already found beside its corner, x from
    ``cols`` + 0.5 cm, y 0-1.5 cm: a grid of points whose cells border two of the dark
    object's cells."""
    rng = np.random.default_rng(seed)
    h, w = 60, 60
    pts = np.full((h, w, 3), np.nan, np.float32)
    flat = pts.reshape(-1, 3)
    cx, cy = np.meshgrid(np.arange(cols), np.arange(6))
    cx, cy = np.repeat(cx.ravel(), per_cell), np.repeat(cy.ravel(), per_cell)
    n_dark = len(cx)
    flat[:n_dark, 0] = 0.01 * (cx + rng.uniform(0.1, 0.9, n_dark))
    flat[:n_dark, 1] = 0.01 * (cy + rng.uniform(0.1, 0.9, n_dark))
    flat[:n_dark, 2] = rng.uniform(0.04, 0.06, n_dark)
    found = np.arange(n_dark, n_dark + 400)
    flat[found, 0] = 0.01 * cols + 0.005 + 0.055 * (np.arange(400) % 20) / 19
    flat[found, 1] = 0.015 * (np.arange(400) // 20) / 19
    flat[found, 2] = 0.05
    leftover = np.zeros(h * w, bool)
    leftover[:n_dark] = True
    taken = np.zeros(h * w, bool)
    taken[found] = True
    return pts, leftover.reshape(h, w), taken.reshape(h, w)


def test_sparse_pass_finds_a_dark_object_beside_a_found_one_but_not_a_fragment():
    """A sparse group with a few of its points in the cells next to a found object's is a new
    object when it is large (a dark object a centimetre from another: the Kinect's colour
    camera's finer pixels bring its group to them), and not when it is small (the rest of an
    object the first pass found part of)."""
    from ecgrasp.segment.passes.find_sparse import sparse_clusters

    pts, leftover, taken = _dark_beside_found(8)  # 384 points, 2 of 48 cells touching
    out, k = sparse_clusters(pts, leftover, taken, cell_m=0.01, min_points=40)
    assert k == 1 and (out[leftover] == 1).mean() > 0.95
    # the same rule with no touching allowed (the rule before): the group is barred
    _, k0 = sparse_clusters(pts, leftover, taken, cell_m=0.01, min_points=40, max_busy_share=0)
    assert k0 == 0
    # 72 points (2 in each of 36 cells; under 2 x min_points) touching the found object: not
    # a new object, though it would be one without the size bar
    pts, leftover, taken = _dark_beside_found(2, cols=6)
    kw = {"cell_m": 0.01, "min_points": 40}
    assert sparse_clusters(pts, leftover, taken, **kw)[1] == 0
    assert sparse_clusters(pts, leftover, taken, **kw, touching_points_factor=0)[1] == 1


def _fragment_scene(*, frag_col0=32, frag_top=0.03, depth=1.2):
    """A 20x30-pixel flat top (3 mm grid, 3 cm high) and a 6x5-pixel piece beside it."""
    h, w = 24, 60
    rows, cols = np.mgrid[0:h, 0:w].astype(np.float32)
    pts = np.stack([cols * 0.003, rows * 0.003, np.full((h, w), 0.03, np.float32)], axis=-1)
    labels = np.zeros((h, w), np.int32)
    labels[0:20, 0:30] = 1
    labels[0:6, frag_col0 : frag_col0 + 5] = 2
    pts[..., 2][labels == 2] = frag_top
    return labels, pts, np.zeros((h, w), bool), np.full((h, w), depth, np.float32)


def test_merge_fragments_joins_a_small_piece_of_the_same_height_next_to_a_cluster():
    from ecgrasp.segment.passes.merge_fragments import merge_fragments

    labels, pts, mixed, depth = _fragment_scene()  # footprints 9 mm apart
    out, k = merge_fragments(
        labels,
        pts,
        mixed,
        depth,
        fx=365.0,
        fy=365.0,
        max_area_m2=P.merge_fragments_area_m2,
        min_spacing_m=P.merge_fragments_spacing_m,
    )
    assert k == 1
    assert (out[labels > 0] == 1).all() and (out[labels == 0] == 0).all()


def test_merge_fragments_keeps_pieces_of_another_height_or_farther_away():
    from ecgrasp.segment.passes.merge_fragments import merge_fragments

    for kw in ({"frag_top": 0.04}, {"frag_col0": 35}):  # 1 cm higher; 18 mm away
        labels, pts, mixed, depth = _fragment_scene(**kw)
        out, k = merge_fragments(
            labels,
            pts,
            mixed,
            depth,
            fx=365.0,
            fy=365.0,
            max_area_m2=P.merge_fragments_area_m2,
            min_spacing_m=P.merge_fragments_spacing_m,
        )
        assert k == 2
        np.testing.assert_array_equal(out, labels)


def test_merge_fragments_leaves_fine_depth_images_alone():
    from ecgrasp.segment.passes.merge_fragments import merge_fragments

    # a VGA camera at 0.7 m: 1.1 mm point spacing, below min_spacing_m
    labels, pts, mixed, depth = _fragment_scene(depth=0.7)
    out, k = merge_fragments(
        labels,
        pts,
        mixed,
        depth,
        fx=615.0,
        fy=615.0,
        max_area_m2=P.merge_fragments_area_m2,
        min_spacing_m=P.merge_fragments_spacing_m,
    )
    assert k == 2
    np.testing.assert_array_equal(out, labels)


def test_merge_fragments_near_mode_joins_a_close_piece_wherever_the_points_are():
    from ecgrasp.segment.passes.merge_fragments import merge_fragments

    # a VGA camera at 0.7 m (fine points): with min_spacing_m = 0 every fragment is tested;
    # ``local`` looks only at the larger cluster's points near the fragment in the image
    kw = {"fx": 615.0, "fy": 615.0, "min_spacing_m": 0.0, "max_gap_m": 0.0065}
    for frag_col0, frag_top, merged in ((31, 0.03, True), (32, 0.03, False), (31, 0.04, False)):
        labels, pts, mixed, depth = _fragment_scene(
            frag_col0=frag_col0, frag_top=frag_top, depth=0.7
        )  # footprints 6 mm or 9 mm apart; the same height or 1 cm higher
        out, k = merge_fragments(
            labels,
            pts,
            mixed,
            depth,
            local=True,
            **kw,
            max_area_m2=P.merge_fragments_area_m2,
        )
        assert k == (1 if merged else 2)
        full, k_full = merge_fragments(
            labels,
            pts,
            mixed,
            depth,
            **kw,
            max_area_m2=P.merge_fragments_area_m2,
        )
        assert k_full == k and np.array_equal(out, full)  # where they meet in the image


def test_merge_fragments_ignores_mixed_pixels_in_the_gap():
    from ecgrasp.segment.passes.merge_fragments import merge_fragments

    labels, pts, mixed, depth = _fragment_scene(frag_col0=35)  # 18 mm apart
    labels[0:6, 30:35] = 2  # the fragment reaches the cluster only through mixed pixels
    mixed[0:6, 30:35] = True
    _out, k = merge_fragments(
        labels,
        pts,
        mixed,
        depth,
        fx=365.0,
        fy=365.0,
        max_area_m2=P.merge_fragments_area_m2,
        min_spacing_m=P.merge_fragments_spacing_m,
    )
    assert k == 2
