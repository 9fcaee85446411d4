"""From per-anchor boxes and scores to detections: best class, threshold, per-class NMS.

The post-processing of the reference (``reference/detector/README.md``): for every anchor the
best non-background class, kept if its (sigmoid) score reaches the threshold, then greedy
non-maximum suppression per class at IoU 0.5, boxes scaled to the frame's pixels. Pure numpy.
"""

from __future__ import annotations

import numpy as np

from ecgrasp.stats import sorted_unique


def box_iou(box_xyxy: np.ndarray, boxes_xyxy: np.ndarray) -> np.ndarray:
    """IoU of one box (4,) against boxes (N, 4), all ``(x0, y0, x1, y1)``; (N,) float64."""
    ix = np.clip(
        np.minimum(box_xyxy[2], boxes_xyxy[:, 2]) - np.maximum(box_xyxy[0], boxes_xyxy[:, 0]),
        0,
        None,
    )
    iy = np.clip(
        np.minimum(box_xyxy[3], boxes_xyxy[:, 3]) - np.maximum(box_xyxy[1], boxes_xyxy[:, 1]),
        0,
        None,
    )
    inter = ix.astype(np.float64) * iy
    area_a = max(float(box_xyxy[2] - box_xyxy[0]), 0.0) * max(float(box_xyxy[3] - box_xyxy[1]), 0.0)
    area_b = np.clip(boxes_xyxy[:, 2] - boxes_xyxy[:, 0], 0, None) * np.clip(
        boxes_xyxy[:, 3] - boxes_xyxy[:, 1], 0, None
    )
    union = area_a + area_b - inter
    return np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)


def nms(boxes_xyxy: np.ndarray, scores: np.ndarray, *, iou_threshold: float = 0.5) -> np.ndarray:
    """Greedy non-maximum suppression.

    Parameters
    ----------
    boxes_xyxy : ndarray, (N, 4) float
    scores : ndarray, (N,) float
    iou_threshold : float
        A box is suppressed when its IoU with a higher-scoring kept box is *above* this.

    Returns
    -------
    ndarray, (K,) int64
        Indices of the kept boxes, by decreasing score (ties: lower index first).
    """
    order = np.argsort(-np.asarray(scores, dtype=np.float64), kind="stable")
    keep: list[int] = []
    boxes = np.asarray(boxes_xyxy, dtype=np.float64)
    while order.size:
        i = int(order[0])
        keep.append(i)
        if order.size == 1:
            break
        rest = order[1:]
        order = rest[box_iou(boxes[i], boxes[rest]) <= iou_threshold]
    return np.array(keep, dtype=np.int64)


def batched_nms(
    boxes_xyxy: np.ndarray, scores: np.ndarray, class_ids: np.ndarray, *, iou_threshold: float = 0.5
) -> np.ndarray:
    """Per-class :func:`nms`; returns kept indices (K,) int64 by decreasing score."""
    keep = []
    for c in sorted_unique(class_ids):
        idx = np.flatnonzero(class_ids == c)
        keep.append(idx[nms(boxes_xyxy[idx], scores[idx], iou_threshold=iou_threshold)])
    if not keep:
        return np.zeros(0, dtype=np.int64)
    k = np.concatenate(keep)
    return k[np.argsort(-scores[k], kind="stable")]


def select_detections(
    boxes_yxyx: np.ndarray,
    scores: np.ndarray,
    *,
    image_width: int,
    image_height: int,
    score_threshold: float = 0.3,
    iou_threshold: float = 0.5,
    allowed_class_ids: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Detections of one image from the network's per-anchor output.

    Parameters
    ----------
    boxes_yxyx : ndarray, (A, 4) float
        Decoded boxes ``(ymin, xmin, ymax, xmax)`` normalised to the network input (= the whole
        image or crop that was resized to 300x300).
    scores : ndarray, (A, C + 1) float
        Sigmoid scores, column 0 background, column k = class index k.
    image_width, image_height : int
        Size in pixels of the image the boxes are scaled to.
    score_threshold : float
        Minimum score of the best class of an anchor.
    iou_threshold : float
        Per-class NMS threshold.
    allowed_class_ids : ndarray of int, optional
        Keep only these class indices (applied *after* the best class of each anchor is chosen,
        so an anchor that looks most like an unwanted class is not relabelled).

    Returns
    -------
    boxes_xyxy_px : ndarray, (N, 4) float32
        ``(x0, y0, x1, y1)`` in pixels of the image (not clipped).
    class_ids : ndarray, (N,) int32
    det_scores : ndarray, (N,) float32
        Sorted by decreasing score.
    """
    s = np.asarray(scores, dtype=np.float32)[:, 1:]
    best = s.argmax(axis=1)
    best_score = s[np.arange(s.shape[0]), best]
    cls = best + 1
    mask = best_score >= score_threshold
    if allowed_class_ids is not None:
        mask &= np.isin(cls, np.asarray(allowed_class_ids))
    idx = np.flatnonzero(mask)
    b = np.asarray(boxes_yxyx, dtype=np.float64)[idx]
    px = np.stack(
        [
            b[:, 1] * image_width,
            b[:, 0] * image_height,
            b[:, 3] * image_width,
            b[:, 2] * image_height,
        ],
        axis=1,
    ).reshape(-1, 4)
    keep = batched_nms(px, best_score[idx], cls[idx], iou_threshold=iou_threshold)
    return (
        px[keep].astype(np.float32),
        cls[idx][keep].astype(np.int32),
        best_score[idx][keep].astype(np.float32),
    )
