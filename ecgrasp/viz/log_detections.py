"""Detector output over the camera image: ``Boxes2D`` whose class ids name COCO classes.

The class names come from an ``AnnotationContext`` logged (static) on the detections entity, so
the viewer colours each class consistently and shows its name; each box's own label adds the
score.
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
