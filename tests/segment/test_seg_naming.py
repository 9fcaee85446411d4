"""Naming: detections name the objects the geometry found, and never make or merge them."""

import functools

import numpy as np
import pytest
from synth_scene import KINECT_SD, Thing, camera_pose, render_depth

from ecgrasp.detect.class_sizes import FOOTPRINT_RANGE_M, footprint_range_m
from ecgrasp.segment.naming import (
    NamingParams,
    box_iou,
    footprint_length_m,
    name_objects,
    unmatched,
)
from ecgrasp.segment.segmenter import segment_frame


def _image():
    """Three objects in a 100x200 label image: 1 at rows 10-30, cols 10-40; 2 at rows 10-30,
    cols 50-80; 3 at rows 60-90, cols 120-180."""
    lab = np.zeros((100, 200), np.int32)
    lab[10:30, 10:40] = 1
    lab[10:30, 50:80] = 2
    lab[60:90, 120:180] = 3
    return lab


def _name(boxes, labels=None, scores=None, *, lab=None, xy=None, **kw):
    lab = _image() if lab is None else lab
    boxes = np.asarray(boxes, float).reshape(-1, 4)
    d = len(boxes)
    labels = np.full(d, "cup") if labels is None else np.asarray(labels)
    scores = np.linspace(0.9, 0.5, d) if scores is None else np.asarray(scores, float)
    return name_objects(lab, int(lab.max()), boxes, labels, scores, xy_table_m=xy, **kw)


def test_box_iou():
    assert box_iou([0, 0, 10, 10], [0, 0, 10, 10]) == pytest.approx(1.0)
    assert box_iou([0, 0, 10, 10], [5, 0, 15, 10]) == pytest.approx(50 / 150)
    assert box_iou([0, 0, 10, 10], [20, 20, 30, 30]) == 0.0
    assert box_iou([0, 0, 0, 10], [0, 0, 0, 10]) == 0.0  # empty boxes


def test_a_box_on_one_object_names_it():
    nm = _name([[9, 9, 41, 31]], ["cup"], [0.9])
    assert nm.detection_object_id.tolist() == [1]
    assert nm.object_detection.tolist() == [0, -1, -1]
    assert nm.detection_reason[0].startswith("named object 1 (IoU 0.")
    assert nm.detection_iou[0] > 0.85
    assert nm.labels.tolist() == ["cup"] and nm.scores[0] == pytest.approx(0.9)


def test_a_box_over_several_objects_names_none():
    nm = _name([[0, 0, 200, 100]], ["dining table"])
    assert nm.detection_object_id.tolist() == [-1] and (nm.object_detection == -1).all()
    assert nm.detection_reason[0].startswith("covers 3 objects")
    nm = _name([[5, 5, 85, 35]], ["laptop"])  # objects 1 and 2
    assert nm.detection_reason[0].startswith("covers 2 objects")


def test_a_box_on_no_object_names_none():
    nm = _name([[100, 10, 140, 40], [300, 300, 400, 400]])
    assert nm.detection_object_id.tolist() == [-1, -1]
    assert nm.detection_reason[0] == "no object under it"
    assert nm.detection_reason[1] == "no object under it (the box is outside the image)"
    assert np.isnan(nm.detection_iou).all()


def test_a_box_much_larger_than_its_only_object_fits_none():
    # object 3 is 60x30 px; a box 120x60 around it has IoU 0.25 with its bounding box
    nm = _name([[90, 45, 210, 105]])
    assert nm.detection_object_id.tolist() == [-1]
    assert nm.detection_reason[0] == "fits no object: best IoU 0.25 with object 3 (needs 0.50)"
    assert nm.detection_iou[0] == pytest.approx(0.25, abs=0.01)
    # the threshold is a parameter
    assert _name([[90, 45, 210, 105]], params=NamingParams(min_iou=0.2)).detection_object_id[0] == 3


def test_a_box_on_part_of_an_object_names_it_when_the_iou_allows():
    # the left two thirds of object 3: IoU 0.67, but only 2/3 of its pixels inside
    nm = _name([[120, 60, 160, 90]])
    assert nm.detection_object_id.tolist() == [3]


def test_one_detection_per_object_the_best_score_first():
    # given low score first: the 0.9 one names object 1, the 0.6 one is dropped
    nm = _name([[10, 10, 40, 30], [9, 9, 41, 31]], ["bowl", "cup"], [0.6, 0.9])
    assert nm.detection_object_id.tolist() == [-1, 1]
    assert nm.object_detection.tolist() == [1, -1, -1]
    assert nm.detection_reason[0] == "object 1 already named by a better detection (cup 0.90)"
    # NaN scores come last, in the given order
    nm = _name([[10, 10, 40, 30], [9, 9, 41, 31]], ["bowl", "cup"], [np.nan, 0.1])
    assert nm.detection_object_id.tolist() == [-1, 1]
    assert nm.detection_reason[0] == "object 1 already named by a better detection (cup 0.10)"


def _xy(lab, metres_per_px):
    """Table-frame x, y of each pixel: a top view at ``metres_per_px``."""
    v, u = np.mgrid[: lab.shape[0], : lab.shape[1]].astype(np.float64)
    return np.stack([u * metres_per_px, v * metres_per_px], axis=-1)


def test_an_object_of_the_wrong_size_for_the_class_is_not_named():
    lab = _image()
    xy = _xy(lab, 0.007)  # object 3: 60 px = 0.42 m long; object 1: 30 px = 0.21 m
    nm = _name([[120, 60, 180, 90]], ["cup"], lab=lab, xy=xy)
    assert nm.detection_object_id.tolist() == [-1]
    assert nm.detection_reason[0] == ("object 3: 0.41 m is too large for a cup (at most 0.25 m)")
    assert nm.detection_size_m[0] == pytest.approx(0.41, abs=0.005)
    small = _xy(lab, 0.003)  # object 1: 0.09 m
    nm = _name([[10, 10, 40, 30]], ["laptop"], lab=lab, xy=small)
    assert nm.detection_reason[0] == (
        "object 1: 0.09 m is too small for a laptop (at least 0.18 m)"
    )
    # a class without an entry, the size test off, or no coordinates: matched by the box alone
    for kw in ({"labels": ["tv"], "xy": xy}, {"xy": xy, "params": NamingParams(check_size=False)},
               {"xy": None}):  # fmt: skip
        assert _name([[120, 60, 180, 90]], **{"lab": lab, **kw}).detection_object_id[0] == 3


def test_the_footprint_length_is_the_principal_extent():
    rng = np.random.default_rng(0)
    uv = rng.uniform([-0.15, -0.04], [0.15, 0.04], size=(4000, 2))
    c, s = np.cos(0.6), np.sin(0.6)
    xy = uv @ np.array([[c, s], [-s, c]]) + [3.0, -2.0]  # far from the origin
    assert footprint_length_m(xy) == pytest.approx(0.30 * 0.98, abs=0.005)
    assert footprint_length_m(np.zeros((1, 2))) == 0.0


def test_the_class_sizes_are_ranges_found_in_any_case():
    assert footprint_range_m("Cup") == footprint_range_m(" cup") == FOOTPRINT_RANGE_M["cup"]
    assert footprint_range_m("dining table") is None
    assert all(0 < lo < hi <= 1.0 for lo, hi in FOOTPRINT_RANGE_M.values())


def test_no_detections_and_a_failed_frame():
    nm = _name(np.zeros((0, 4)))
    assert len(nm.detection_object_id) == 0 and (nm.object_detection == -1).all()
    nm = unmatched(np.ones((2, 4)), ["cup", "apple"], [0.5, 0.4], reason="frame failed: x")
    assert nm.detection_object_id.tolist() == [-1, -1]
    assert nm.detection_reason.tolist() == ["frame failed: x"] * 2


def test_labels_and_scores_must_match_the_boxes():
    with pytest.raises(ValueError, match="2 boxes but 1 labels and 2 scores"):
        name_objects(_image(), 3, np.zeros((2, 4)), ["cup"], [0.1, 0.2])


# --- in segment_frame -----------------------------------------------------------------------

# two rows of three boxes 1.5 cm apart
SIX = [
    Thing("box", (-0.10, 0.0), (0.08, 0.06, 0.08)),
    Thing("cylinder", (-0.005, 0.0), (0.07, 0.07, 0.12)),
    Thing("box", (0.09, 0.0), (0.08, 0.05, 0.06)),
    Thing("box", (-0.10, 0.14), (0.08, 0.07, 0.05)),
    Thing("cylinder", (-0.005, 0.14), (0.06, 0.06, 0.10)),
    Thing("box", (0.09, 0.14), (0.07, 0.05, 0.09)),
]


@functools.cache
def _six():
    depth = render_depth(SIX, camera_pose(), noise_m=0.002, rng=0)
    depth.setflags(write=False)
    return depth, segment_frame(depth, KINECT_SD, rng=0)


def _bbox(mask):
    ys, xs = np.nonzero(mask)
    return [xs.min(), ys.min(), xs.max() + 1, ys.max() + 1]


def test_a_box_covering_several_objects_leaves_them_separate():
    depth, res0 = _six()
    assert len(res0.ids) == 6
    # the whole table, and the front row (the three lowest in the image)
    rows = [np.nonzero(res0.labels == k)[0].mean() for k in res0.ids]
    front = res0.ids[np.argsort(rows)[-3:]]
    boxes = np.array([_bbox(res0.labels > 0), _bbox(np.isin(res0.labels, front))], float)
    res = segment_frame(
        depth, KINECT_SD, boxes_xyxy_px=boxes, box_labels=np.array(["laptop", "tv"]),
        box_scores=np.array([0.8, 0.7]), rng=0,
    )  # fmt: skip
    assert np.array_equal(res.labels, res0.labels) and len(res.ids) == 6
    assert (res.sources == "clustered").all() and (res.object_labels == "unknown").all()
    assert res.naming.detection_object_id.tolist() == [-1, -1]
    assert res.naming.detection_reason[0].startswith("covers 6 objects")
    assert res.naming.detection_reason[1].startswith("covers 3 objects")
    assert res.timings_ms["detected"] >= 0


def test_a_box_on_no_object_adds_nothing():
    depth, res0 = _six()
    res = segment_frame(
        depth, KINECT_SD, boxes_xyxy_px=np.array([[0, 0, 30, 30]], float),
        box_labels=np.array(["cup"]), box_scores=np.array([0.9]), rng=0,
    )  # fmt: skip
    assert np.array_equal(res.labels, res0.labels) and (res.sources == "clustered").all()
    assert res.naming.detection_reason.tolist() == ["no object under it"]


def test_a_box_names_its_object_and_target_labels_follow():
    depth, res0 = _six()
    k = int(res0.labels[np.nonzero(res0.labels)][0])  # any object
    box = np.asarray(_bbox(res0.labels == k), float)
    boxes = np.array([box, box + np.array([-2, -2, 2, 2])])
    res = segment_frame(
        depth, KINECT_SD, boxes_xyxy_px=boxes, box_labels=np.array(["bowl", "cup"]),
        box_scores=np.array([0.5, 0.9]), rng=0,
    )  # fmt: skip
    assert np.array_equal(res.labels, res0.labels)
    row = k - 1
    assert res.sources[row] == "detected" and res.object_labels[row] == "cup"
    assert res.scores[row] == pytest.approx(0.9) and res.detection_index[row] == 1
    others = np.arange(len(res.ids)) != row
    assert (res.sources[others] == "clustered").all() and (res.detection_index[others] == -1).all()
    assert res.naming.detection_object_id.tolist() == [-1, k]
    assert "already named by a better detection (cup 0.90)" in res.naming.detection_reason[0]
    # --target cup picks it (the highest-scoring object of the class)
    from ecgrasp.place.planner import resolve_target
    from ecgrasp.stages.fit import fit_objects

    tab = fit_objects(
        res.points_table_m, res.point_object_id,
        {"id": res.ids, "label": res.object_labels, "source": res.sources, "score": res.scores},
        T_base_from_table=res.T_base_from_table,
    )  # fmt: skip
    from ecgrasp.place.planner import scene_from_table

    t_row, _ = resolve_target(scene_from_table(tab), "cup")
    assert int(tab["id"][t_row]) == k


def test_a_box_on_two_touching_objects_names_the_right_one():
    """Touching boxes of two colours, one cluster, split by split_touching; a box on each
    names its own part."""
    from test_seg_touching import BLUE, RED, TOUCHING, VGA
    from test_seg_touching import _scene as touching_scene

    noisy, rgb, _, _, which = touching_scene(TOUCHING, [RED, BLUE])
    res0 = segment_frame(noisy, VGA, rng=0, rgb=rgb)
    seen = res0.labels > 0  # (``which`` also marks the table, under the second thing)
    boxes = np.array([_bbox((which == 1) & seen), _bbox((which == 2) & seen)], float)
    res = segment_frame(
        noisy, VGA, rng=0, rgb=rgb, boxes_xyxy_px=boxes, box_labels=np.array(["book", "remote"]),
        box_scores=np.array([0.8, 0.7]),
    )  # fmt: skip
    assert np.array_equal(res.labels, res0.labels)
    for row, (thing, name) in enumerate([(1, "book"), (2, "remote")]):
        k = int(res.naming.detection_object_id[row])
        assert k > 0, res.naming.detection_reason[row]
        assert (which[res.labels == k] == thing).mean() > 0.95
        assert res.object_labels[k - 1] == name
