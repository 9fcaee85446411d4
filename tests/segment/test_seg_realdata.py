"""Segmentation of the real frames under ../shared/realdata (still frames, not logs).

Expected values were checked by eye on overlays of the label images (see docs/perception.md):
the table plane's distance from the camera, and for frames whose objects stand apart, one
anchor pixel per object (each must fall in its own cluster) and the number of clusters of at
least 1500 pixels (a split object would add one, a merge remove one).
"""

from dataclasses import replace

import numpy as np
import pytest
import shared_data

from ecgrasp.camera import CameraIntrinsics
from ecgrasp.segment.params import SegmentParams
from ecgrasp.segment.segmenter import segment_frame

REAL = shared_data.REALDATA
pytestmark = pytest.mark.realdata

BIG = 1500  # pixels: every object in these VGA frames is bigger; noise blobs are smaller


def uois(i, *, rgb=False):
    d, K, colour = shared_data.uois_frame(i)
    return (d, K, colour) if rgb else (d, K)


def pcl(i, *, rgb=False):
    d, K, colour = shared_data.pcl_grabber_frame(shared_data.pcl_grabber_paths()[i])
    return (d, K, colour) if rgb else (d, K)


# frame -> camera's distance from the table plane (m), checked on the overlays
UOIS_TABLE_D = [0.697, 0.697, 0.577, 0.578, 0.384, 0.457, 0.650, 0.331, 0.447]
PCL_TABLE_D = [0.715, 0.712, 0.711]

# frames whose objects all stand apart: (u, v) of each object, and the count of big clusters
UOIS_ANCHORS = {
    0: [  # cheez-it, teal bowl, drill, white bowl, mustard, soup can, white mug, spam,
        # dark mug, small can
        (496, 239),
        (232, 371),
        (357, 154),
        (425, 361),
        (286, 109),
        (539, 364),
        (306, 248),
        (79, 311),
        (205, 190),
        (173, 262),
    ],
    1: [  # cheez-it, teal bowl, white bowl, drill, mustard, blue mug, white mug, spam,
        # tomato can, small can
        (476, 317),
        (182, 350),
        (307, 413),
        (390, 173),
        (282, 177),
        (330, 272),
        (222, 224),
        (80, 320),
        (170, 183),
        (152, 240),
    ],
    5: [(446, 198), (243, 128), (127, 91)],  # long box, red box, bag
}


def with_and_without(frame, params):
    """A real frame, ``("uois" | "pcl", i)``, segmented with its colour image twice: with the
    default options and with ``params``."""
    name, i = frame
    d, K, rgb = (uois if name == "uois" else pcl)(i, rgb=True)
    return segment_frame(d, K, rng=0, rgb=rgb), segment_frame(d, K, rng=0, rgb=rgb, params=params)


def _label_at(labels, u, v):
    win = labels[v - 2 : v + 3, u - 2 : u + 3].ravel()
    win = win[win > 0]
    return int(np.bincount(win).argmax()) if len(win) else 0


@pytest.mark.parametrize("i", range(9))
def test_uois_table_found(i):
    depth, K = uois(i)
    res = segment_frame(depth, K, rng=0)
    assert res.status == "ok"
    assert res.plane_camera[3] == pytest.approx(UOIS_TABLE_D[i], abs=0.01)
    if i in UOIS_ANCHORS:
        anchors = UOIS_ANCHORS[i]
        got = [_label_at(res.labels, u, v) for u, v in anchors]
        assert all(g > 0 for g in got), got
        assert len(set(got)) == len(anchors), got  # no two objects merged
        assert int((res.point_counts >= BIG).sum()) == len(anchors)  # nothing split


# With the colour image: touching objects split at their concave crease (touching.py), objects
# standing on or in another split off (stacked.py, touching.py), markers lying flat found
# (flat.py). Per frame: (u, v) of every object standing on the table that comes out as exactly
# one cluster of its own, with, where a split made it so, its image box (x0, y0, x1, y1)
# checked by eye, which holds 95 % of the cluster's pixels; and the count of big clusters
# where every object on the table is right. UOIS_OBJECTS: how many objects stand on each
# frame's table (counted on the images); with the colour image every frame has exactly that
# many clusters, but for these (UOIS_EXTRA; checked on the overlays, docs/perception.md):
#   3: a hand behind the far edge (top left), an 11th big cluster
#   8: two small phantoms: mixed pixels along the purple cup's left side (136 points), and a
#      sliver above the red box's far top edge (42) that the smear rule no longer sees reach
#      the table (the table's far part reads 3-4 mm above its plane there, fitted on the
#      table's patch, the same for every seed; before, the plane changed with the seed and
#      frame 8 had 10-13 clusters)
UOIS_OBJECTS = [10, 10, 9, 10, 4, 3, 12, 5, 10]
UOIS_EXTRA = {3: 1, 8: 2}
UOIS_COLOUR = {
    0: (UOIS_ANCHORS[0], 10),
    1: (UOIS_ANCHORS[1], 10),
    2: (
        [
            (190, 130),  # mustard
            (480, 130),  # dark mug
            (470, 245),  # white bowl
            (310, 200, (290, 172, 334, 244)),  # can standing in the teal bowl
            (265, 215, (248, 160, 378, 266)),  # teal bowl, both sides of the can
            (260, 60, (192, 0, 335, 145)),  # cheez-it, the drill lying at its foot
            (385, 120, (322, 98, 440, 204)),  # drill with its battery
            (145, 170, (98, 128, 192, 242)),  # soup can standing on the spam
            (150, 265, (104, 216, 204, 302)),  # spam
        ],
        9,  # every object of frame 2, nothing split
    ),
    3: (
        [
            (310, 200, (290, 172, 334, 244)),  # can standing in the teal bowl
            (265, 215, (248, 160, 378, 266)),  # teal bowl, both sides of the can
            (260, 60, (204, 3, 325, 137)),  # cheez-it, the drill leaning on it
            (385, 120, (322, 98, 440, 204)),  # drill with its battery
            (145, 170, (98, 128, 192, 242)),  # soup can standing on the spam
            (150, 265, (104, 216, 204, 302)),  # spam
            (190, 130, (154, 77, 230, 201)),  # mustard
            (490, 120, (439, 78, 520, 168)),  # dark mug, touching the drill
            (545, 110, (506, 25, 626, 210)),  # bottle, touching the mug
            (465, 255, (400, 215, 526, 311)),  # white bowl
        ],
        None,
    ),
    4: ([(240, 150), (425, 175), (245, 300), (470, 280)], 4),  # wipes, cashews, block, cup
    5: (UOIS_ANCHORS[5], 3),
    6: (
        [
            (150, 120, (99, 63, 196, 187)),  # wipes
            (85, 215, (33, 184, 126, 265)),  # coffee bag
            (362, 300, (328, 259, 402, 345)),  # mug with a marker in it
            (530, 380, (487, 348, 569, 429)),  # front pink cup
            (368, 175, (310, 127, 395, 206)),  # back pink cup, touching the yellow block
            (420, 200, (392, 151, 467, 234)),  # yellow block, touching the big box
            (275, 240, (216, 144, 341, 279)),  # red box, the R2-D2 tin and the eraser on it
            (258, 110, (210, 65, 300, 185)),  # R2-D2 tin, standing on the red box
            # eraser box, lying on the red box (it takes a strip of the red box's lid beside and
            # below it: 5 % of its pixels, 2.5 % before the plane was fitted on the table's patch)
            (280, 195, (228, 170, 325, 222), 0.94),
            (160, 215, (125, 182, 200, 248)),  # black-capped marker lying flat
            (590, 290, (556, 246, 624, 332)),  # green marker lying at the big box's foot
        ],
        10,  # all 12 objects right: 10 big clusters and the two markers (under BIG)
    ),
    7: (
        [
            (95, 265),  # block
            (225, 135),  # mug
            (355, 90),  # cup
            (468, 185),  # marker, standing
            (395, 150, (352, 134, 446, 172)),  # marker lying flat
        ],
        # all 5 objects right: 3 big clusters and the two markers (under BIG: the standing one
        # holds 1489 points, 1500 or more before its fattened outline was freed)
        3,
    ),
    8: (
        [
            (255, 290, (202, 184, 308, 394)),  # wipes
            (145, 270, (115, 236, 181, 306)),  # pink cup
            (355, 130, (327, 64, 386, 203)),  # bottle
            (325, 250, (308, 207, 366, 287)),  # green mug
            (385, 225, (344, 188, 419, 265)),  # orange mug
            (435, 165, (406, 133, 475, 224)),  # R2-D2 tin
            (505, 175, (474, 153, 532, 205)),  # red box
            (472, 215, (457, 185, 479, 245)),  # white marker, standing
            (395, 300, (378, 264, 407, 339)),  # blue marker, standing
            (387, 178, (316, 168, 396, 190)),  # yellow brick behind the bottle, both sides
        ],
        None,
    ),
}


@pytest.mark.parametrize("i", range(9))
def test_uois_touching_objects_split_with_the_colour_image(i):
    depth, K, rgb = uois(i, rgb=True)
    res = segment_frame(depth, K, rng=0, rgb=rgb)
    assert res.status == "ok"
    assert res.plane_camera[3] == pytest.approx(UOIS_TABLE_D[i], abs=0.01)
    anchors, n_big = UOIS_COLOUR[i]
    got = [_label_at(res.labels, a[0], a[1]) for a in anchors]
    assert all(g > 0 for g in got), got
    assert len(set(got)) == len(anchors), got  # no two of them merged
    for a, k in zip(anchors, got, strict=True):
        if len(a) >= 3:
            x0, y0, x1, y1 = a[2]
            ys, xs = np.nonzero(res.labels == k)
            inside = (xs >= x0 - 8) & (xs <= x1 + 8) & (ys >= y0 - 8) & (ys <= y1 + 8)
            assert inside.mean() >= (a[3] if len(a) == 4 else 0.95), (a, inside.mean())
    if n_big is not None:
        assert int((res.point_counts >= BIG).sum()) == n_big  # nothing split
    assert len(res.ids) == UOIS_OBJECTS[i] + UOIS_EXTRA.get(i, 0)


@pytest.mark.parametrize("colour", [False, True])
@pytest.mark.parametrize("i", range(3))
def test_pcl_grabber_laptop_and_box_are_one_object_each(i, colour):
    if colour:
        depth, K, rgb = pcl(i, rgb=True)
        res = segment_frame(depth, K, rng=0, rgb=rgb)
    else:
        depth, K = pcl(i)
        res = segment_frame(depth, K, rng=0)
    assert res.status == "ok"
    assert res.plane_camera[3] == pytest.approx(PCL_TABLE_D[i], abs=0.01)
    laptop = _label_at(res.labels, 250, 225)
    box = _label_at(res.labels, 430, 248)
    assert laptop > 0 and box > 0 and laptop != box
    # on the carpet's near part (rows below 150; the floor beyond the carpet's edge and the
    # things standing there lie above) there are exactly these two big clusters
    front = [
        k
        for k, n in zip(res.ids, res.point_counts, strict=True)
        if n >= BIG and np.nonzero(res.labels == k)[0].mean() > 150
    ]
    assert sorted(front) == sorted([laptop, box])


# The target for these frames, not met (docs/perception.md, Known limitations): the
# laptop and the box stand on a carpet laid on the floor, and the floor beyond its edge is the
# board's plane (4 mm lower, no depth jump), so a cardboard box and a chair's base on the floor
# stand on the board; a blue panel and the chrome foot of its leg stand on the carpet itself.
@pytest.mark.xfail(
    strict=True,
    reason="pcl-grabber: the floor and the carpet the objects stand on are one plane, and a "
    "chair's panel and leg stand on the carpet (docs/perception.md, Known limitations)",
)
@pytest.mark.parametrize("i", range(3))
def test_pcl_grabber_the_laptop_and_the_box_are_the_only_objects(i):
    depth, K, rgb = pcl(i, rgb=True)
    res = segment_frame(depth, K, rng=0, rgb=rgb)
    laptop = _label_at(res.labels, 250, 225)
    box = _label_at(res.labels, 430, 248)
    assert laptop > 0 and box > 0 and laptop != box
    assert sorted(res.ids.tolist()) == sorted([laptop, box])
    # and each stands on the board: its lowest points over it
    for k in (laptop, box):
        pts = res.points_of(k)
        foot = pts[pts[:, 2] <= np.percentile(pts[:, 2], 2) + 0.01]
        assert np.median(res.board.distance_outside(foot[:, :2].astype(np.float64))) == 0.0


# blue_mug, white_bowl, white_mug: the rim has no depth readings; the inside and the outer
# front wall are two clusters that merge_rims joins (their highest points lie on one circle)
GRASPNET = [
    "cheezit",
    "cylinder",
    "green_bowl",
    "mustard",
    "pepper",
    "red_mug",
    "sugar",
    "blue_mug",
    "white_bowl",
    "white_mug",
]


@pytest.mark.parametrize("name", GRASPNET)
def test_graspnet_object_cluster_matches_its_true_mask(name):
    d = np.load(shared_data.GRASPNET_DIR / f"{name}.npy", allow_pickle=True, encoding="latin1")
    d = d.item()
    Km = d["intrinsics_matrix"]
    K = CameraIntrinsics(640, 480, Km[0, 0], Km[1, 1], Km[0, 2], Km[1, 2])
    pc = d["smoothed_object_pc"]
    u = np.round(pc[:, 0] / pc[:, 2] * Km[0, 0] + Km[0, 2]).astype(int)
    v = np.round(pc[:, 1] / pc[:, 2] * Km[1, 1] + Km[1, 2]).astype(int)
    ok = (u >= 0) & (u < 640) & (v >= 0) & (v < 480)
    truth = np.zeros((480, 640), bool)
    truth[v[ok], u[ok]] = True
    res = segment_frame(d["depth"], K, rng=0)
    assert res.status == "ok"
    res_rgb = segment_frame(d["depth"], K, rng=0, rgb=d["image"])
    ious_rgb = [
        ((res_rgb.labels == k) & truth).sum() / ((res_rgb.labels == k) | truth).sum()
        for k in res_rgb.ids
    ]
    assert max(ious_rgb) >= 0.85  # with the colour image (touching split) too
    ious = [((res.labels == k) & truth).sum() / ((res.labels == k) | truth).sum() for k in res.ids]
    assert max(ious) >= 0.85


def test_uois_objects_on_the_tables_in_the_back_are_not_on_the_table():
    # frame 8: the office's other tables (rows 0-60) are coplanar with the table; they are
    # not part of its extent, so the clutter on them is no object
    depth, K, rgb = uois(8, rgb=True)
    res = segment_frame(depth, K, rng=0, rgb=rgb)
    rows = [np.nonzero(res.labels == k)[0] for k in res.ids]
    assert min(r.max() for r in rows) >= 100


@pytest.mark.parametrize("i", [2, 3])
def test_uois_the_can_in_the_bowl_is_apart_from_the_bowl_and_the_bowl_one_object(i):
    depth, K, rgb = uois(i, rgb=True)
    res = segment_frame(depth, K, rng=0, rgb=rgb)
    can = _label_at(res.labels, 310, 200)
    left, right, front = (
        _label_at(res.labels, u, v) for u, v in [(265, 215), (360, 215), (312, 255)]
    )
    assert can > 0 and left > 0
    assert left == right == front != can


@pytest.mark.parametrize("i", [2, 3])
def test_uois_the_drill_and_its_battery_are_one_object(i):
    # the orange shell with its black grip and the orange battery meet in a crease, and the
    # mean colours differ (the grip's grey); the saturated colours are one
    depth, K, rgb = uois(i, rgb=True)
    res = segment_frame(depth, K, rng=0, rgb=rgb)
    body, battery = _label_at(res.labels, 385, 120), _label_at(res.labels, 400, 180)
    assert body > 0 and body == battery


@pytest.mark.parametrize("colour", [False, True])
def test_uois_the_red_boxs_far_rim_is_part_of_the_box(colour):
    # frame 5: a row of mixed pixels cuts the red box's far rim (rows 76-77, 114 points, its
    # footprint 5 mm from the box's, at the box's height) off the rest of it; it is merged
    # back (merge_fragments near mode, after the size filter): three objects, nothing else
    depth, K, rgb = uois(5, rgb=True)
    res = segment_frame(depth, K, rng=0, rgb=rgb if colour else None)
    box = _label_at(res.labels, 243, 128)
    rim = res.labels[76:78, 216:273]
    assert box > 0 and (rim[rim > 0] == box).all() and (rim > 0).sum() >= 50
    assert len(res.ids) == 3
    off = segment_frame(
        depth,
        K,
        rng=0,
        rgb=rgb if colour else None,
        params=SegmentParams(merge_fragments_near_gap_m=0),
    )
    rim_off = off.labels[76:78, 216:273]
    assert len(off.ids) == 4 and not (rim_off == _label_at(off.labels, 243, 128)).any()


def _ious_with(res, back: np.ndarray) -> list[float]:
    """For each object of ``res``: the IoU of its pixels with the object of the label image
    ``back`` (turned back into ``res``'s pixels) that holds most of them (0 if none)."""
    ious = []
    for k in res.ids:
        mine = res.labels == k
        ks, n = np.unique(back[mine], return_counts=True)
        j = ks[np.argmax(n)]
        other = back == j
        ious.append(float((mine & other).sum() / (mine | other).sum()) if j > 0 else 0.0)
    return ious


@pytest.mark.parametrize("i", range(9))
def test_uois_mirrored_frames_give_the_mirrored_objects(i):
    """The method has no left or right: the frame mirrored left-right (the principal point
    with it) gives as many objects, each the mirror image of one (IoU >= 0.9). It also reads
    the frame's pixels in another order, so the RANSAC subsample and every stride differ."""
    depth, K, rgb = uois(i, rgb=True)
    res = segment_frame(depth, K, rng=0, rgb=rgb)
    K_m = replace(K, cx=K.width - 1 - K.cx)
    mir = segment_frame(depth[:, ::-1].copy(), K_m, rng=0, rgb=rgb[:, ::-1].copy())
    assert len(mir.ids) == len(res.ids)
    ious = _ious_with(res, mir.labels[:, ::-1])
    # (0.91-1.0 over the 9 frames: pixels at the boundaries differ; a split or a merge also
    # changes the count above)
    assert min(ious) >= 0.9, ious


def _turned(depth, K, rgb, k):
    """The frame turned by k x 90 degrees counter-clockwise (``np.rot90``), its intrinsics
    with it: a wrist camera rolled about its optical axis."""
    W, H = K.width, K.height
    if k == 1:  # pixel (u, v) -> (v, W - 1 - u)
        K_t = CameraIntrinsics(width=H, height=W, fx=K.fy, fy=K.fx, cx=K.cy, cy=W - 1 - K.cx)
    elif k == 2:  # (u, v) -> (W - 1 - u, H - 1 - v)
        K_t = replace(K, cx=W - 1 - K.cx, cy=H - 1 - K.cy)
    else:  # (u, v) -> (H - 1 - v, u)
        K_t = CameraIntrinsics(width=H, height=W, fx=K.fy, fy=K.fx, cx=H - 1 - K.cy, cy=K.cx)
    return np.rot90(depth, k).copy(), K_t, np.rot90(rgb, k).copy()


# Frame 8 is left out: the plane fit's subsample (every k-th valid pixel) and the noise
# estimates' strides take other pixels in a turned image; its table plane moves by 0.1 mm, and
# its two smallest clusters (136 and 42 readings of mixed pixels, the phantoms the issue-16 note
# lists) and a 138-reading sliver come and go with that
@pytest.mark.parametrize("k", [1, 2, 3])
@pytest.mark.parametrize("i", range(8))
def test_uois_turned_frames_give_the_turned_objects(i, k):
    """The method has no up or down either: the frame turned by 90, 180 or 270 degrees gives
    as many objects, each the turned image of one (IoU >= 0.9). The flat-object search works
    on 2x2 blocks, which stay blocks when the image turns (it used to sample every other
    pixel: turned by 180 degrees, frames 2 and 3 each gained an object)."""
    depth, K, rgb = uois(i, rgb=True)
    res = segment_frame(depth, K, rng=0, rgb=rgb)
    depth_t, K_t, rgb_t = _turned(depth, K, rgb, k)
    turned = segment_frame(depth_t, K_t, rng=0, rgb=rgb_t)
    assert len(turned.ids) == len(res.ids)
    # (0.93-1.0 over the 8 frames and 3 turns)
    assert min(_ious_with(res, np.rot90(turned.labels, -k))) >= 0.9
