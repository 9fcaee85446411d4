"""split_touching: touching objects of two colours are cut at their concave crease; one object
(convex edges, or the concave inside of a cup) is not."""

import numpy as np
import pytest
from synth_scene import Thing, camera_pose, render_depth

from ecgrasp.camera import CameraIntrinsics, back_project
from ecgrasp.segment.cluster import grid_components, relabel_by_size
from ecgrasp.segment.params import SegmentParams
from ecgrasp.segment.segmenter import segment_frame
from ecgrasp.segment.touching import crease_pixels, split_touching
from ecgrasp.transforms import apply_transform

P = SegmentParams()  # the defaults users run

# a RealSense-like VGA camera 0.6 m from the objects (as in the uois frames)
VGA = CameraIntrinsics(width=640, height=480, fx=615.0, fy=615.0, cx=319.5, cy=239.5)
RED, BLUE, GREEN, WHITE = (200, 40, 40), (40, 60, 200), (40, 170, 60), (230, 230, 225)


def _cup_depth(T_tc, *, center_xy, r_out, r_in, height, floor, intrinsics=VGA):
    """Depth of an open cylindrical cup (outer wall, rim, inner wall, floor); NaN elsewhere.

    Returns the depth and an (H, W) int image: 1 outside surfaces, 2 inside (wall, floor)."""
    w, h = intrinsics.width, intrinsics.height
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    d_cam = np.stack(
        [(u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy, np.ones_like(u)],
        axis=-1,
    ).reshape(-1, 3)
    d = d_cam @ T_tc[:3, :3].T
    o = T_tc[:3, 3] - np.array([*center_xy, 0.0])
    a = d[:, 0] ** 2 + d[:, 1] ** 2
    b = 2 * (o[0] * d[:, 0] + o[1] * d[:, 1])
    c0 = o[0] ** 2 + o[1] ** 2
    with np.errstate(invalid="ignore", divide="ignore"):
        # through the opening (the disc of radius r_in at the rim height)?
        t_top = (height - o[2]) / d[:, 2]
        p_top = o[:2] + t_top[:, None] * d[:, :2]
        rr_top = (p_top**2).sum(axis=1)
        inside = (t_top > 0) & (rr_top < r_in**2)
        rim = (t_top > 0) & (rr_top >= r_in**2) & (rr_top <= r_out**2)
        # inside: the floor, else the far side of the inner wall
        t_fl = (floor - o[2]) / d[:, 2]
        p_fl = o[:2] + t_fl[:, None] * d[:, :2]
        on_floor = inside & ((p_fl**2).sum(axis=1) <= r_in**2)
        disc_in = b * b - 4 * a * (c0 - r_in**2)
        t_wall = (-b + np.sqrt(disc_in)) / (2 * a)
        t_in = np.where(on_floor, t_fl, t_wall)
        # outside: the rim, else the near side of the outer wall
        disc_out = b * b - 4 * a * (c0 - r_out**2)
        t_side = (-b - np.sqrt(disc_out)) / (2 * a)
        z_side = o[2] + t_side * d[:, 2]
        side = (disc_out >= 0) & (t_side > 0) & (z_side >= 0) & (z_side <= height)
        t_out = np.where(rim, t_top, np.where(side, t_side, np.nan))
    t = np.where(inside, t_in, t_out)
    part = np.where(inside, 2, np.where(np.isfinite(t_out), 1, 0))
    return t.reshape(h, w).astype(np.float32), part.reshape(h, w)


def _scene(things, colours, *, cup=None, noise=0.001, rng=0):
    """Depth, registered RGB, table-frame points, one cluster of everything above the table,
    and the index (1..) of the thing each pixel sees."""
    T_tc = camera_pose(height_m=0.45, back_m=0.45)
    alone = [render_depth([t], T_tc, intrinsics=VGA, table_half_m=None) for t in things]
    depth = render_depth(things, T_tc, intrinsics=VGA)
    which = np.zeros(depth.shape, np.int32)
    for i, da in enumerate(alone):
        with np.errstate(invalid="ignore"):
            which[np.abs(da - depth) < 1e-5] = i + 1
    rgb = np.full((*depth.shape, 3), 120, np.uint8)  # grey table
    for i, col in enumerate(colours):
        rgb[which == i + 1] = col
    if cup is not None:
        cd, part = _cup_depth(T_tc, **cup["geometry"])
        with np.errstate(invalid="ignore"):
            nearer = np.isfinite(cd) & ~(cd >= depth)
        depth = np.where(nearer, cd, depth)
        which[nearer] = len(things) + 1
        rgb[nearer & (part == 1)] = cup["outside"]
        rgb[nearer & (part == 2)] = cup["inside"]
    noisy = depth + np.random.default_rng(rng).normal(0, noise, depth.shape).astype(np.float32)
    pts = apply_transform(T_tc.astype(np.float32), back_project(noisy, VGA))
    with np.errstate(invalid="ignore"):
        above = pts[..., 2] > 0.005
    lab, _ = grid_components(pts, above, tolerance_m=0.008, depth_m=noisy, focal_px=615.0)
    lab, _ = relabel_by_size(lab, min_points=40)
    return noisy, rgb, pts, lab, which


def _split(noisy, rgb, pts, lab):
    return split_touching(
        lab,
        pts,
        np.nan_to_num(noisy),
        rgb,
        fx=VGA.fx,
        fy=VGA.fy,
        min_part_area_m2=P.split_touching_area_m2,
    )


def _purity(out, which, k):
    """Share of cluster k's pixels that see its majority thing, and that thing."""
    b = np.bincount(which[out == k])
    return b.max() / b.sum(), int(b.argmax())


# a low box in front of a tall one, touching: the low box's top meets the tall box's front
# face in a concave crease
TOUCHING = [
    Thing("box", (0.0, 0.06), (0.12, 0.06, 0.16)),
    Thing("box", (0.0, 0.0), (0.10, 0.06, 0.05)),
]


def test_two_touching_boxes_of_two_colours_are_split_at_their_crease():
    noisy, rgb, pts, lab, which = _scene(TOUCHING, [RED, BLUE])
    assert lab.max() == 1  # one Euclidean cluster
    out, n = _split(noisy, rgb, pts, lab)
    assert n == 2
    got = {}
    for k in (1, 2):
        share, thing = _purity(out, which, k)
        assert share > 0.95, share
        got[thing] = k
    assert sorted(got) == [1, 2]


def test_two_touching_boxes_of_one_colour_stay_one_cluster():
    noisy, rgb, pts, lab, _ = _scene(TOUCHING, [RED, RED])
    out, n = _split(noisy, rgb, pts, lab)
    assert n == 1
    assert np.array_equal(out > 0, lab > 0)


def test_one_box_with_two_colours_and_convex_edges_is_not_split():
    # top and sides of different colours: a colour edge on every convex edge, no crease
    noisy, rgb, pts, lab, which = _scene([Thing("box", (0.0, 0.0), (0.14, 0.08, 0.10))], [RED])
    top = pts[..., 2] > 0.098
    rgb[top & (which == 1)] = BLUE
    out, n = _split(noisy, rgb, pts, lab)
    assert n == 1
    assert np.array_equal(out, lab)


@pytest.mark.parametrize("inside", [RED, WHITE])
@pytest.mark.parametrize("r_out, height", [(0.07, 0.08), (0.06, 0.10)])  # bowl, mug
def test_a_bowl_or_mug_is_not_split_at_the_crease_of_its_inside(inside, r_out, height):
    # the floor meets the inner wall in a concave crease that cuts the cluster in two (the
    # front wall; the inside seen through the opening); a white inside is another colour,
    # but the two parts' footprints overlap and their tops are the rim
    geo = dict(center_xy=(0.0, 0.0), r_out=r_out, r_in=r_out - 0.005, height=height, floor=0.01)
    noisy, rgb, pts, lab, _ = _scene(
        [], [], cup={"geometry": geo, "outside": RED, "inside": inside}
    )
    assert lab.max() == 1
    _, n_geometry = split_touching(
        lab,
        pts,
        np.nan_to_num(noisy),
        rgb,
        fx=VGA.fx,
        fy=VGA.fy,
        part_color=0,
        rim_overlap=2,
        min_part_area_m2=P.split_touching_area_m2,
    )
    assert n_geometry == 2  # the crease alone cuts it...
    out, n = _split(noisy, rgb, pts, lab)
    assert n == 1  # ...and the parts join again
    assert np.array_equal(out, lab)


def test_crease_pixels_are_behind_the_chord_of_their_neighbours():
    # a V-shaped valley in depth (z larger in the middle) along x: a crease; a ridge is not
    x = np.abs(np.arange(41, dtype=np.float32) - 20)
    valley = np.tile(0.60 + 0.001 * (20 - x), (9, 1)).astype(np.float32)
    ridge = np.tile(0.60 - 0.001 * (20 - x), (9, 1)).astype(np.float32)
    cv = crease_pixels(valley, 8, crease_m=0.003)
    assert cv[4, 20] and not cv[4, 5] and not cv[4, 35]
    assert not crease_pixels(ridge, 8, crease_m=0.003).any()
    # a plane (inverse depth affine in the pixel) has no crease at all
    u = np.arange(41, dtype=np.float32)
    plane = np.tile(1.0 / (1.6 + 0.01 * u), (41, 1)).astype(np.float32)
    assert not crease_pixels(plane, 8, crease_m=0.0005).any()


def test_nothing_to_split_returns_the_labels_unchanged():
    lab = np.zeros((20, 30), np.int32)
    depth = np.full((20, 30), 0.6, np.float32)
    pts = np.zeros((20, 30, 3), np.float32)
    rgb = np.zeros((20, 30, 3), np.uint8)
    out, n = split_touching(
        lab,
        pts,
        depth,
        rgb,
        fx=600.0,
        fy=600.0,
        min_part_area_m2=P.split_touching_area_m2,
    )
    assert n == 0 and not out.any()
    lab[5:10, 5:10] = 1  # too small to hold two parts
    out, n = split_touching(
        lab,
        pts,
        depth,
        rgb,
        fx=600.0,
        fy=600.0,
        min_part_area_m2=P.split_touching_area_m2,
    )
    assert n == 1 and np.array_equal(out, lab)


def test_segment_frame_splits_only_with_a_colour_image_and_the_option_on():
    from ecgrasp.segment.params import SegmentParams

    noisy, rgb, _, _, _ = _scene(TOUCHING, [RED, BLUE])
    depth = noisy.copy()
    big = lambda res: int((res.point_counts >= 1500).sum())  # noqa: E731
    res = segment_frame(depth, VGA, rng=0)
    assert big(res) == 1 and "touching" not in res.timings_ms
    res = segment_frame(depth, VGA, rng=0, rgb=rgb)
    assert big(res) == 2 and res.timings_ms["touching"] >= 0
    off = SegmentParams(split_touching_area_m2=0, split_stacked_face_m2=0)
    assert big(segment_frame(depth, VGA, rng=0, rgb=rgb, params=off)) == 1


def test_segment_frame_refuses_a_colour_image_of_another_size():
    depth = np.full((48, 64), 0.6, np.float32)
    rgb = np.zeros((24, 32, 3), np.uint8)
    with pytest.raises(ValueError, match="colour image is 32x24 but the depth image 64x48"):
        segment_frame(depth, CameraIntrinsics(64, 48, 60.0, 60.0, 32.0, 24.0), rgb=rgb)


TEAL, DARK_TEAL = (40, 150, 150), (50, 110, 105)


def test_a_can_standing_in_a_bowl_of_a_like_colour_is_split_from_it():
    # the can rises 2 cm above the rim, its top in the middle of the bowl's footprint: it
    # stands inside the bowl, not its inside; the bowl's two halves either side of it, and
    # its front wall below it, stay the bowl
    geo = dict(center_xy=(0.0, 0.0), r_out=0.09, r_in=0.085, height=0.08, floor=0.01)
    can = Thing("cylinder", (0.0, 0.0), (0.066, 0.066, 0.10))
    noisy, rgb, pts, lab, which = _scene(
        [can], [DARK_TEAL], cup={"geometry": geo, "outside": TEAL, "inside": TEAL}
    )
    assert lab.max() == 1
    _, n_merged = split_touching(
        lab,
        pts,
        np.nan_to_num(noisy),
        rgb,
        fx=VGA.fx,
        fy=VGA.fy,
        inside_rise_m=0,
        min_part_area_m2=P.split_touching_area_m2,
    )
    assert n_merged == 1  # one colour to the colour test
    out, n = _split(noisy, rgb, pts, lab)
    assert n == 2
    for k in (1, 2):
        share, _ = _purity(out, which, k)
        assert share > 0.95, share
    assert {_purity(out, which, k)[1] for k in (1, 2)} == {1, 2}


@pytest.mark.parametrize("top_b, joined", [(0.16, False), (0.055, True)])
def test_two_parts_both_standing_on_the_table_join_only_when_of_like_height(top_b, joined):
    # two adjacent parts of one colour whose lowest points are on the table: 5 cm and 16 cm
    # tops are a box and the low object lying at its foot; 5 and 5.5 cm one object
    from ecgrasp.segment.touching import _join_parts

    parts = np.zeros((20, 40), np.int32)
    parts[:, :20], parts[:, 20:] = 1, 2
    lab = np.full((20, 40, 3), 128, np.uint8)
    lab[..., 1:] = (170, 160)  # one orange
    rows, cols = np.mgrid[0:20, 0:40]
    x, y = cols * 0.005, rows * 0.005
    top = np.where(parts == 1, 0.05, top_b)
    z = top * (1 - rows / 19)  # each part from the table (last row) up to its top
    pts = np.stack([x, y, z], axis=-1).astype(np.float32)
    out = _join_parts(
        parts, 2, lab, pts, part_color=15.0, rim_overlap=0.25, rim_top_m=0.01, apart_rise_m=0.05
    )
    assert bool(out.max() == 1) == joined
    plain = _join_parts(parts, 2, lab, pts, part_color=15.0, rim_overlap=0.25, rim_top_m=0.01)
    assert plain.max() == 1  # without the rule the colour joins them
