"""Naming: detections name the objects the geometry found; they never make or merge them.

The segmentation's geometric steps (plane, pass-through, clustering and its passes) run the
same with or without detections; this step then matches each detection box, best score
first, to the one object it agrees with and gives that object the detection's label and
score. A detection that agrees with no object is dropped and kept with the reason (a COCO
"laptop" box over a board with tools on it covers several objects; a box on the bare table
covers none).

Rules, per detection (``NamingParams``):

1. candidates: the objects with pixels inside the box; none → "no object under it";
2. each candidate's agreement: the IoU of the box with the object's image bounding box, and
   the share of the object's pixels inside the box grown by ``margin`` of its size;
3. the best candidate (largest IoU among those with at least ``min_inside`` of their pixels
   inside) must reach ``min_iou``; else the box covers several objects ("covers 4 objects")
   or fits none ("fits no object: best IoU 0.21 with object 3 (needs 0.50)");
4. when the class has a footprint range (:mod:`ecgrasp.detect.class_sizes`), the object's
   longest horizontal side must lie in it ("0.41 m is too large for a cup (at most 0.25 m)");
5. one detection per object: a later (lower-score) detection of a named object is dropped
   ("object 3 already named by a better detection (cup 0.91)").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ecgrasp.detect.class_sizes import footprint_range_m
from ecgrasp.segment.label_boxes import find_objects
from ecgrasp.stats import percentile


@dataclass(frozen=True)
class NamingParams:
    """Options of :func:`name_objects`.

    ``min_iou`` 0.5, chosen on simulated scenes 0-49 (``bench/bench_naming.py``: the ground
    truth's boxes jittered by 5 %, and false COCO-style boxes over the table, over groups of
    2-4 neighbours, on the bare table): the true boxes' IoU with their object's bounding box
    had a median of 0.85 and a 5th percentile of 0.63. A sweep (every box matched at any IoU,
    then cut at the threshold) kept 216, 216, 214, 211, 200 of the 234 true boxes' names at
    0.3, 0.4, 0.5, 0.6, 0.7 and 26, 15, 8, 5, 4 of the 150 table and group boxes' false
    ones: 0.5-0.6 is a plateau, and 0.5 keeps the names of partly hidden objects. With the
    full rules at 0.5: 227 of 234 true boxes name their object, none another; 12 of 250
    false boxes (all over 2-4 neighbours, the box ≥ 0.5 IoU with the front one) name one.
    """

    min_iou: float = 0.5
    # the box is grown by this share of its size for the share of an object inside it
    margin: float = 0.1
    # an object counts as under the box when this share of its pixels is inside the grown box
    min_inside: float = 0.8
    # size test against the class's footprint range; False skips it
    check_size: bool = True


@dataclass(frozen=True)
class Naming:
    """What :func:`name_objects` decided.

    Attributes
    ----------
    boxes_xyxy_px, labels, scores : ndarray, (D, 4) float32, (D,) str, (D,) float32
        The detections, in the order given.
    object_detection : ndarray, (N,) int32
        For object k (row k-1), the row of the detection that names it, -1 for none.
    detection_object_id : ndarray, (D,) int32
        For each detection (in the given order), the object id it names, -1 when dropped.
    detection_reason : ndarray, (D,) str
        ``"named object 3 (IoU 0.82)"`` or why it was dropped.
    detection_iou : ndarray, (D,) float32
        The IoU of the box with the best candidate object's bounding box (NaN: none).
    detection_size_m : ndarray, (D,) float32
        That object's longest footprint side in metres (NaN when not measured).
    """

    boxes_xyxy_px: np.ndarray
    labels: np.ndarray
    scores: np.ndarray
    object_detection: np.ndarray
    detection_object_id: np.ndarray
    detection_reason: np.ndarray
    detection_iou: np.ndarray
    detection_size_m: np.ndarray


def box_iou(a_xyxy: np.ndarray, b_xyxy: np.ndarray) -> float:
    """IoU of two ``[x0, y0, x1, y1]`` boxes (pixel corners; empty boxes give 0)."""
    ax0, ay0, ax1, ay1 = (float(v) for v in a_xyxy)
    bx0, by0, bx1, by1 = (float(v) for v in b_xyxy)
    iw = max(0.0, min(ax1, bx1) - max(ax0, bx0))
    ih = max(0.0, min(ay1, by1) - max(ay0, by0))
    inter = iw * ih
    union = max(0.0, ax1 - ax0) * max(0.0, ay1 - ay0) + max(0.0, bx1 - bx0) * max(0.0, by1 - by0)
    union -= inter
    return inter / union if union > 0 else 0.0


def box_pixels(box_xyxy_px: np.ndarray, shape: tuple[int, int], *, margin: float = 0.0):
    """Integer ``(r0, r1, c0, c1)`` slice bounds of a box grown by ``margin`` of its size."""
    h, w = shape
    x0, y0, x1, y1 = (float(v) for v in box_xyxy_px)
    mx, my = margin * (x1 - x0), margin * (y1 - y0)
    c0 = int(np.clip(np.floor(x0 - mx), 0, w))
    c1 = int(np.clip(np.ceil(x1 + mx), 0, w))
    r0 = int(np.clip(np.floor(y0 - my), 0, h))
    r1 = int(np.clip(np.ceil(y1 + my), 0, h))
    return r0, r1, c0, c1


def footprint_length_m(xy_m: np.ndarray) -> float:
    """Longest horizontal side of a footprint: the extent of (K, 2) table-frame points along
    their principal axis, trimmed to the 1st-99th percentiles (flying pixels)."""
    xy = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
    xy = xy[np.isfinite(xy).all(axis=1)]
    if len(xy) < 2:
        return 0.0
    c = xy - xy.mean(axis=0)
    _, vecs = np.linalg.eigh(c.T @ c)
    s = c @ vecs[:, -1]
    lo, hi = percentile(s, [1.0, 99.0])
    return float(hi - lo)


def _fmt(label: str, score: float) -> str:
    return label if not np.isfinite(score) else f"{label} {score:.2f}"


def _best_object(
    box: np.ndarray,
    labels: np.ndarray,
    slices: list,
    totals: np.ndarray,
    p: NamingParams,
) -> tuple[int, float, str | None]:
    """Rules 1-3 for one ``[x0, y0, x1, y1]`` box (pixels) on the (H, W) int label image:
    the best candidate object, its IoU with the box (NaN: none) and why it is not named
    (None: it agrees). ``slices`` are the objects' image boxes, ``totals`` (n + 1,) their
    pixel counts."""
    shape = labels.shape
    n_objects = len(totals) - 1
    r0, r1, c0, c1 = box_pixels(box, shape)
    if r1 <= r0 or c1 <= c0:
        return 0, float("nan"), "no object under it (the box is outside the image)"
    under = np.bincount(labels[r0:r1, c0:c1].ravel(), minlength=n_objects + 1)
    cand = np.flatnonzero(under[1:]) + 1
    if len(cand) == 0:
        return 0, float("nan"), "no object under it"
    g0, g1, h0, h1 = box_pixels(box, shape, margin=p.margin)
    grown = np.bincount(labels[g0:g1, h0:h1].ravel(), minlength=n_objects + 1)
    inside = grown[cand] / np.maximum(totals[cand], 1)
    cand_iou = np.array(
        [
            box_iou(box, [s[1].start, s[0].start, s[1].stop, s[0].stop])
            for s in (slices[k - 1] for k in cand)
        ]
    )
    mostly = inside >= p.min_inside
    n_under = int(mostly.sum())
    pick = np.flatnonzero(mostly) if n_under else np.arange(len(cand))
    best = int(pick[np.argmax(cand_iou[pick])])
    k, iou = int(cand[best]), float(cand_iou[best])
    if iou < p.min_iou:
        if n_under >= 2:
            return k, iou, f"covers {n_under} objects (best IoU {iou:.2f} with object {k})"
        return k, iou, f"fits no object: best IoU {iou:.2f} with object {k} (needs {p.min_iou:.2f})"
    return k, iou, None


def _size_verdict(
    k: int,
    name: str,
    labels: np.ndarray,
    slices: list,
    xy_table_m: np.ndarray | None,
    check_size: bool,
) -> tuple[str | None, float]:
    """Rule 4 for object ``k`` named ``name``: why its footprint does not fit the class (None:
    it does, or the class has no range, or there is no ``xy_table_m`` (H, W, 2) to measure
    on) and its longest footprint side, metres (NaN when not measured)."""
    rng_m = footprint_range_m(name) if check_size else None
    if rng_m is None or xy_table_m is None:
        return None, float("nan")
    s = slices[k - 1]
    sel = labels[s] == k
    length = footprint_length_m(np.asarray(xy_table_m)[s][sel])
    lo, hi = rng_m
    if length > hi:
        return f"object {k}: {length:.2f} m is too large for a {name} (at most {hi:.2f} m)", length
    if length < lo:
        return f"object {k}: {length:.2f} m is too small for a {name} (at least {lo:.2f} m)", length
    return None, length


def _naming(
    boxes: np.ndarray,
    names: np.ndarray,
    scores: np.ndarray,
    obj_det: np.ndarray,
    det_obj: np.ndarray,
    reasons: np.ndarray,
    ious: np.ndarray,
    sizes: np.ndarray,
) -> Naming:
    """The decisions as a :class:`Naming` (boxes and scores as float32, reasons as str)."""
    return Naming(
        boxes.astype(np.float32),
        names,
        scores.astype(np.float32),
        obj_det,
        det_obj,
        reasons.astype(str),
        ious,
        sizes,
    )


def name_objects(
    labels: np.ndarray,
    n_objects: int,
    boxes_xyxy_px: np.ndarray,
    box_labels: np.ndarray,
    box_scores: np.ndarray,
    *,
    xy_table_m: np.ndarray | None = None,
    params: NamingParams | None = None,
) -> Naming:
    """Match detection boxes to the objects of an instance label image.

    Parameters
    ----------
    labels : ndarray, (H, W) int
        Instance labels, 0 = none, 1..n_objects.
    n_objects : int
    boxes_xyxy_px : ndarray, (D, 4) float
        Boxes in this image's pixels ``[x0, y0, x1, y1]``.
    box_labels : ndarray, (D,) str
    box_scores : ndarray, (D,) float
        Detections are matched best score first (NaN last, in the given order).
    xy_table_m : ndarray, (H, W, 2) float, optional
        The pixels' table-frame x, y (metres), for the size test; None skips it.
    params : NamingParams, optional

    Returns
    -------
    Naming
    """
    p = params or NamingParams()
    labels = np.asarray(labels)
    boxes = np.asarray(boxes_xyxy_px, dtype=np.float64).reshape(-1, 4)
    d = len(boxes)
    names = np.asarray(box_labels).astype(str).reshape(-1)
    scores = np.asarray(box_scores, dtype=np.float64).reshape(-1)
    if len(names) != d or len(scores) != d:
        raise ValueError(
            f"name_objects: {d} boxes but {len(names)} labels and {len(scores)} scores"
        )
    obj_det = np.full(n_objects, -1, np.int32)
    det_obj = np.full(d, -1, np.int32)
    reasons = np.full(d, "", dtype=object)
    ious = np.full(d, np.nan, np.float32)
    sizes = np.full(d, np.nan, np.float32)
    if d == 0:
        return _naming(boxes, names, scores, obj_det, det_obj, reasons, ious, sizes)
    slices = find_objects(labels, max_label=n_objects) if n_objects else []
    totals = np.bincount(labels.ravel(), minlength=n_objects + 1)
    order = np.argsort(-np.nan_to_num(scores, nan=-np.inf), kind="stable")
    for row in order.tolist():
        k, iou, reason = _best_object(boxes[row], labels, slices, totals, p)
        ious[row] = iou
        if reason is None:
            reason, sizes[row] = _size_verdict(
                k, names[row], labels, slices, xy_table_m, p.check_size
            )
        if reason is None and obj_det[k - 1] >= 0:
            other = int(obj_det[k - 1])
            reason = (
                f"object {k} already named by a better detection "
                f"({_fmt(names[other], scores[other])})"
            )
        if reason is None:
            obj_det[k - 1] = row
            det_obj[row] = k
            reason = f"named object {k} (IoU {iou:.2f})"
        reasons[row] = reason
    return _naming(boxes, names, scores, obj_det, det_obj, reasons, ious, sizes)


def unmatched(
    boxes_xyxy_px: np.ndarray,
    box_labels: np.ndarray,
    box_scores: np.ndarray,
    *,
    reason: str,
) -> Naming:
    """Every detection dropped for one ``reason`` (a frame without a table has no objects)."""
    boxes = np.asarray(boxes_xyxy_px, dtype=np.float32).reshape(-1, 4)
    d = len(boxes)
    return Naming(
        boxes,
        np.asarray(box_labels).astype(str).reshape(d),
        np.asarray(box_scores, dtype=np.float32).reshape(d),
        np.zeros(0, np.int32),
        np.full(d, -1, np.int32),
        np.full(d, reason).astype(str) if d else np.zeros(0, dtype="<U1"),
        np.full(d, np.nan, np.float32),
        np.full(d, np.nan, np.float32),
    )
