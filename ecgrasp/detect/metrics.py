"""Detection quality: average precision at an IoU threshold (mAP@0.5), VOC all-point style."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ecgrasp.detect.postprocess import box_iou


def average_precision(
    predictions: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
    ground_truth: Sequence[tuple[np.ndarray, np.ndarray]],
    *,
    iou_threshold: float = 0.5,
) -> dict[str, float]:
    """AP per class and their mean over the classes that have ground truth.

    Parameters
    ----------
    predictions : sequence of (boxes_xyxy_px (N, 4), labels (N,), scores (N,)), one per image
    ground_truth : sequence of (boxes_xyxy_px (M, 4), labels (M,)), same images
    iou_threshold : float
        A prediction is a true positive if it overlaps a not yet matched ground-truth box of
        its class by at least this IoU (greedy by decreasing score).

    Returns
    -------
    dict
        ``{"mAP": float, "<class>": AP, ...}``; AP is the area under the precision-recall curve
        with precision made monotone (PASCAL VOC 2010+); ``mAP`` is NaN without ground truth.
    """
    classes = sorted({str(c) for _, lb in ground_truth for c in lb})
    out: dict[str, float] = {}
    for c in classes:
        recs = []
        n_gt = 0
        for (pb, pl, ps), (gb, gl) in zip(predictions, ground_truth, strict=True):
            g = np.asarray(gb, float).reshape(-1, 4)[np.asarray(gl).astype(str) == c]
            n_gt += len(g)
            m = np.asarray(pl).astype(str) == c
            boxes = np.asarray(pb, float).reshape(-1, 4)[m]
            scores = np.asarray(ps, float)[m]
            used = np.zeros(len(g), bool)
            for i in np.argsort(-scores, kind="stable"):
                tp = False
                if len(g):
                    ious = np.where(used, -1.0, box_iou(boxes[i], g))
                    j = int(np.argmax(ious))
                    if ious[j] >= iou_threshold:
                        used[j] = True
                        tp = True
                recs.append((scores[i], tp))
        if n_gt == 0:
            continue
        recs.sort(key=lambda r: -r[0])
        tps = np.array([t for _, t in recs], float)
        ctp = np.cumsum(tps)
        recall = ctp / n_gt if len(tps) else np.zeros(0)
        precision = ctp / np.arange(1, len(tps) + 1) if len(tps) else np.zeros(0)
        r = np.concatenate([[0.0], recall, [1.0]])
        p = np.concatenate([[0.0], precision, [0.0]])
        p = np.maximum.accumulate(p[::-1])[::-1]
        out[c] = float(np.sum((r[1:] - r[:-1]) * p[1:]))
    out_map = float(np.mean(list(out.values()))) if out else float("nan")
    return {"mAP": out_map, **out}
