"""Smears of mixed pixels behind an object's edge: seen edge-on, reaching the table, of the
colour of the table behind or of the object whose edge they are, they are dropped; a small
object's sliver past an occluder, which may be seen edge-on and reach the table too, shows its
own colour and stays. On the real frames the smears at the edges of frames 1, 6 and 8 go and
every object of the tests stays."""

import numpy as np
import pytest
from test_seg_realdata import uois, with_and_without

from ecgrasp.segment.params import SegmentParams
from ecgrasp.segment.segmenter import segment_frame
from ecgrasp.segment.smear import grazing_pixels, is_smear

H, W = 80, 100
F = 600.0
TABLE_RGB = (150, 120, 90)
RED = (200, 40, 40)
KEEP = SegmentParams(drop_smears=False)


def _cloud(z):
    """Camera-frame organized cloud of the depth image ``z`` (principal point at the centre)."""
    v, u = np.mgrid[0:H, 0:W]
    return np.stack([(u - W / 2) / F * z, (v - H / 2) / F * z, z], axis=-1)


def _scene(*, smear_rgb=TABLE_RGB, along_rays=True, low_m=0.005):
    """A wall of background at 1 m, a red object at 0.8 m (rows 40-79, columns 30-69) and, in
    rows 30-39 above it, a strip of readings that run from the object's depth back to the wall
    (``along_rays``) or a flat patch at 0.9 m. Returns labels (object 1, strip 2), the cloud,
    the heights (the strip from ``low_m`` up to 5 cm) and the colour image."""
    z = np.ones((H, W))
    z[40:, 30:70] = 0.8
    strip = np.zeros((H, W), bool)
    strip[30:40, 30:70] = True
    if along_rays:
        z[30:40, 30:70] = np.linspace(1.0, 0.8, 10)[:, None]
    else:
        z[30:40, 30:70] = 0.9
    labels = np.zeros((H, W), np.int32)
    labels[40:, 30:70] = 1
    labels[strip] = 2
    heights = np.zeros((H, W))
    heights[40:, 30:70] = 0.1
    heights[30:40, 30:70] = np.linspace(low_m, 0.05, 10)[:, None]
    rgb = np.empty((H, W, 3), np.uint8)
    rgb[:] = TABLE_RGB
    rgb[labels == 1] = RED
    rgb[strip] = smear_rgb
    return labels, _cloud(z), heights, rgb


def test_a_surface_facing_the_camera_does_not_graze_one_along_the_rays_does():
    rows, cols = np.nonzero(np.ones((H, W), bool))
    assert not grazing_pixels(_cloud(np.ones((H, W))), rows, cols).any()
    _, cloud, _, _ = _scene()
    inside = (rows > 30) & (rows < 39) & (cols > 30) & (cols < 69)
    g = grazing_pixels(cloud, rows, cols)
    face = (rows >= 42) & (cols >= 32) & (cols <= 67)  # the object's face, off its edges
    assert g[inside].all() and not g[face].any()
    # the image border and pixels next to one without a reading do not graze
    assert not g[(rows == 0) | (cols == 0)].any()
    cloud[35, 50] = np.nan
    g = grazing_pixels(cloud, np.array([35, 35, 36]), np.array([49, 51, 50]))
    assert not g.any()


def test_a_strip_along_the_rays_of_the_table_colour_or_the_edges_hue_is_a_smear():
    labels, cloud, heights, rgb = _scene()
    assert is_smear(labels, 2, cloud, heights, rgb)
    labels, cloud, heights, rgb = _scene(smear_rgb=(120, 30, 30))  # the red object's, shaded
    assert is_smear(labels, 2, cloud, heights, rgb)


def test_a_strip_of_its_own_colour_facing_the_camera_or_high_is_not():
    labels, cloud, heights, rgb = _scene(smear_rgb=(40, 170, 60))  # green: its own
    assert not is_smear(labels, 2, cloud, heights, rgb)
    labels, cloud, heights, rgb = _scene(along_rays=False)  # a surface facing the camera
    assert not is_smear(labels, 2, cloud, heights, rgb)
    # grey with a trace of the red object's hue (27 vs 34 degrees, chroma 2): no hue to share
    labels, cloud, heights, rgb = _scene(smear_rgb=(132, 127, 126))
    assert not is_smear(labels, 2, cloud, heights, rgb)
    labels, cloud, heights, rgb = _scene(low_m=0.03)  # does not reach the table
    assert not is_smear(labels, 2, cloud, heights, rgb)
    assert not is_smear(labels, 7, cloud, heights, rgb)  # no such cluster


# (frame, the smear's image box x0, y0, x1, y1): checked on the overlays
SMEARS = [
    (0, (243, 48, 261, 65)),  # by the mustard's cap, toward the table's far edge
    (1, (356, 251, 388, 291)),  # between the white mug's handle and the red box
    (6, (493, 337, 559, 347)),  # along the front pink cup's far rim
    (8, (419, 229, 432, 261)),  # beside the orange mug's right side
    # above the red box's far top edge: kept since the plane is fitted on the table's patch
    # (the table's far part reads 3-4 mm above it there, so the sliver's lowest points no
    # longer reach the table): test_seg_realdata's UOIS_EXTRA
    pytest.param(8, (473, 144, 495, 149), marks=pytest.mark.xfail(strict=True)),
]


@pytest.mark.realdata
@pytest.mark.parametrize("frame, box", SMEARS)
def test_the_smears_in_the_uois_frames_are_dropped(frame, box):
    d, K, rgb = uois(frame, rgb=True)
    a = segment_frame(d, K, rng=0, rgb=rgb)
    b = segment_frame(d, K, rng=0, rgb=rgb, params=KEEP)
    x0, y0, x1, y1 = box
    kept = np.unique(b.labels[y0 : y1 + 1, x0 : x1 + 1])
    # kept without the rule: a cluster of its own, all of it inside the box
    small = [k for k in kept if k > 0 and b.point_counts[b.ids == k][0] < 600]
    assert len(small) == 1
    ys, xs = np.nonzero(b.labels == small[0])
    assert xs.min() >= x0 and xs.max() <= x1 and ys.min() >= y0 and ys.max() <= y1
    assert not (a.labels[b.labels == small[0]] > 0).any()  # dropped with it


@pytest.mark.realdata
@pytest.mark.parametrize(
    "frame", [("uois", i) for i in (2, 3, 4, 5, 7)] + [("pcl", i) for i in range(3)]
)
def test_the_other_real_frames_keep_every_cluster(frame):
    a, b = with_and_without(frame, KEEP)
    assert np.array_equal(a.labels, b.labels)


def test_a_spheres_sliver_past_a_cylinder_is_kept_by_its_own_colour():
    """Simulated scene 192: 50 readings of a green apple show left of a yellow cylinder in
    front of it, a third of them edge-on (the sphere's limb), reaching the table."""
    from ecgrasp.simulate import random_layout, render_frame

    scene = random_layout(8, rng=192, gap_range_m=(0.01, 0.03))
    f = render_frame(scene, rng=192)
    apple = f.instance_mask == 5
    res = segment_frame(
        f.depth_m, f.intrinsics, T_base_from_camera=f.T_base_from_camera, rng=192, rgb=f.color_rgb
    )
    ks, counts = np.unique(res.labels[apple & (res.labels > 0)], return_counts=True)
    assert len(ks) == 1 and counts[0] >= 40
    assert (f.instance_mask[res.labels == ks[0]] == 5).mean() > 0.9
