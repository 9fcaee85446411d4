"""The port reproduces the reference ONNX conversion on coffee.png and the nine uois frames."""

from __future__ import annotations

import numpy as np
import pytest

from ecgrasp.detect.postprocess import box_iou

# the reference detections and coffee.png, the nine uois frames
pytestmark = pytest.mark.realdata("realdata", "reference/detector")


def match_reference(dets, reference: list[dict]) -> tuple[float, float, list, list]:
    """Greedy match by label and IoU; (worst score diff, worst IoU, missing, extra >= 0.3)."""
    used: set[int] = set()
    worst_ds, worst_iou, missing = 0.0, 1.0, []
    for r in sorted(reference, key=lambda r: -r["score"]):
        cand = [i for i in range(len(dets)) if dets.labels[i] == r["label"] and i not in used]
        if not cand:
            missing.append(r)
            continue
        ious = box_iou(np.asarray(r["box_xyxy"], float), dets.boxes_xyxy_px[cand].astype(float))
        j = cand[int(np.argmax(ious))]
        used.add(j)
        worst_iou = min(worst_iou, float(ious.max()))
        worst_ds = max(worst_ds, abs(float(dets.scores[j]) - r["score"]))
    extra = [
        (str(dets.labels[i]), float(dets.scores[i]))
        for i in range(len(dets))
        if i not in used and dets.scores[i] >= 0.3
    ]
    return worst_ds, worst_iou, missing, extra


def test_every_reference_detection_is_found(torch_detector, reference_detections, reference_images):
    total = 0
    for key, ref in reference_detections.items():
        dets = torch_detector.detect(reference_images[key], score_threshold=0.3, iou_threshold=0.5)
        ds, iou, missing, extra = match_reference(dets, ref)
        assert not missing, f"{key}: missing {missing}"
        assert ds <= 0.01, f"{key}: score differs by {ds}"
        assert iou >= 0.95, f"{key}: box IoU {iou}"
        assert not extra, f"{key}: extra detections {extra}"
        total += len(ref)
    assert total == 49


def test_coffee_cup_score_and_box(torch_detector, reference_images):
    dets = torch_detector.detect(reference_images["coffee.png"])
    i = list(dets.labels).index("cup")
    assert dets.scores[i] == pytest.approx(0.9623, abs=2e-3)
    assert dets.coco_ids[i] == 47
    np.testing.assert_allclose(dets.boxes_xyxy_px[i], [173, 21, 413, 249], atol=2.0)


def test_cups_bowls_bottles_of_uois_are_found(
    torch_detector, reference_detections, reference_images
):
    """The tabletop classes the pipeline cares about, frame by frame, as counts."""
    for key, ref in reference_detections.items():
        if not key.startswith("uois/"):
            continue
        dets = torch_detector.detect(reference_images[key])
        for cls in ("cup", "bowl", "bottle"):
            want = sum(r["label"] == cls for r in ref)
            assert int(np.sum(dets.labels == cls)) == want, (key, cls)


def test_batch_of_crops_equals_single_runs(torch_detector, reference_images):
    img = reference_images["uois/image_0003.npy"]
    crops = [None, (100, 50, 500, 400)]
    batch = torch_detector.detect_crops(img, crops)
    for c, b in zip(crops, batch, strict=True):
        one = torch_detector.detect(img, crop_xyxy_px=c)
        np.testing.assert_allclose(one.scores, b.scores, atol=1e-5)
        np.testing.assert_allclose(one.boxes_xyxy_px, b.boxes_xyxy_px, atol=1e-3)
    # crop boxes come back in the whole image's pixels: they lie inside the crop (± anchors)
    assert np.all(batch[1].boxes_xyxy_px[:, 0] >= 100 - 20)


def test_class_filter_keeps_only_those_classes(torch_detector, reference_images):
    img = reference_images["uois/image_0003.npy"]
    full = torch_detector.detect(img)
    cups = torch_detector.detect(img, class_ids=torch_detector.class_ids_of(["cup"]))
    assert set(cups.labels) == {"cup"}
    np.testing.assert_allclose(np.sort(cups.scores), np.sort(full.scores[full.labels == "cup"]))
