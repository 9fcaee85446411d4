"""Best class per anchor, threshold, per-class NMS, pixel scaling."""

from __future__ import annotations

import numpy as np

from ecgrasp.detect.postprocess import batched_nms, box_iou, nms, select_detections


def test_box_iou_values():
    b = np.array([0.0, 0.0, 2.0, 2.0])
    others = np.array([[0, 0, 2, 2], [1, 0, 3, 2], [5, 5, 6, 6], [0, 0, 0, 0]], float)
    np.testing.assert_allclose(box_iou(b, others), [1.0, 1 / 3, 0.0, 0.0])


def test_nms_suppresses_above_threshold_only():
    boxes = np.array([[0, 0, 10, 10], [1, 0, 11, 10], [0, 0, 10, 4], [20, 20, 30, 30]], float)
    scores = np.array([0.9, 0.8, 0.7, 0.6])
    # IoU(0,1) = 9/11 > 0.5 suppressed; IoU(0,2) = 0.4 kept
    assert nms(boxes, scores, iou_threshold=0.5).tolist() == [0, 2, 3]


def test_batched_nms_is_per_class():
    boxes = np.array([[0, 0, 10, 10], [0, 0, 10, 10]], float)
    keep = batched_nms(boxes, np.array([0.9, 0.8]), np.array([1, 2]))
    assert keep.tolist() == [0, 1]


def test_select_detections_best_class_threshold_and_pixels():
    boxes = np.array([[0.1, 0.2, 0.5, 0.6], [0.1, 0.2, 0.5, 0.6], [0.0, 0.0, 0.1, 0.1]], np.float32)
    scores = np.zeros((3, 4), np.float32)
    scores[0, 2] = 0.9  # class 2
    scores[1, 2] = 0.8  # same place, same class -> suppressed
    scores[1, 3] = 0.5
    scores[2, 1] = 0.29  # below threshold
    px, cls, sc = select_detections(boxes, scores, image_width=200, image_height=100)
    assert cls.tolist() == [2] and sc.tolist() == [np.float32(0.9)]
    np.testing.assert_allclose(px[0], [40, 10, 120, 50], atol=1e-4)
    assert px.dtype == np.float32 and cls.dtype == np.int32


def test_class_filter_applies_after_best_class():
    boxes = np.array([[0.1, 0.1, 0.4, 0.4]], np.float32)
    scores = np.array([[0.0, 0.9, 0.6]], np.float32)
    _px, _cls, sc = select_detections(
        boxes, scores, image_width=10, image_height=10, allowed_class_ids=np.array([2])
    )
    assert len(sc) == 0  # best class is 1, not relabelled as 2


def test_no_detection_gives_empty_arrays_of_the_right_dtype():
    px, cls, sc = select_detections(
        np.zeros((5, 4), np.float32), np.zeros((5, 3), np.float32), image_width=4, image_height=4
    )
    assert px.shape == (0, 4) and px.dtype == np.float32
    assert cls.shape == (0,) and cls.dtype == np.int32 and sc.dtype == np.float32
