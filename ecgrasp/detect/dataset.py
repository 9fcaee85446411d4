"""COCO-format detection datasets (a folder with images and ``annotations.json``).

Layout: ``DATASET/annotations.json`` with the COCO keys ``images`` (``id``, ``file_name``
relative to ``DATASET`` or to ``DATASET/images``, ``width``, ``height``), ``annotations``
(``image_id``, ``category_id``, ``bbox`` = ``[x, y, width, height]`` in pixels, optional
``iscrowd``) and ``categories`` (``id``, ``name``). Crowd annotations are skipped.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ecgrasp.errors import ConfigError


@dataclass(frozen=True)
class Sample:
    """One annotated image.

    Attributes
    ----------
    image_path : Path
    boxes_xyxy_px : ndarray, (N, 4) float32
        ``(x0, y0, x1, y1)`` pixels.
    labels : tuple of str
        Category name of each box.
    """

    image_path: Path
    boxes_xyxy_px: np.ndarray
    labels: tuple[str, ...]


@dataclass(frozen=True)
class DetectionDataset:
    """A COCO-format dataset: its category names (in id order) and samples."""

    root: Path
    categories: tuple[str, ...]
    samples: tuple[Sample, ...]


def read_coco_dataset(root: str | os.PathLike) -> DetectionDataset:
    """Read ``root/annotations.json``; ConfigError with what is wrong for a bad dataset."""
    r = Path(root)
    ann_path = r / "annotations.json"
    if not ann_path.is_file():
        raise ConfigError(f"dataset {r} has no annotations.json (COCO format expected)")
    try:
        d = json.loads(ann_path.read_text())
        cats = {int(c["id"]): str(c["name"]) for c in d["categories"]}
        images = {int(im["id"]): im for im in d["images"]}
        anns = d.get("annotations", [])
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ConfigError(f"{ann_path} is not a COCO annotation file: {err}") from err
    if not cats:
        raise ConfigError(f"{ann_path} lists no categories")
    per_image: dict[int, list[tuple[list[float], str]]] = {i: [] for i in images}
    for a in anns:
        if a.get("iscrowd"):
            continue
        try:
            iid, cid = int(a["image_id"]), int(a["category_id"])
            x, y, w, h = (float(v) for v in a["bbox"])
        except (KeyError, TypeError, ValueError) as err:
            raise ConfigError(f"{ann_path}: malformed annotation {a}: {err}") from err
        if iid not in images or cid not in cats:
            raise ConfigError(
                f"{ann_path}: annotation {a.get('id')} names an unknown image/category"
            )
        if w > 0 and h > 0:
            per_image[iid].append(([x, y, x + w, y + h], cats[cid]))
    samples = []
    for iid, im in images.items():
        name = str(im["file_name"])
        path = next((p for p in (r / name, r / "images" / name) if p.is_file()), None)
        if path is None:
            raise ConfigError(f"dataset {r}: image {name} not found (nor under images/)")
        boxes = np.array([b for b, _ in per_image[iid]], np.float32).reshape(-1, 4)
        samples.append(Sample(path, boxes, tuple(lb for _, lb in per_image[iid])))
    return DetectionDataset(
        root=r, categories=tuple(cats[k] for k in sorted(cats)), samples=tuple(samples)
    )


def write_coco_dataset(
    root: str | os.PathLike,
    images_rgb: list[np.ndarray],
    boxes_xyxy_px: list[np.ndarray],
    labels: list[list[str]],
    *,
    categories: list[str],
) -> Path:
    """Write images (PNG) and ``annotations.json`` in the layout :func:`read_coco_dataset` reads.

    ``ecgrasp simulate`` or a user script can use it to turn rendered scenes into a dataset.
    """
    import cv2

    r = Path(root)
    (r / "images").mkdir(parents=True, exist_ok=True)
    cat_id = {n: i + 1 for i, n in enumerate(categories)}
    ims, anns = [], []
    for k, (im, bx, lb) in enumerate(zip(images_rgb, boxes_xyxy_px, labels, strict=True)):
        name = f"{k:06d}.png"
        cv2.imwrite(str(r / "images" / name), cv2.cvtColor(im, cv2.COLOR_RGB2BGR))
        ims.append({"id": k + 1, "file_name": name, "width": im.shape[1], "height": im.shape[0]})
        for b, n in zip(np.asarray(bx).reshape(-1, 4), lb, strict=True):
            x0, y0, x1, y1 = (float(v) for v in b)
            anns.append(
                {
                    "id": len(anns) + 1,
                    "image_id": k + 1,
                    "category_id": cat_id[n],
                    "bbox": [x0, y0, x1 - x0, y1 - y0],
                    "area": (x1 - x0) * (y1 - y0),
                    "iscrowd": 0,
                }
            )
    cats = [{"id": i, "name": n} for n, i in cat_id.items()]
    (r / "annotations.json").write_text(
        json.dumps({"images": ims, "annotations": anns, "categories": cats})
    )
    return r
