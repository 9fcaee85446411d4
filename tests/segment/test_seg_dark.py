"""dark_objects: a black object under a time-of-flight camera returns few, scattered depth
readings, which no clustering links; its dark, grey image region with readings well above the
table is an object. Shadows, shaded faces of bright objects, the unread part of an object found
and its fringe are not; the real uois and pcl-grabber frames are unchanged."""

from dataclasses import replace

import numpy as np
import pytest
from test_seg_realdata import with_and_without

from ecgrasp.segment.dark import dark_objects
from ecgrasp.segment.params import SegmentParams
from ecgrasp.segment.segmenter import segment_frame

P = SegmentParams()  # the defaults users run

H, W = 120, 160
TABLE_RGB = (150, 110, 70)
BLACK = (15, 15, 15)
OFF = SegmentParams(dark_max_luma_ratio=0)


def _scene(
    *, region=(40, 80, 50, 100), colour=BLACK, read_share=0.15, height_m=0.05, noise_m=0.005, rng=0
):
    """A flat table (table frame: z = 0, 1 mm per pixel) and one dark image region whose pixels
    read ``height_m`` above the table at a random ``read_share`` of them (no reading: NaN).

    Returns labels (all 0), points (H, W, 3), leftover (the readings above 5 mm), rgb and the
    table's pixels."""
    gen = np.random.default_rng(rng)
    v, u = np.mgrid[0:H, 0:W]
    pts = np.stack([u * 0.001, v * 0.001, np.zeros((H, W))], axis=-1).astype(np.float32)
    rgb = np.empty((H, W, 3), np.uint8)
    rgb[:] = TABLE_RGB
    r0, r1, c0, c1 = region
    inside = np.zeros((H, W), bool)
    inside[r0:r1, c0:c1] = True
    rgb[inside] = colour
    pts[..., 2][inside] = height_m + gen.normal(0, noise_m, inside.sum())
    unread = inside & (gen.random((H, W)) >= read_share)
    pts[unread] = np.nan
    with np.errstate(invalid="ignore"):
        leftover = pts[..., 2] >= 0.005
    table = ~inside
    return np.zeros((H, W), np.int32), pts, leftover, rgb, table


def test_a_black_region_with_sparse_readings_above_the_table_is_one_object():
    labels, pts, left, rgb, table = _scene()
    out, k = dark_objects(labels, pts, left, rgb, table, max_luma_ratio=P.dark_max_luma_ratio)
    assert k == 1
    assert np.array_equal(out > 0, left)  # its readings, all of them, nothing else


def test_too_few_readings_or_a_small_region_is_not_an_object():
    labels, pts, left, rgb, table = _scene(read_share=0.01)  # ~20 readings, 10 high: borderline
    keep = np.flatnonzero(left.ravel())[:15]
    few = np.zeros_like(left)
    few.ravel()[keep] = True
    assert dark_objects(labels, pts, few, rgb, table, max_luma_ratio=P.dark_max_luma_ratio)[1] == 0
    labels, pts, left, rgb, table = _scene(region=(40, 50, 50, 60), read_share=0.9)  # 100 px
    assert dark_objects(labels, pts, left, rgb, table, max_luma_ratio=P.dark_max_luma_ratio)[1] == 0


def test_a_shadow_is_not_an_object():
    # a shadow's readings lie on the table: the pass-through leaves none above 5 mm
    labels, pts, left, rgb, table = _scene(height_m=0.0, read_share=0.9, noise_m=0.001)
    assert not left.any()
    assert dark_objects(labels, pts, left, rgb, table, max_luma_ratio=P.dark_max_luma_ratio)[1] == 0
    # low readings (2-5 mm noise blobs in the shadow) are not well above the table
    labels, pts, left, rgb, table = _scene(height_m=0.008, noise_m=0.002)
    assert left.sum() > 50
    assert dark_objects(labels, pts, left, rgb, table, max_luma_ratio=P.dark_max_luma_ratio)[1] == 0


def test_a_shaded_face_reads_too_often_or_keeps_its_hue():
    # a bright object's shaded side: most of its pixels have a reading
    labels, pts, left, rgb, table = _scene(read_share=0.6)
    assert dark_objects(labels, pts, left, rgb, table, max_luma_ratio=P.dark_max_luma_ratio)[1] == 0
    # ... or it keeps its object's hue (dark red), where black is grey
    labels, pts, left, rgb, table = _scene(colour=(70, 12, 12))
    assert dark_objects(labels, pts, left, rgb, table, max_luma_ratio=P.dark_max_luma_ratio)[1] == 0
    labels, pts, left, rgb, table = _scene(colour=(22, 20, 18))  # a warm black: still grey
    assert dark_objects(labels, pts, left, rgb, table, max_luma_ratio=P.dark_max_luma_ratio)[1] == 1


def test_the_unread_part_of_a_dark_object_found_is_left_alone():
    labels, pts, left, rgb, table = _scene(region=(40, 80, 50, 120))
    # the right part of the black region is an object found already (its readings joined)
    found = np.zeros((H, W), bool)
    found[40:80, 100:120] = True
    labels[found] = 1
    left &= ~found
    assert dark_objects(labels, pts, left, rgb, table, max_luma_ratio=P.dark_max_luma_ratio)[1] == 0
    # a bright object found there instead: the black region beside it is an object
    rgb[found] = (200, 200, 200)
    out, k = dark_objects(labels, pts, left, rgb, table, max_luma_ratio=P.dark_max_luma_ratio)
    assert k == 1  # (its readings beyond the fringe of the object found)
    assert np.array_equal((out > 0)[:, :97], left[:, :97])


def test_readings_next_to_an_object_found_are_its_fringe():
    labels, pts, left, rgb, table = _scene()
    # a bright object found right of the region, its points level with the region's
    found = np.zeros((H, W), bool)
    found[40:80, 100:130] = True
    labels[found] = 1
    rgb[found] = (200, 200, 200)
    pts[found] = np.stack([pts[..., 0][found], pts[..., 1][found], np.full(found.sum(), 0.05)], -1)
    out, k = dark_objects(labels, pts, left, rgb, table, max_luma_ratio=P.dark_max_luma_ratio)
    assert k == 1
    taken = out > 0
    cols = np.nonzero(left)[1]
    # the readings within 3 px of the object (and within 2 cm of its points) are left out
    assert not (taken & left)[:, 97:100].any()
    assert (taken & left)[:, 50:96].sum() == ((cols >= 50) & (cols < 96)).sum()


def test_no_readings_or_no_table_gives_nothing():
    labels, pts, left, rgb, table = _scene()
    assert (
        dark_objects(
            labels,
            pts,
            np.zeros_like(left),
            rgb,
            table,
            max_luma_ratio=P.dark_max_luma_ratio,
        )[1]
        == 0
    )
    assert (
        dark_objects(
            labels,
            pts,
            left,
            rgb,
            np.zeros_like(table),
            max_luma_ratio=P.dark_max_luma_ratio,
        )[1]
        == 0
    )


# the sparse pass as it was before a large group could touch a found object's cells: then it
# left this box to the dark pass
_SPARSE_APART = (("sparse", "max_busy_share", 0.0),)


def test_a_simulated_black_box_is_found_only_with_the_dark_pass():
    """Simulated scene 171: a black box (14 x 7 x 6 cm) 1.3 cm behind a red cylinder, 18 % of its
    1102 pixels with a reading, is missed without the pass and found with it (the sparse pass
    barred from the cylinder's cells, as it was when the dark pass was made; by default the
    sparse pass finds it first, with half its readings)."""
    from ecgrasp.simulate import random_layout, render_frame

    scene = random_layout(8, rng=171, gap_range_m=(0.01, 0.03))
    f = render_frame(scene, rng=171)
    box = f.instance_mask == 8
    assert np.isfinite(f.depth_m[box]).mean() < 0.2
    kw = {"T_base_from_camera": f.T_base_from_camera, "rng": 171, "rgb": f.color_rgb}
    default = segment_frame(f.depth_m, f.intrinsics, **kw)
    by_sparse = segment_frame(f.depth_m, f.intrinsics, params=OFF, **kw)
    # by default the sparse pass finds it first, the box alone, with the readings in its cells
    # of two or more: half of them (the dark pass takes 80 % or more, below)
    for res, share in ((default, 0.4), (by_sparse, 0.4)):
        ks, counts = np.unique(res.labels[box & (res.labels > 0)], return_counts=True)
        assert (f.instance_mask[res.labels == ks[np.argmax(counts)]] == 8).mean() > 0.95
        assert counts.max() >= share * np.isfinite(f.depth_m[box]).sum()
    kw["params"] = SegmentParams(tuning=_SPARSE_APART)
    with_pass = segment_frame(f.depth_m, f.intrinsics, **kw)
    kw["params"] = replace(OFF, tuning=_SPARSE_APART)
    without = segment_frame(f.depth_m, f.intrinsics, **kw)
    assert (without.labels[box] > 0).sum() < 5
    ks, counts = np.unique(with_pass.labels[box & (with_pass.labels > 0)], return_counts=True)
    k = ks[np.argmax(counts)]
    assert counts.max() >= 0.8 * np.isfinite(f.depth_m[box]).sum()
    assert (without.labels[with_pass.labels == k] == 0).mean() > 0.95  # a new object ...
    assert (f.instance_mask[with_pass.labels == k] == 8).mean() > 0.95  # ... the box alone
    assert len(with_pass.ids) == len(without.ids) + 1
    # with a detection of another object (which only names it) the box is found all the same
    ys, xs = np.nonzero(f.instance_mask == 1)
    kw["params"] = SegmentParams(tuning=_SPARSE_APART)
    det = segment_frame(
        f.depth_m,
        f.intrinsics,
        boxes_xyxy_px=np.array([[xs.min(), ys.min(), xs.max(), ys.max()]], float),
        box_labels=np.array(["cup"]),
        box_scores=np.array([0.9]),
        **kw,
    )
    assert (det.sources == "detected").sum() == 1
    assert np.array_equal(det.labels, with_pass.labels)
    kd = np.bincount(det.labels[box & (det.labels > 0)]).argmax()
    assert kd > 0 and (det.labels == kd).sum() == (with_pass.labels == k).sum()


@pytest.mark.realdata
@pytest.mark.parametrize("frame", [("uois", i) for i in range(9)] + [("pcl", i) for i in range(3)])
def test_the_real_frames_are_unchanged(frame):
    a, b = with_and_without(frame, OFF)
    assert np.array_equal(a.labels, b.labels)
    assert "dark" in a.timings_ms and "dark" not in b.timings_ms
