"""Detections: Boxes2D in pixels, COCO class ids named by the annotation context."""

from __future__ import annotations

import numpy as np
import viz_scene as sc

from ecgrasp.viz import entities as ent
from ecgrasp.viz.log_detections import coco_classes, log_detection_classes, log_detections
from ecgrasp.viz.recording import set_frame_time


def _log(rec, art):
    log_detection_classes(rec, coco_classes(fr.tables["detections"] for fr in art.frames))
    for fr in art.frames:
        set_frame_time(rec, index=fr.index, log_time_ns=fr.log_time_ns)
        log_detections(rec, fr.tables["detections"])


def test_boxes_class_ids_labels_and_scores(recorded):
    art = sc.detections_artifact(1)
    r = recorded(lambda rec: _log(rec, art))
    centers = np.asarray(r.at_frame(ent.DETECTIONS, "Boxes2D:centers", 0))
    halves = np.asarray(r.at_frame(ent.DETECTIONS, "Boxes2D:half_sizes", 0))
    xyxy = art.frames[0].tables["detections"]["box_xyxy_px"]
    np.testing.assert_allclose(centers - halves, xyxy[:, :2])
    np.testing.assert_allclose(centers + halves, xyxy[:, 2:])
    assert r.at_frame(ent.DETECTIONS, "Boxes2D:class_ids", 0) == [47, 53]
    assert r.at_frame(ent.DETECTIONS, "Boxes2D:labels", 0) == ["cup 0.91", "apple 0.55"]
    (ctx,) = r.at_frame(ent.DETECTIONS, "AnnotationContext:context", 0)
    names = {c["class_id"]: c["class_description"]["info"]["label"] for c in ctx}
    assert names == {47: "cup", 53: "apple"}


def test_zero_detections_clear_the_previous_frame(recorded):
    art = sc.detections_artifact(2, empty_frame=1)
    r = recorded(lambda rec: _log(rec, art))
    assert len(r.at_frame(ent.DETECTIONS, "Boxes2D:centers", 0)) == 2
    assert r.at_frame(ent.DETECTIONS, "Boxes2D:centers", 1) == []


def test_coco_classes_are_collected_over_frames():
    tabs = [
        {"coco_id": np.array([47, 53]), "label": np.array(["cup", "apple"])},
        {"coco_id": np.array([44]), "label": np.array(["bottle"])},
        {"coco_id": np.zeros(0, np.int32), "label": np.zeros(0, str)},
    ]
    assert coco_classes(tabs) == {47: "cup", 53: "apple", 44: "bottle"}


def _naming_table():
    return {
        "detection_index": np.arange(3, dtype=np.int32),
        "box_xyxy_px": np.array([[10, 10, 50, 60], [0, 0, 200, 150], [300, 300, 340, 340]], "f4"),
        "label": np.array(["cup", "laptop", "cup"]),
        "score": np.array([0.91, 0.62, 0.4], "f4"),
        "object_id": np.array([3, -1, -1], np.int32),
        "reason": np.array(["named object 3 (IoU 0.82)", "covers 4 objects", "no object under it"]),
    }


def test_named_and_dropped_detections_are_drawn_apart_with_the_reasons(recorded):
    from ecgrasp.viz.log_detections import DROPPED_RGB, log_naming

    tab = _naming_table()

    def fn(rec):
        set_frame_time(rec, index=0, log_time_ns=0)
        assert log_naming(rec, tab) == (1, 2)

    r = recorded(fn)
    assert r.at_frame(ent.NAMING_NAMED, "Boxes2D:labels", 0) == ["cup 0.91 -> object 3"]
    assert r.at_frame(ent.NAMING_NAMED, "Boxes2D:class_ids", 0) == [3]
    assert r.at_frame(ent.NAMING_DROPPED, "Boxes2D:labels", 0) == [
        "laptop 0.62: covers 4 objects",
        "cup 0.40: no object under it",
    ]
    centers = np.asarray(r.at_frame(ent.NAMING_DROPPED, "Boxes2D:centers", 0))
    np.testing.assert_allclose(centers, [[100, 75], [320, 320]])
    colors = r.at_frame(ent.NAMING_DROPPED, "Boxes2D:colors", 0)
    rgba = [(int(c) >> 24 & 255, int(c) >> 16 & 255, int(c) >> 8 & 255) for c in colors]
    assert rgba == [DROPPED_RGB, DROPPED_RGB]
