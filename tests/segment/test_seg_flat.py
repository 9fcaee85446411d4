"""flat_objects: thin objects lying flat on the table (a marker reads a few millimetres high in
a smoothed depth image, under the pass-through's threshold) are found where they stand out in
height and in colour together; the table's own noise, a printed patch and the real frames'
tables give nothing new."""

import cv2
import numpy as np
import pytest
import shared_data
from synth_scene import camera_pose
from test_seg_realdata import GRASPNET, pcl, uois

from ecgrasp.camera import CameraIntrinsics
from ecgrasp.segment.params import SegmentParams
from ecgrasp.segment.segmenter import segment_frame

VGA = CameraIntrinsics(width=640, height=480, fx=615.0, fy=615.0, cx=319.5, cy=239.5)
TABLE_RGB = (200, 160, 120)
OFF = SegmentParams(flat_min_area_m2=0)
NO_PEEL = SegmentParams(flat_peel_m=0)  # the flat pass without the peel


def _table_scene(*, marker=None, patch=None, rng=0):
    """Depth (m) and RGB of a noisy table seen from 0.55 m up and 0.6 m back, like a RealSense:
    correlated depth noise (about 2 mm RMS in blobs of ~2 cm), and the depth image smoothed
    so that a 1.5 cm marker lying on the table reads only a few millimetres high.

    ``marker``: (x, y, length, radius) of a cylinder lying along the table's x (white body,
    black cap); ``patch``: (x0, y0, x1, y1) of a dark green rectangle printed on the table."""
    gen = np.random.default_rng(rng)
    T_tc = camera_pose(height_m=0.55, back_m=0.6)
    w, h = VGA.width, VGA.height
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    d_cam = np.stack([(u - VGA.cx) / VGA.fx, (v - VGA.cy) / VGA.fy, np.ones_like(u)], axis=-1)
    d = d_cam @ T_tc[:3, :3].T
    o = T_tc[:3, 3]
    t0 = -o[2] / d[..., 2]
    x, y = o[0] + t0 * d[..., 0], o[1] + t0 * d[..., 1]
    height = np.zeros((h, w))
    rgb = np.empty((h, w, 3))
    rgb[:] = TABLE_RGB
    rgb += gen.normal(0, 6, (h, w, 1))  # the table's texture
    if marker is not None:
        mx, my, length, r = marker
        on = (np.abs(x - mx) < length / 2) & (np.abs(y - my) < r)
        height[on] = (r + np.sqrt(np.maximum(r * r - (y - my) ** 2, 0)))[on]
        rgb[on] = (235, 235, 230)
        rgb[on & (x > mx + 0.3 * length)] = (30, 30, 30)
    if patch is not None:
        x0, y0, x1, y1 = patch
        rgb[(x > x0) & (x < x1) & (y > y0) & (y < y1)] = (40, 110, 60)
    depth = (o[2] - height) / -d[..., 2]
    # the sensor's smoothing, then its correlated noise
    depth = cv2.GaussianBlur(depth, (0, 0), 6)
    noise = cv2.GaussianBlur(gen.normal(0, 1, (h, w)), (0, 0), 8)
    depth += noise * (0.002 / noise.std())
    depth = np.where(np.abs(x) < 0.3, depth, np.nan)  # the table's edges: nothing beyond
    return depth.astype(np.float32), np.clip(rgb, 0, 255).astype(np.uint8), (x, y)


def _object_pixels(res, k):
    ys, xs = np.nonzero(res.labels == k)
    return xs, ys


@pytest.mark.parametrize("rng", [0, 1, 2])
def test_a_marker_lying_on_a_noisy_table_is_found_as_one_object(rng):
    depth, rgb, (x, y) = _table_scene(marker=(0.05, 0.2, 0.12, 0.0075), rng=rng)
    res = segment_frame(depth, VGA, rng=0, rgb=rgb)
    off = segment_frame(depth, VGA, rng=0, rgb=rgb, params=OFF)
    assert res.status == "ok"
    assert len(off.ids) == 0  # the pass-through alone misses it ...
    assert len(res.ids) == 1  # ... the flat pass finds it, and nothing else
    truth = (np.abs(x - 0.05) < 0.06) & (np.abs(y - 0.2) < 0.0075)
    sel = res.labels == res.ids[0]
    # the marker's pixels, not the table around it
    assert (sel & truth).sum() >= 0.6 * truth.sum()
    assert (sel & truth).sum() >= 0.7 * sel.sum()
    # it reads only millimetres high (the case this pass is for)
    assert np.percentile(res.points_of(int(res.ids[0]))[:, 2], 90) < res.height_min_m + 0.003


def test_the_marker_needs_the_colour_image_and_the_option():
    depth, rgb, _ = _table_scene(marker=(0.05, 0.2, 0.12, 0.0075))
    assert len(segment_frame(depth, VGA, rng=0).ids) == 0  # depth only: not run
    assert len(segment_frame(depth, VGA, rng=0, rgb=rgb, params=OFF).ids) == 0


def test_a_marker_the_colour_of_the_table_is_not_found():
    depth, rgb, _ = _table_scene(marker=(0.05, 0.2, 0.12, 0.0075))
    plain = np.empty_like(rgb)
    plain[:] = TABLE_RGB  # the rise is there, the colour is the table's: not enough
    res = segment_frame(depth, VGA, rng=0, rgb=plain)
    assert len(res.ids) == 0


def test_a_marker_outside_the_workspace_is_not_an_object():
    depth, rgb, _ = _table_scene(marker=(0.05, 0.2, 0.12, 0.0075))
    res = segment_frame(depth, VGA, rng=0, rgb=rgb)
    tx, ty = res.points_of(int(res.ids[0]))[:, :2].mean(axis=0)  # table frame
    around = SegmentParams(workspace_m=(tx - 0.2, ty - 0.2, tx + 0.2, ty + 0.2))
    beside = SegmentParams(workspace_m=(tx + 0.1, ty - 0.2, tx + 0.5, ty + 0.2))
    assert len(segment_frame(depth, VGA, rng=0, rgb=rgb, params=around).ids) == 1
    assert len(segment_frame(depth, VGA, rng=0, rgb=rgb, params=beside).ids) == 0


@pytest.mark.parametrize("rng", [0, 1, 2])
def test_a_plain_noisy_table_gives_nothing(rng):
    depth, rgb, _ = _table_scene(rng=rng)
    res = segment_frame(depth, VGA, rng=0, rgb=rgb)
    assert res.status == "ok" and len(res.ids) == 0


@pytest.mark.parametrize("rng", [0, 1, 2])
def test_a_printed_patch_without_a_rise_gives_nothing(rng):
    # a 3 x 12 cm dark green print: the colour differs, the height does not
    depth, rgb, _ = _table_scene(patch=(-0.01, 0.185, 0.11, 0.215), rng=rng)
    res = segment_frame(depth, VGA, rng=0, rgb=rgb)
    assert res.status == "ok" and len(res.ids) == 0


# --- the real frames (../shared/realdata) --------------------------------------------------

# uois frames with markers lying flat: the marker's image box (x0, y0, x1, y1), checked by eye
UOIS_MARKERS = {
    6: [(125, 182, 200, 248)],  # black-capped marker left of the R2-D2 tin
    7: [(352, 134, 446, 172)],  # white marker with a black cap
}


def _graspnet(name):
    d = np.load(shared_data.GRASPNET_DIR / f"{name}.npy", allow_pickle=True, encoding="latin1")
    d = d.item()
    Km = d["intrinsics_matrix"]
    return (
        d["depth"],
        CameraIntrinsics(640, 480, Km[0, 0], Km[1, 1], Km[0, 2], Km[1, 2]),
        d["image"],
    )


def _new_objects(depth, K, rgb):
    """The objects the flat pass adds; the others must be the same as with the pass off."""
    on = segment_frame(depth, K, rng=0, rgb=rgb, params=NO_PEEL)
    off = segment_frame(depth, K, rng=0, rgb=rgb, params=OFF)
    assert on.status == off.status == "ok"
    n_off = len(off.ids)
    assert np.array_equal(on.ids[:n_off], off.ids)
    kept = on.labels <= n_off
    assert np.array_equal(on.labels[kept], off.labels[kept])
    assert not off.labels[~kept].any()  # new objects only on pixels nobody had
    return on, [int(k) for k in on.ids[n_off:]]


@pytest.mark.realdata
@pytest.mark.parametrize("i", range(9))
def test_uois_markers_lying_flat_are_found_and_nothing_else(i):
    res, new = _new_objects(*uois(i, rgb=True))
    boxes = UOIS_MARKERS.get(i, [])
    assert len(new) == len(boxes)
    for k in new:
        xs, ys = _object_pixels(res, k)
        inside = [
            ((xs >= x0) & (xs <= x1) & (ys >= y0) & (ys <= y1)).mean() for x0, y0, x1, y1 in boxes
        ]
        assert max(inside) == 1.0, inside  # every pixel in its marker's box
        assert len(xs) >= 600  # the marker, not a speck of it
    for box in boxes:  # one object per marker
        x0, y0, x1, y1 = box
        in_box = []
        for k in new:
            xs, ys = _object_pixels(res, k)
            in_box.append(((xs >= x0) & (xs <= x1) & (ys >= y0) & (ys <= y1)).any())
        assert sum(in_box) == 1


@pytest.mark.realdata
@pytest.mark.parametrize("i", range(3))
def test_pcl_grabber_frames_get_no_flat_object(i):
    _, new = _new_objects(*pcl(i, rgb=True))
    assert new == []


@pytest.mark.realdata
@pytest.mark.parametrize("name", GRASPNET)
def test_graspnet_frames_get_no_flat_object(name):
    _, new = _new_objects(*_graspnet(name))
    assert new == []


PEEL = SegmentParams()  # the default peels (flat_peel_m 1.5 cm)
GREEN_MARKER_BOX = (556, 246, 624, 332)  # uois frame 6: the green marker at the big box's foot


@pytest.mark.realdata
@pytest.mark.parametrize("i", range(9))
def test_uois_peel_cuts_the_green_marker_off_the_big_box_and_nothing_else(i):
    depth, K, rgb = uois(i, rgb=True)
    base = segment_frame(depth, K, rng=0, rgb=rgb, params=NO_PEEL)
    res = segment_frame(depth, K, rng=0, rgb=rgb, params=PEEL)
    n = len(base.ids)
    assert np.array_equal(res.ids[:n], base.ids)
    new = [int(k) for k in res.ids[n:]]
    if i != 6:
        assert new == [] and np.array_equal(res.labels, base.labels)
        return
    assert len(new) == 1
    xs, ys = _object_pixels(res, new[0])
    x0, y0, x1, y1 = GREEN_MARKER_BOX
    assert ((xs >= x0) & (xs <= x1) & (ys >= y0) & (ys <= y1)).all()
    assert len(xs) >= 500
    # its pixels came from one cluster (the big box), which stays, minus them
    donors = np.unique(base.labels[ys, xs])
    assert len(donors) == 1 and donors[0] > 0
    box = int(donors[0])
    assert (res.labels == box).sum() == (base.labels == box).sum() - len(xs)
    assert res.labels[231, 511] == box  # the big box itself
    moved = base.labels != res.labels
    assert (res.labels[moved] == new[0]).all()


def test_the_grid_cells_are_2x2_blocks_the_same_in_a_turned_image():
    """The flat search's cells (``flat_cells.py``): each 2x2 block's mean of its finite values
    and their count, read whole or at some cells; and the block's pixels are the same ones
    when the image is turned by 180 degrees or mirrored, where every other pixel is not."""
    from ecgrasp.segment.flat_cells import block_any, block_means, block_means_at

    g = np.random.default_rng(7)
    x = g.uniform(0.5, 1.5, (8, 10)).astype(np.float32)
    x[g.random((8, 10)) < 0.3] = np.nan
    x[0:2, 0:2] = np.nan  # a block without a reading
    x[2, 3] = np.inf  # no reading either
    mean, count = block_means(x)
    assert mean.shape == count.shape == (4, 5) and mean.dtype == np.float32
    blocks = x.reshape(4, 2, 5, 2).transpose(0, 2, 1, 3).reshape(4, 5, 4)
    ok = np.isfinite(blocks)
    assert np.array_equal(count, ok.sum(axis=2))
    expect = np.where(ok, blocks, 0).sum(axis=2) / np.maximum(ok.sum(axis=2), 1)
    assert np.allclose(mean, expect, rtol=1e-6) and mean[0, 0] == 0.0
    rows, cols = np.array([0, 1, 3, 2]), np.array([0, 4, 2, 1])
    assert np.array_equal(block_means_at(x, rows, cols), mean[rows, cols])  # bit for bit
    # turned by 180 degrees: the same blocks, turned (their means up to the order of sums)
    mean_t, count_t = block_means(x[::-1, ::-1].copy())
    assert np.array_equal(count_t, count[::-1, ::-1])
    assert np.allclose(mean_t, mean[::-1, ::-1], rtol=1e-6)
    # every other pixel would see other pixels: the sample of the turned image is not the
    # turned sample
    z = np.nan_to_num(x, nan=0.0, posinf=0.0)
    assert not np.array_equal(z[::-1, ::-1][::2, ::2], z[::2, ::2][::-1, ::-1])
    m = np.zeros((6, 6), bool)
    m[3, 4] = True
    assert np.argwhere(block_any(m)).tolist() == [[1, 2]]
    assert np.argwhere(block_any(m[::-1, ::-1])).tolist() == [[1, 0]]
