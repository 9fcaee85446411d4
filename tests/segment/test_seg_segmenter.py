"""The whole per-frame segmentation on rendered scenes."""

import functools

import numpy as np
import pytest
from synth_scene import KINECT_SD, Thing, camera_pose, render_depth

from ecgrasp.segment.params import SegmentParams
from ecgrasp.segment.segmenter import segment_frame
from ecgrasp.transforms import apply_transform, invert_transform

# Two rows of four, neighbours 1 cm apart (boxes axis-aligned so that the gaps are exact).
EIGHT = [
    Thing("box", (-0.165, 0.0), (0.10, 0.06, 0.08)),
    Thing("box", (-0.07, 0.0), (0.07, 0.07, 0.05)),
    Thing("cylinder", (0.01, 0.0), (0.07, 0.07, 0.12)),
    Thing("box", (0.095, 0.0), (0.08, 0.05, 0.06)),
    Thing("box", (-0.16, 0.14), (0.12, 0.07, 0.04), yaw=0.0),
    Thing("cylinder", (-0.065, 0.14), (0.06, 0.06, 0.10)),
    Thing("box", (0.02, 0.14), (0.10, 0.07, 0.09)),
    Thing("box", (0.115, 0.14), (0.07, 0.04, 0.15)),
]


@functools.cache
def _rendered(things=tuple(EIGHT), noise=0.002, rng=0):
    T_tc = camera_pose()
    depth = render_depth(list(things), T_tc, noise_m=noise, rng=rng)
    depth.setflags(write=False)
    return depth, T_tc


def _scene():
    return _rendered()


def _centres_in_scene_frame(res, T_tc_true):
    # table frame of the result -> the renderer's table frame
    T = T_tc_true @ invert_transform(res.T_table_from_camera)
    out = []
    for k in res.ids:
        p = res.points_of(k)
        c = np.r_[(p[:, :2].min(0) + p[:, :2].max(0)) / 2, 0.0]
        out.append(apply_transform(T, c)[:2])
    return np.array(out)


def _truth_match(res, T_tc_true, things):
    """For every true object, the result ids whose footprint centre lies within it."""
    cs = _centres_in_scene_frame(res, T_tc_true)
    out = []
    for th in things:
        d = np.linalg.norm(cs - np.asarray(th.center_xy), axis=1)
        out.append(np.flatnonzero(d < 0.5 * min(th.size[:2])).tolist())
    return out


def test_eight_objects_one_centimetre_apart_are_eight_objects():
    depth, T_tc = _scene()
    res = segment_frame(depth, KINECT_SD, rng=0)
    assert res.status == "ok" and res.reason is None
    assert len(res.ids) == 8
    assert all(len(m) == 1 for m in _truth_match(res, T_tc, EIGHT))
    assert (res.sources == "clustered").all() and (res.object_labels == "unknown").all()
    assert np.isnan(res.scores).all()
    # ids are 1..N, the label image holds them, the counts match, the points are in id order
    assert res.ids.tolist() == list(range(1, 9))
    assert sorted(np.unique(res.labels).tolist()) == list(range(9))
    assert res.point_counts.tolist() == [int((res.labels == k).sum()) for k in res.ids]
    assert len(res.points_table_m) == res.point_counts.sum()
    assert (np.diff(res.point_object_id) >= 0).all()
    # every object point stands above the table in the table frame
    assert res.points_table_m[:, 2].min() >= res.height_min_m - 1e-6
    for key in ("back_project", "plane", "passthrough", "components", "cluster", "total"):
        assert res.timings_ms[key] >= 0


def test_the_table_frame_matches_the_rendered_table():
    depth, T_tc = _scene()
    res = segment_frame(depth, KINECT_SD, rng=0)
    # z axis: the rendered table's normal; origin: under the camera
    n_true = invert_transform(T_tc)[:3, :3] @ [0, 0, 1.0]
    assert np.degrees(np.arccos(res.plane_camera[:3] @ n_true)) < 0.3
    assert res.plane_camera[3] == pytest.approx(T_tc[2, 3], abs=0.002)
    np.testing.assert_allclose(res.T_table_from_camera[:3, 3], [0, 0, T_tc[2, 3]], atol=0.002)


def test_a_detection_box_names_its_clustered_object_and_changes_no_object():
    depth, T_tc = _scene()
    res0 = segment_frame(depth, KINECT_SD, rng=0)
    # the box of object A, grown so that it also covers part of its neighbours
    idx = _truth_match(res0, T_tc, EIGHT)[2][0]
    ys, xs = np.nonzero(res0.labels == res0.ids[idx])
    box = np.array([[xs.min() - 3, ys.min() - 3, xs.max() + 3, ys.max() + 3]], float)
    res = segment_frame(
        depth,
        KINECT_SD,
        boxes_xyxy_px=box,
        box_labels=np.array(["cup"]),
        box_scores=np.array([0.9]),
        rng=0,
    )
    assert len(res.ids) == 8
    # the objects are the clustering's: same ids, same pixels
    assert np.array_equal(res.labels, res0.labels)
    det = np.flatnonzero(res.sources == "detected")
    assert det.tolist() == [idx]
    assert res.object_labels[idx] == "cup" and res.scores[idx] == pytest.approx(0.9)
    assert res.detection_index[idx] == 0 and (np.delete(res.detection_index, idx) == -1).all()
    assert res.naming.detection_object_id.tolist() == [int(res0.ids[idx])]


def test_a_detection_box_over_nothing_gives_no_object():
    depth, _ = _scene()
    box = np.array([[0, 0, 10, 10]], float)  # image corner: table or nothing
    res = segment_frame(depth, KINECT_SD, boxes_xyxy_px=box, box_labels=np.array(["cup"]), rng=0)
    assert (res.sources == "clustered").all() and len(res.ids) == 8
    assert res.naming.detection_reason.tolist() == ["no object under it"]


def test_no_valid_depth_is_a_failed_frame():
    depth = np.full((KINECT_SD.height, KINECT_SD.width), np.nan, np.float32)
    res = segment_frame(depth, KINECT_SD, rng=0)
    assert res.status == "failed"
    assert res.reason == "only 0 pixels have a depth reading"
    assert res.labels.shape == depth.shape and not res.labels.any() and len(res.ids) == 0


def test_a_frame_without_a_plane_is_a_failed_frame():
    g = np.random.default_rng(0)
    depth = g.uniform(0.5, 3.0, size=(KINECT_SD.height, KINECT_SD.width)).astype(np.float32)
    res = segment_frame(depth, KINECT_SD, rng=0)
    assert res.status == "failed"
    assert res.reason == "no table plane: no plane holds enough depth points"


def test_workspace_keeps_only_the_objects_inside_it():
    depth, T_tc = _scene()
    res0 = segment_frame(depth, KINECT_SD, rng=0)
    # the table frame is the renderer's shifted by the camera foot: take the front row only
    shift = res0.T_table_from_camera @ invert_transform(T_tc)
    y_front = apply_transform(shift, np.array([0.0, 0.07, 0.0]))[1]
    ws = (-1.0, -5.0, 1.0, float(y_front))
    res = segment_frame(depth, KINECT_SD, params=SegmentParams(workspace_m=ws), rng=0)
    assert len(res.ids) == 4
    assert res.workspace_table_m.tolist() == list(ws)
    assert res.points_table_m[:, 1].max() <= y_front


def test_depth_and_intrinsics_sizes_must_agree():
    with pytest.raises(ValueError, match="depth image is 10x8 but the intrinsics are for 512x424"):
        segment_frame(np.ones((8, 10), np.float32), KINECT_SD, rng=0)


def test_same_seed_same_result():
    depth, _ = _scene()
    a = segment_frame(depth, KINECT_SD, rng=3)
    b = segment_frame(depth, KINECT_SD, rng=3)
    assert np.array_equal(a.labels, b.labels) and np.array_equal(a.plane_camera, b.plane_camera)


def test_objects_cut_by_height_max_are_reported():
    depth, T_tc = _scene()
    res = segment_frame(depth, KINECT_SD, rng=0)
    assert len(res.ids) == 8 and len(res.clipped_ids) == 0  # nothing reaches 0.40 m
    cut = segment_frame(depth, KINECT_SD, rng=0, params=SegmentParams(height_max_m=0.11))
    # the 12 and 15 cm objects go on above an 11 cm cap; the others (4-10 cm) do not
    owners = _truth_match(cut, T_tc, EIGHT)
    tall = {int(cut.ids[m[0]]) for t, m in zip(EIGHT, owners, strict=True) if t.size[2] > 0.11}
    assert len(tall) == 2
    assert set(cut.clipped_ids.tolist()) == tall
    for k in tall:
        assert cut.points_of(k)[:, 2].max() <= 0.11


def test_a_small_cluster_that_stays_low_is_no_object():
    # a 2.5 cm cube-like block 1.5 cm high (under 10 cm^2 seen, top under 2.5 cm), the same
    # block 4 cm high, and a 6 x 6 cm plate 1.5 cm high (larger than 10 cm^2)
    things = (
        Thing("box", (-0.15, 0.05), (0.025, 0.025, 0.015)),
        Thing("box", (0.0, 0.05), (0.025, 0.025, 0.04)),
        Thing("box", (0.15, 0.05), (0.06, 0.06, 0.015)),
    )
    depth, T_tc = _rendered(things)
    res = segment_frame(depth, KINECT_SD, rng=0)
    assert [len(m) for m in _truth_match(res, T_tc, things)] == [0, 1, 1]
    off = segment_frame(depth, KINECT_SD, rng=0, params=SegmentParams(small_low_area_m2=0))
    assert [len(m) for m in _truth_match(off, T_tc, things)] == [1, 1, 1]
