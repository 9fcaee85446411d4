"""Detector output over the camera image: ``Boxes2D`` whose class ids name COCO classes.

The class names come from an ``AnnotationContext`` logged (static) on the detections entity, so
the viewer colours each class consistently and shows its name; each box's own label adds the
score. The segment artifact's ``detections`` table (which detection names which object, and
why the others were dropped) is drawn by :func:`log_naming`: the named boxes in their object's
colour, the dropped ones grey with their reason as label.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING

import numpy as np

from ecgrasp.viz import entities as ent
from ecgrasp.viz.colors import id_color

if TYPE_CHECKING:
    import rerun as rr


def coco_classes(tables: Iterable[Mapping[str, np.ndarray]]) -> dict[int, str]:
    """The ``{coco_id: label}`` pairs that occur in detections tables (contract item 3)."""
    classes: dict[int, str] = {}
    for tab in tables:
        ids = np.asarray(tab.get("coco_id", np.zeros(0, np.int32))).astype(np.int64)
        labels = np.asarray(tab.get("label", np.zeros(0, str))).astype(str)
        for i, lab in zip(ids.tolist(), labels.tolist(), strict=False):
            classes.setdefault(int(i), str(lab))
    return classes


def log_detection_classes(rec: rr.RecordingStream, classes: Mapping[int, str]) -> None:
    """Log (static) the annotation context that names the COCO class ids of the boxes."""
    import rerun as rr

    infos = [
        rr.AnnotationInfo(id=int(i), label=str(name), color=tuple(int(c) for c in id_color(i)))
        for i, name in sorted(classes.items())
    ]
    rec.log(ent.DETECTIONS, rr.AnnotationContext(infos), static=True)


def log_detections(rec: rr.RecordingStream, detections: Mapping[str, np.ndarray]) -> int:
    """Log one frame's detections table as ``Boxes2D`` at the current time.

    Parameters
    ----------
    detections : mapping
        The "detections" table of a detect artifact frame: ``box_xyxy_px`` float32 (N, 4)
        colour-image pixels (x0, y0, x1, y1), ``label`` str (N,), ``coco_id`` int32 (N,),
        ``score`` float32 (N,). Zero rows clears the boxes of the previous frame.

    Returns
    -------
    int
        The number of boxes logged.
    """
    import rerun as rr

    boxes = np.asarray(detections.get("box_xyxy_px", np.zeros((0, 4))), dtype=np.float32)
    boxes = boxes.reshape(-1, 4)
    n = len(boxes)
    ids = np.asarray(detections.get("coco_id", np.zeros(n, np.int32))).astype(np.uint16)
    names = np.asarray(detections.get("label", np.full(n, "", dtype=object))).astype(str)
    scores = np.asarray(detections.get("score", np.full(n, np.nan)), dtype=np.float64)
    labels = [f"{name} {score:.2f}" for name, score in zip(names, scores, strict=True)]
    rec.log(
        ent.DETECTIONS,
        rr.Boxes2D(
            array=boxes,
            array_format=rr.Box2DFormat.XYXY,
            class_ids=ids,
            labels=labels,
            show_labels=True,
        ),
    )
    return n


#: colour of the dropped detections' boxes (grey: nothing was made of them)
DROPPED_RGB = (150, 150, 150)


def naming_labels(naming: Mapping[str, np.ndarray]) -> tuple[list[str], list[str]]:
    """The box labels of a segment ``detections`` table: (named, dropped), in row order.

    Named: ``"cup 0.91 -> object 3"``; dropped: ``"laptop 0.62: covers 4 objects (...)"``."""
    names = np.asarray(naming.get("label", np.zeros(0, str))).astype(str)
    scores = np.asarray(naming.get("score", np.full(len(names), np.nan)), dtype=np.float64)
    obj = np.asarray(naming.get("object_id", np.full(len(names), -1))).astype(np.int64)
    reasons = np.asarray(naming.get("reason", np.full(len(names), ""))).astype(str)
    named, dropped = [], []
    for name, score, k, why in zip(names, scores, obj, reasons, strict=True):
        head = name if not np.isfinite(score) else f"{name} {score:.2f}"
        if k > 0:
            named.append(f"{head} -> object {int(k)}")
        else:
            dropped.append(f"{head}: {why}")
    return named, dropped


def log_naming(rec: rr.RecordingStream, naming: Mapping[str, np.ndarray]) -> tuple[int, int]:
    """Log a segment frame's ``detections`` table (depth-image pixels) at the current time.

    The boxes that name an object go to :data:`~ecgrasp.viz.entities.NAMING_NAMED` with the
    object's id as class id (the colour of its points and label pixels); the dropped ones to
    :data:`~ecgrasp.viz.entities.NAMING_DROPPED`, grey, labelled with their reason. Zero rows
    clear the previous frame's boxes. Returns (named, dropped) counts.
    """
    import rerun as rr

    boxes = np.asarray(naming.get("box_xyxy_px", np.zeros((0, 4))), dtype=np.float32)
    boxes = boxes.reshape(-1, 4)
    obj = np.asarray(naming.get("object_id", np.full(len(boxes), -1))).astype(np.int64)
    named_lab, dropped_lab = naming_labels(naming)
    is_named = obj > 0
    rec.log(
        ent.NAMING_NAMED,
        rr.Boxes2D(
            array=boxes[is_named],
            array_format=rr.Box2DFormat.XYXY,
            class_ids=obj[is_named].astype(np.uint16),
            labels=named_lab,
            show_labels=True,
        ),
    )
    n_drop = int((~is_named).sum())
    rec.log(
        ent.NAMING_DROPPED,
        rr.Boxes2D(
            array=boxes[~is_named],
            array_format=rr.Box2DFormat.XYXY,
            colors=np.tile(np.asarray(DROPPED_RGB, np.uint8), (n_drop, 1)),
            labels=dropped_lab,
            show_labels=True,
        ),
    )
    return int(is_named.sum()), n_drop
